"""End-to-end accuracy on the seed's cases and on surfaces with exact tool paths (nm)."""
import math

import numpy as np
import pytest

import tpkern
from tpkern.accuracy import path_errors, z0_cloud, z0_tool_center_height, z1_cloud
from tpkern.sampling import seed_spacing
from tpkern.testing import reference

SPIRAL = tpkern.Spiral(r_out=10.0, feed=0.01, angle_step=1.0)


@pytest.mark.parametrize("b", [3.0, 1.0])
def test_z1_linear_error_is_the_interpolation_bound(arch, b):
    # linear e_max is k h^2 / 4 with k = b (pi/8)^2 (CONVENTIONS); the seed's 2.5E5 figures
    # are 209.34 nm (b = 3) and 69.80 nm (b = 1); ours must sit on the bound within 0.5 %
    n = 2.5e5
    path = tpkern.generate_toolpath(z1_cloud(b, n), spiral=SPIRAL)
    exact = tpkern.surfaces.CosineSurface(b).height(path.x, path.y)
    e = path_errors(path.z, exact)
    bound = b * (math.pi / 8) ** 2 * seed_spacing(n, 12.0) ** 2 / 4 * 1e6
    assert abs(e["e_max"] - bound) / bound < 0.005
    # e_mean within 2 % of the faithful scipy implementation (70.52 and 24.53 nm)
    assert e["e_mean"] == pytest.approx({3.0: 70.52, 1.0: 24.53}[b], rel=0.02)
    assert len(path) == 360001 and path.stats["points_dropped"] == 0


def test_z0_tilted_plane_linear(arch):
    # 2.5E5 points, alpha = 10 deg, rho >= 0.5 mm: e_max scales as h^2 from the seed's 4E6
    # 3.90 nm, i.e. ~62 nm; measured 56.79 nm
    path = tpkern.generate_toolpath(z0_cloud(10.0, 2.5e5), spiral=SPIRAL)
    exact = z0_tool_center_height(path.x, path.y, 10.0, 1.0)
    e = path_errors(path.z, exact, np.hypot(path.x, path.y) >= 0.5)
    assert e["e_max"] < 62.0
    assert e["e_mean"] < 1.0


@pytest.mark.parametrize("surface, name", [
    (tpkern.surfaces.Sphere(40.0), "concave sphere"),
    (tpkern.surfaces.Sphere(-25.0), "convex sphere"),
    (tpkern.surfaces.EvenAsphere(-30.0, -0.8, (2e-5, -1e-8)), "asphere"),
])
def test_rotationally_symmetric_surfaces_beat_or_match_faithful_scipy(arch, surface, name):
    # rotational symmetry: the normal lies in the radial plane, the tool center is the exact
    # normal offset v = w + r_T n, whose height at the spiral XY we solve by bisection
    xy, _ = tpkern.sampling.cartesian_disc(6.0, n_points=6e4)
    pts = surface.sample(xy)
    spiral = tpkern.Spiral(r_out=5.0, feed=0.05, angle_step=2.0)
    path = tpkern.generate_toolpath(pts, tool=tpkern.Tool(radius=0.5), spiral=spiral)
    exact = exact_offset_height(surface, np.hypot(path.x, path.y), 0.5)
    ours = path_errors(path.z, exact)["e_max"]
    faithful = path_errors(reference.faithful_toolpath_z(pts, np.column_stack([path.x, path.y]),
                                                         0.5), exact)["e_max"]
    assert ours <= faithful * 1.001 + 1e-3, name
    assert ours < 50.0


def exact_offset_height(surface, rho, radius):
    """Height of v = w + r n over radius rho, for a rotationally symmetric surface."""
    lo, hi = rho - radius, rho + radius
    for _ in range(80):  # bisection on the surface radius s with s + r n_rho(s) = rho
        s = 0.5 * (lo + hi)
        n = surface.normal(s, np.zeros_like(s))
        f = s + radius * n[:, 0] - rho
        lo = np.where(f < 0, s, lo)
        hi = np.where(f < 0, hi, s)
    s = 0.5 * (lo + hi)
    n = surface.normal(s, np.zeros_like(s))
    return surface.height(s, np.zeros_like(s)) + radius * n[:, 2]


def test_contact_points_lie_on_the_surface(arch):
    surface = tpkern.surfaces.Sphere(30.0)
    xy, _ = tpkern.sampling.cartesian_disc(4.0, spacing=0.02)
    path = tpkern.generate_toolpath(surface.sample(xy), tool=tpkern.Tool(radius=0.5),
                                    spiral=tpkern.Spiral(r_out=3.0, feed=0.1))
    # a linear interpolant of a sphere sags below it by about (circumradius)^2 / (2 R) =
    # h^2 / (4 R) on grid cells; the contact triangles are slightly larger images of them
    sag = np.abs(path.cz - surface.height(path.cx, path.cy)).max()
    assert sag < 0.02 ** 2 / (2 * 30.0)
    # the contact sits r_T from the tool center
    dist = np.sqrt((path.x - path.cx) ** 2 + (path.y - path.cy) ** 2 + (path.z - path.cz) ** 2)
    assert np.abs(dist - 0.5).max() < 1e-5


def test_high_order_mode_is_sub_nanometre_where_linear_is_209_nm(arch):
    # z1 b = 3 at 2.5E5 points, whole spiral (rim included): measured 0.0646 nm
    from tpkern.accuracy import z1_cloud

    path = tpkern.generate_toolpath(z1_cloud(3.0, 2.5e5), spiral=SPIRAL, interp="high-order")
    exact = tpkern.surfaces.CosineSurface(3.0).height(path.x, path.y)
    e = path_errors(path.z, exact)
    assert e["e_max"] < 0.1 and e["e_mean"] < 0.002
    # the contact points lie on the surface the cloud samples, r_T from the center
    dist = np.sqrt((path.x - path.cx) ** 2 + (path.y - path.cy) ** 2 + (path.z - path.cz) ** 2)
    assert np.abs(dist - 1.0).max() < 1e-12


def test_high_order_mode_refuses_a_rake_angle(arch):
    pts = tpkern.sampling.cartesian_disc(2.0, spacing=0.05)[0]
    with pytest.raises(tpkern.ToolpathParameterError, match="rake angle 0"):
        tpkern.generate_toolpath(np.column_stack([pts, np.zeros(len(pts))]),
                                 tool=tpkern.Tool(radius=0.5, rake_angle=5.0),
                                 spiral=tpkern.Spiral(r_out=1.0, feed=0.1), interp="high-order")
