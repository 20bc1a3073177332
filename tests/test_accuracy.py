"""End-to-end accuracy on the seed's cases and on surfaces with exact tool paths (nm)."""
import math

import numpy as np
import pytest

import tpkern
from tpkern.paper.accuracy import path_errors, z0_cloud, z0_tool_center_height, z1_cloud
from tpkern.surfaces.sampling import seed_spacing
from tpkern.testing import reference
from tpkern.testing.reference import cubic_weights_numpy

SPIRAL = tpkern.Spiral(r_out=10.0, feed=0.01, angle_step=1.0)


@pytest.mark.parametrize("b", [3.0, 1.0])
def test_z1_linear_error_is_the_interpolation_bound(arch, b):
    # linear e_max is k h^2 / 4 with k = b (pi/8)^2 (CONVENTIONS); the seed's 2.5E5 figures
    # are 209.34 nm (b = 3) and 69.80 nm (b = 1); ours must sit on the bound within 0.5 %
    n = 2.5e5
    path = tpkern.generate_toolpath(z1_cloud(b, n), spiral=SPIRAL, interp="linear")
    exact = tpkern.surfaces.analytic.CosineSurface(b).height(path.x, path.y)
    e = path_errors(path.z, exact)
    bound = b * (math.pi / 8) ** 2 * seed_spacing(n, 12.0) ** 2 / 4 * 1e6
    assert abs(e["e_max"] - bound) / bound < 0.005
    # e_mean within 2 % of the faithful scipy implementation (70.52 and 24.53 nm)
    assert e["e_mean"] == pytest.approx({3.0: 70.52, 1.0: 24.53}[b], rel=0.02)
    assert len(path) == 360001 and path.stats.points_dropped == 0


def test_z0_tilted_plane_linear(arch):
    # 2.5E5 points, alpha = 10 deg, rho >= 0.5 mm: e_max scales as h^2 from the seed's 4E6
    # 3.90 nm, i.e. ~62 nm; measured 56.79 nm
    path = tpkern.generate_toolpath(z0_cloud(10.0, 2.5e5), spiral=SPIRAL)
    exact = z0_tool_center_height(path.x, path.y, 10.0, 1.0)
    e = path_errors(path.z, exact, np.hypot(path.x, path.y) >= 0.5)
    assert e["e_max"] < 62.0
    assert e["e_mean"] < 1.0


@pytest.mark.parametrize("surface, name", [
    (tpkern.surfaces.analytic.Sphere(40.0), "concave sphere"),
    (tpkern.surfaces.analytic.Sphere(-25.0), "convex sphere"),
    (tpkern.surfaces.analytic.EvenAsphere(-30.0, -0.8, (2e-5, -1e-8)), "asphere"),
])
def test_rotationally_symmetric_surfaces_beat_or_match_faithful_scipy(arch, surface, name):
    # rotational symmetry: the normal lies in the radial plane, the tool center is the exact
    # normal offset v = w + r_T n, whose height at the spiral XY we solve by bisection
    xy, _ = tpkern.surfaces.sampling.cartesian_disc(6.0, n_points=6e4)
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
    surface = tpkern.surfaces.analytic.Sphere(30.0)
    xy, _ = tpkern.surfaces.sampling.cartesian_disc(4.0, spacing=0.02)
    path = tpkern.generate_toolpath(surface.sample(xy), tool=tpkern.Tool(radius=0.5),
                                    spiral=tpkern.Spiral(r_out=3.0, feed=0.1))
    # a linear interpolant of a sphere sags below it by about (circumradius)^2 / (2 R) =
    # h^2 / (4 R) on grid cells; the contact triangles are slightly larger images of them
    sag = np.abs(path.cz - surface.height(path.cx, path.cy)).max()
    assert sag < 0.02 ** 2 / (2 * 30.0)
    # the contact sits r_T from the tool center
    dist = np.sqrt((path.x - path.cx) ** 2 + (path.y - path.cy) ** 2 + (path.z - path.cz) ** 2)
    assert np.abs(dist - 0.5).max() < 1e-5


