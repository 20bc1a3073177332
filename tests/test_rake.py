"""Negative and positive rake angles on surfaces sloped at the axis: the global envelope."""
import numpy as np
import pytest

import tpkern
from tpkern.method.tool_center import tool_center_cloud
from tpkern.surfaces.analytic import OffAxis, Sphere, TiltedPlane, rake_projected_normal
from tpkern.surfaces.sampling import cartesian_disc
from tpkern.testing.reference import exact_envelope_height

SLOPED_20 = OffAxis(Sphere(-30.0), 30.0 * np.sin(np.radians(20.0)), 0.0)  # 20 deg at the axis


class Ridge:
    """A flat with a ridge 0.6 mm high, 0.8 mm out along +x: the far end of a 1 mm nose meets
    it (0.6 + sqrt(1 - 0.8^2) = 1.2 mm) while the bottom of the nose rests on the flat."""

    def height(self, x, y):
        return 0.6 * np.exp(-((np.asarray(x) - 0.8) / 0.1) ** 2) + 0.0 * np.asarray(y)


def test_reference_envelope_is_the_global_maximum_where_a_local_search_fails():
    xy = np.array([[0.0, 0.0], [0.05, 0.0]])
    z = exact_envelope_height(Ridge(), xy, 1.0)
    # brute force: the nose (rake 0) is the lower half circle in the radial-Z plane
    s = np.linspace(-1.0, 1.0, 400_001)
    brute = [np.max(Ridge().height(p[0] + s, 0.0) + np.sqrt(1.0 - s * s)) for p in xy]
    assert np.allclose(z, brute, atol=1e-9)
    # a search kept near the bottom of the nose (|s| <= 0.3 mm) stays on the flat: 1 mm,
    # 0.2 mm below the envelope, a gouge into the ridge
    local = [np.max(Ridge().height(p[0] + s[np.abs(s) <= 0.3], 0.0)
                    + np.sqrt(1.0 - s[np.abs(s) <= 0.3] ** 2)) for p in xy]
    assert np.allclose(local, 1.0, atol=1e-9) and np.all(z > 1.15)


def test_tool_centers_sit_in_their_own_rake_plane_to_the_last_bit():
    xy, _ = cartesian_disc(6.0, spacing=0.1)
    points = SLOPED_20.sample(xy)
    normals = SLOPED_20.normal(points[:, 0], points[:, 1])
    tool = tpkern.Tool(1.0, -30.0)
    centers, own = tool_center_cloud(points, normals, tool, center_rake_plane=True,
                                     with_own_plane=True)
    # independently: the offset at the center's own polar angle (numpy, no iteration)
    n_tilde = rake_projected_normal(normals[own], centers[own, 0], centers[own, 1], -30.0)
    again = points[own] + tool.radius * n_tilde
    assert np.abs(again - centers[own]).max() < 1e-12
    # the points that have no such center lie around the rake angle's hole at the axis
    # (r_T sin 30 = 0.5 mm, widened by the slope)
    rho = np.hypot(points[~own, 0], points[~own, 1])
    assert (~own).sum() > 0 and rho.max() < 1.5 * tool.radius


@pytest.fixture(scope="module")
def sloped_cloud():
    tpkern.init("cpu")
    xy, _ = cartesian_disc(5.0, spacing=0.02)
    return xy


@pytest.mark.parametrize("surface, rake", [(SLOPED_20, -25.0), (SLOPED_20, 5.0),
                                           (SLOPED_20, -30.0), (TiltedPlane(10.0), -25.0)])
def test_default_path_meets_the_global_envelope_near_the_axis(sloped_cloud, surface, rake):
    """Within 0.1 nm of the exact global envelope from 0.05 mm out (before: micrometres
    at -25 deg and 17 nm at +5 deg on a surface sloped 20 deg at the axis)."""
    points = surface.sample(sloped_cloud)
    path = tpkern.generate_toolpath(points, tool=tpkern.Tool(1.0, rake),
                                    spiral=tpkern.Spiral(r_out=3.0, feed=0.05))
    rho = np.hypot(path.x, path.y)
    keep = rho >= 0.05
    exact = exact_envelope_height(surface, np.column_stack([path.x, path.y])[keep], 1.0, rake)
    e = np.abs(path.z[keep] - exact) * 1e6
    assert e.max() <= 0.1, (e.max(), rho[keep][np.argmax(e)])
    assert path.stats.axis_zone_radius > 0


def test_contact_kernel_is_the_numpy_solve():
    """The Taichi contact kernel against its NumPy twin (numpy.linalg.qr, vectorised golden
    section): heights within 1e-12 mm; the contacts' XY within 1e-6 mm (the maximum is flat
    in the nose angle, so its place is set to ~1e-7 rad only)."""
    from tpkern.method.contact import contact_heights_kernel
    from tpkern.testing.reference import contact_heights_numpy as contact_heights

    tpkern.init("cpu")
    surface = OffAxis(Sphere(-30.0), 10.0, 0.0)
    points = surface.sample(cartesian_disc(4.0, spacing=0.04)[0])
    query = cartesian_disc(2.0, spacing=0.1)[0]
    guess = np.column_stack([query + np.array([0.2, 0.0]), np.zeros(len(query))])
    for rake in (-25.0, 0.0, 5.0):
        tool = tpkern.Tool(1.0, rake)
        z_numpy, c_numpy = contact_heights(points, query, tool, contact_guess=guess, refits=1)
        z_kernel, c_kernel = contact_heights_kernel(points, query, tool, guess, refits=1)
        assert np.abs(z_numpy - z_kernel).max() < 1e-12
        assert np.abs(c_numpy - c_kernel).max() < 1e-6