def test_cubic_mode_beats_linear_to_the_edge(arch):
    # z1 b = 3 at 2.5E5 points, whole spiral to the covered radius (11.95 mm): linear 209 nm;
    # cubic with the seed's plane-fit normals measured 30.49 nm (its edge error is the normals'
    # r_T d^2 / 2), with quadratic-fit normals far less
    cloud = z1_cloud(3.0, 2.5e5)
    spiral = tpkern.Spiral(feed=0.01)
    plane = tpkern.generate_toolpath(cloud, spiral=spiral, interp="cubic", normals="plane-fit")
    assert plane.spiral.r_out > 11.9
    exact = tpkern.surfaces.analytic.CosineSurface(3.0).height(plane.x, plane.y)
    assert path_errors(plane.z, exact)["e_max"] < 32.0
    quadratic = tpkern.generate_toolpath(cloud, spiral=spiral, interp="cubic")  # the default
    assert quadratic.stats.normals == "quadratic-fit"
    exact = tpkern.surfaces.analytic.CosineSurface(3.0).height(quadratic.x, quadratic.y)
    assert path_errors(quadratic.z, exact)["e_max"] < 0.2


def test_high_order_mode_is_sub_nanometre_where_linear_is_209_nm(arch):
    path = tpkern.generate_toolpath(z1_cloud(3.0, 2.5e5), spiral=tpkern.Spiral(feed=0.01),
                                    interp="high-order")
    exact = tpkern.surfaces.analytic.CosineSurface(3.0).height(path.x, path.y)
    e = path_errors(path.z, exact)
    assert e["e_max"] < 0.2 and e["e_mean"] < 0.05
    assert path.stats.normals == "quadratic-fit" and path.stats.neighbours == 9
    # the contact points lie r_T from the tool center
    dist = np.sqrt((path.x - path.cx) ** 2 + (path.y - path.cy) ** 2 + (path.z - path.cz) ** 2)
    assert np.abs(dist - 1.0).max() < 1e-12


@pytest.mark.parametrize("rake", [0.0, 5.0])
def test_high_order_mode_meets_the_exact_envelope_with_a_rake_angle(arch, rake):
    # an asphere and an off-axis paraboloid (sloped at the axis: the tool-center cloud folds
    # there and the contact is solved instead), against the envelope solved on the analytic
    # surface; 6E4 points in a 6 mm disc
    analytic = tpkern.surfaces.analytic
    surfaces = [analytic.EvenAsphere(-40.0, -0.7, (2e-6,)),
                analytic.OffAxis(analytic.EvenAsphere(-200.0, -1.0), 30.0)]
    xy, _ = tpkern.surfaces.sampling.cartesian_disc(6.0, n_points=6e4)
    tool = tpkern.Tool(radius=0.5, rake_angle=rake)
    for surface in surfaces:
        path = tpkern.generate_toolpath(surface.sample(xy), tool=tool, interp="high-order",
                                        spiral=tpkern.Spiral(r_out=5.0, feed=0.05,
                                                             angle_step=2.0))
        exact = reference.exact_envelope_height(surface, np.column_stack([path.x, path.y]),
                                                0.5, rake)
        assert path_errors(path.z, exact)["e_max"] < 0.5, surface
        assert np.abs(path.cz - surface.height(path.cx, path.cy)).max() < 1e-5  # 10 nm


def test_cubic_fit_kernel_matches_numpy_qr_and_reproduces_cubics(arch):
    from tpkern.method.cubic import cubic_weights
    from tpkern.method.neighbours import nearest_neighbours

    xy = tpkern.surfaces.sampling.halton_disc(3.0, 5000)
    cubic = tpkern.surfaces.analytic.XYPolynomial({(0, 0): 2.0, (1, 0): 0.3, (1, 1): -2e-2,
                                          (3, 0): 1e-3, (1, 2): -2e-3, (0, 3): 5e-4})
    centers = cubic.sample(xy)
    angle = np.linspace(0, 2 * np.pi, 50)
    query = np.vstack([np.random.default_rng(2).uniform(-2, 2, (200, 2)),
                       2.98 * np.column_stack([np.cos(angle), np.sin(angle)])])  # the rim
    fit = cubic_weights(centers, query)
    idx, dist = nearest_neighbours(centers, 20, query=query)
    assert np.array_equal(fit.index, idx)
    assert np.abs(fit.weight - cubic_weights_numpy(centers, query, idx, dist)).max() < 1e-12
    exact = cubic.height(*query.T)
    assert np.abs(fit.apply(centers[:, 2]) - exact).max() < 1e-13  # 1e-7 nm, rim included


def test_the_seeds_rake_plane_is_off_by_tens_of_nanometres_at_5_degrees(arch):
    # the seed takes the rake plane at the surface point's angle; the nose lies in the plane
    # at the tool center's. At beta = 5 deg, r_T = 0.5 on an asphere that is ~47 nm
    from tpkern.method.cubic import cubic_weights
    from tpkern.method.normals import quadratic_fit_normals

    surface = tpkern.surfaces.analytic.EvenAsphere(-40.0, -0.7, (2e-6,))
    xy, _ = tpkern.surfaces.sampling.cartesian_disc(6.0, n_points=6e4)
    points = surface.sample(xy)
    normals = quadratic_fit_normals(points)
    tool = tpkern.Tool(radius=0.5, rake_angle=5.0)
    query = np.array([[3.0, 1.0], [-2.0, 2.5]])
    exact = reference.exact_envelope_height(surface, query, 0.5, 5.0)
    for own_plane, low, high in ((False, 10.0, 200.0), (True, 0.0, 0.05)):
        centers = tpkern.tool_center_cloud(points, normals, tool, center_rake_plane=own_plane)
        z = cubic_weights(centers, query).apply(centers[:, 2])
        error = np.abs(z - exact).max() * 1e6
        assert low <= error < high, (own_plane, error)


def test_contact_solve_is_exact_on_a_quartic(arch):
    # a degree-4 fit reproduces a quartic, so the contact solve meets the envelope to 1e-6 nm
    from tpkern.testing.reference import contact_heights_numpy as contact_heights

    surface = tpkern.surfaces.analytic.XYPolynomial({(2, 0): 4e-3, (0, 2): -2e-3, (3, 1): 1e-5,
                                            (4, 0): -3e-6})
    xy, _ = tpkern.surfaces.sampling.cartesian_disc(2.0, spacing=0.02)
    query = np.random.default_rng(3).uniform(-1.0, 1.0, (400, 2))
    for rake in (0.0, 7.0):
        z, contact = contact_heights(surface.sample(xy), query, tpkern.Tool(0.3, rake))
        exact = reference.exact_envelope_height(surface, query, 0.3, rake)
        assert np.abs(z - exact).max() < 1e-12
        assert np.abs(contact[:, 2] - surface.height(contact[:, 0], contact[:, 1])).max() < 1e-12


def test_smoothing_is_exact_on_quartics_and_matches_weighted_least_squares(arch):
    from tpkern.method import smoothing
    from tpkern.method.neighbours import build_cell_index

    xy = tpkern.surfaces.sampling.halton_disc(2.0, 20_000)
    surface = tpkern.surfaces.analytic.XYPolynomial({(2, 0): 3e-2, (1, 1): -1e-2, (0, 2): 2e-2,
                                            (1, 0): 0.1, (3, 1): 2e-3, (0, 4): -1e-3})
    points = surface.sample(xy)
    smoothed = smoothing.smooth_heights(points, 0.15)
    assert np.abs(smoothed[:, 2] - points[:, 2]).max() < 1e-12  # 1e-6 nm, rim included
    holed = points[np.hypot(xy[:, 0] - 0.5, xy[:, 1] - 0.3) > 0.2]  # a dropout's edge too
    assert np.abs(smoothing.smooth_heights(holed, 0.15)[:, 2] - holed[:, 2]).max() < 1e-12
    # the kernel's fits against a weighted numpy least squares, inside and at the rim
    noisy = points.copy()
    noisy[:, 2] += np.random.default_rng(5).normal(0, 2e-6, len(points))
    index = build_cell_index(noisy)
    rim = int(np.argmax(np.hypot(*xy.T)))
    for degree, radius in ((4, 0.15), (6, 0.45)):
        lattice = smoothing.Lattice.covering(noisy, radius / smoothing.LATTICE_STEPS)
        nodes = lattice.around(noisy, np.array([0, 17, 4000, rim], dtype=np.int32))
        fits = smoothing.lattice_fits(noisy, index, lattice, radius, degree, nodes)
        for node, center in zip(nodes, lattice.centers(nodes)):
            near = np.flatnonzero(np.hypot(*(xy - center).T) < 0.5 * radius)  # the blend's
            if fits.usable[node] and near.size:
                twin = reference.local_polynomial_numpy(noisy, center, radius, degree, xy[near])
                u, v = (xy[near] - fits.expansion[node, :2]).T / radius
                terms = np.column_stack([u ** (d - b) * v ** b for d in range(degree + 1)
                                         for b in range(d + 1)])
                fitted = terms @ fits.coefficient[node]  # z0 is in its constant term
                assert np.abs(twin - fitted).max() < 1e-12  # 1e-6 nm
        assert fits.usable[nodes].mean() > 0.9
        assert fits.offset[nodes].max() > 0.2 > fits.offset[nodes].min()  # the rim's are cut
    # each smoothed height is the scipy B-spline blend of the numpy fits around it
    smoothed = smoothing.smooth_heights(noisy, 0.15)
    for row in (0, 17, 4000, rim):
        degree, radius = (6, 0.45) if row == rim else (4, 0.15)
        lattice = smoothing.Lattice.covering(noisy, radius / smoothing.LATTICE_STEPS)
        twin = reference.lattice_blend_numpy(noisy, row, (lattice.origin_x, lattice.origin_y),
                                             lattice.step, radius, degree)
        assert abs(twin - smoothed[row, 2]) < 1e-12
    # the noise falls to a third, and a curved surface keeps its shape
    assert np.std(smoothed[:, 2] - points[:, 2]) < 0.33 * np.std(noisy[:, 2] - points[:, 2])
    cosine = tpkern.surfaces.analytic.CosineSurface(1.0)
    curved = cosine.sample(xy)
    bias = np.abs(smoothing.smooth_heights(curved, 0.15)[:, 2] - curved[:, 2])
    inside = np.hypot(xy[:, 0], xy[:, 1]) < 1.5
    assert bias[inside].max() < 2e-10 and bias.max() < 4e-10  # 0.0002 nm inside, 0.0004 at most


def test_validate_all_writes_every_table_and_figure(tmp_path):
    from typer.testing import CliRunner

    from tpkern_cli import app

    result = CliRunner().invoke(app, ["validate", "--all", "--quick", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    text = (tmp_path / "validation.md").read_text()
    for heading in ("Table 1", "Fig. 6", "Table 2", "Fig. 9", "Fig. 10", "Table 3", "Table 4",
                    "Table 5", "Noise"):
        assert f"## {heading}" in text
    for picture in ("fig6_normals_vs_k.png", "fig9_z0_loops_4e4.png", "fig10_z0_loops_4e4.png"):
        assert (tmp_path / picture).read_bytes()[:4] == b"\x89PNG"
    assert "834.7" in text and "4.1599e-05" in text  # the paper's figures beside ours


def test_height_noise_opens_no_axis_zone_and_a_real_slope_does(rng):
    """The axis zone's slope cause is measured against its noise: z1 with 2 nm of noise
    (its fit's slope is noise) takes no zone, and its path near the axis stays within the
    noise (rms <= 1.5 nm, sigma = 2 nm); a slope of 0.001 under the same noise is kept."""
    from tpkern.method.axis_zone import axis_slope2
    from tpkern.surfaces.analytic import CosineSurface, TiltedPlane

    clean = z1_cloud(1.0, 2e5, tool_radius=1.0)
    noisy = clean.copy()
    noisy[:, 2] += rng.normal(0.0, 2e-6, len(noisy))
    assert axis_slope2(noisy) == 0.0
    path = tpkern.generate_toolpath(noisy, tool=tpkern.Tool(1.0),
                                    spiral=tpkern.Spiral(r_out=2.0, feed=0.05))
    assert path.stats.axis_zone_radius == 0.0 and path.stats.axis_contact_points == 0
    error = (path.z - CosineSurface(1.0).height(path.x, path.y))[np.hypot(path.x, path.y) < 1]
    assert np.sqrt(np.mean(error ** 2)) < 1.5e-6
    tilted = noisy.copy()
    tilted[:, 2] += TiltedPlane(np.degrees(np.arctan(1e-3))).height(tilted[:, 0],
                                                                      tilted[:, 1])
    assert axis_slope2(tilted) == pytest.approx(1e-6, rel=0.3)


def test_smoothed_noise_opens_no_axis_zone():
    """Smoothed noise leaves a real but tiny slope on the axis (its fit's residual is tiny
    too, so the slope counts): z1 with 2 nm of noise smoothed over 0.3 mm. Its error, r_T s^2
    / 2 at one spacing, is below the zone's tolerance, so no zone opens (it took a zone of
    exact solves before). Within two spacings of the axis, where a slope's singularity would
    show, the path departs from the exact solve by no more than farther out (+0.01 nm): what
    the smoothed noise leaves, not the slope."""
    from tpkern.method import contact, resolve_method
    from tpkern.method.axis_zone import AXIS_TOLERANCE_MM, axis_slope2
    from tpkern.method.smoothing import smooth_heights

    noisy = z1_cloud(1.0, 2e5, tool_radius=1.0)
    noisy[:, 2] += np.random.default_rng(3).normal(0.0, 2e-6, len(noisy))
    smoothed = smooth_heights(noisy, 0.3)
    slope2 = axis_slope2(smoothed)
    assert 1e-12 < slope2 < 2 * AXIS_TOLERANCE_MM  # a slope, and a small one
    tool = tpkern.Tool(1.0)
    path = tpkern.generate_toolpath(smoothed, tool=tool,
                                    spiral=tpkern.Spiral(r_out=0.6, feed=0.05))
    assert path.stats.axis_zone_radius == 0.0 and path.stats.axis_contact_points == 0
    normals = resolve_method("high-order").surface_normals(smoothed)
    exact, _ = contact.global_contact_heights(smoothed, normals,
                                              np.column_stack([path.x, path.y]), tool)
    departure = np.abs(path.z - exact)
    near = np.hypot(path.x, path.y) < 2 * 0.0476  # two spacings
    assert departure[near].max() < departure[~near].max() + 1e-8


def test_smoothing_solve_is_numpys_and_rejects_a_singular_system():
    """The normal equations' Cholesky kernel: numpy.linalg.solve's coefficients on a regular
    disc (relative 1e-10), and no fit on a disc that holds three rows of points only (a
    quartic in v is undetermined)."""
    from tpkern.kernels import smooth
    from tpkern.method import smoothing
    from tpkern.method.neighbours import build_cell_index

    node = smoothing.Lattice(0.0, 0.0, 1.0, 1, 1)  # one center, at the origin
    for rows, expect in ((np.arange(-0.5, 0.51, 0.05), 1), (np.array([-0.05, 0.0, 0.05]), 0)):
        x, y = [a.ravel() for a in np.meshgrid(np.arange(-0.5, 0.51, 0.01), rows)]
        points = np.column_stack([x, y, 0.1 * x ** 2 + 0.05 * y ** 3 + 0.01 * x * y])
        fits = smoothing.lattice_fits(points, build_cell_index(points), node, 0.45, 4,
                                      np.array([0]))
        assert fits.usable[0] == expect
        if expect:
            moments, rhs = np.empty((1, 45)), np.empty((1, 15))
            count, offset, expansion = np.empty(1, np.int32), np.empty(1), np.empty((1, 3))
            smooth.moments_kernel(4)(points, np.zeros((1, 2)), 0.45,
                                     *build_cell_index(points).kernel_args(), moments, rhs,
                                     count, offset, expansion)
            where = {ab: t for t, ab in enumerate(smooth.exponents(8))}
            terms = smooth.exponents(4)
            matrix = np.array([[moments[0, where[(a + c, b + d)]] for c, d in terms]
                               for a, b in terms])
            solved = np.linalg.solve(matrix, rhs[0])
            solved[0] += expansion[0, 2]
            assert np.allclose(fits.coefficient[0], solved, rtol=1e-10, atol=1e-15)


def test_the_points_nearest_the_axis_are_a_stable_sorts(rng):
    """The axis fit's points, found by partition: those of a stable sort of every radius,
    ties (a grid's rings) broken by index."""
    from tpkern.method.axis_zone import nearest_to_axis

    for n in (5, 12, 13, 1000, 100_000):
        points = rng.integers(-3, 4, (n, 3)).astype(float)  # a coarse grid: ties everywhere
        stable = np.argsort(np.hypot(points[:, 0], points[:, 1]), kind="stable")[:12]
        assert np.array_equal(nearest_to_axis(points, 12), stable)


def test_smoothing_radius_too_small_or_too_thin_is_a_clear_error():
    """A radius under ~3 spacings is refused before any lattice is built (its nodes would
    outnumber the points); one whose discs hold too few points at more than 1 % of them says
    where. Both name the radius."""
    from tpkern.errors import CloudGeometryError
    from tpkern.method.smoothing import smooth_heights

    xy, _ = tpkern.surfaces.sampling.cartesian_disc(2.0, spacing=0.02)
    points = tpkern.surfaces.analytic.CosineSurface(1.0).sample(xy)
    with pytest.raises(CloudGeometryError, match="radius 0.02 mm is too small"):
        smooth_heights(points, 0.02)
    line = np.column_stack([np.linspace(4.0, 4.4, 400), np.zeros(400), np.zeros(400)])
    with pytest.raises(CloudGeometryError, match="0.3 mm holds too few points around 400 "):
        smooth_heights(np.vstack([points, line]), 0.3)  # a scan line 2 mm off: no plane
