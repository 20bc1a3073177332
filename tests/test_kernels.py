"""Every kernel against an independent NumPy/SciPy reference (tpkern.testing.reference)."""
import numpy as np
import pytest

import tpkern
from tpkern.kernels import covariance
from tpkern.method.linear import linear_weights
from tpkern.method.tool_center import offset_cloud
from tpkern.testing import reference

NM = 1e-6  # mm


def grid_points(n=41, h=0.1):
    g = (np.arange(n) - n // 2) * h
    x, y = np.meshgrid(g, g)
    return np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])


@pytest.mark.parametrize("k", [3, 5, 9, 13, 32])
def test_knn_matches_brute_force_on_scattered_points(arch, rng, k):
    pts = np.column_stack([rng.uniform(-3, 3, (3000, 2)), rng.normal(size=3000)])
    idx, dist = tpkern.nearest_neighbours(pts, k)
    assert np.array_equal(idx, reference.knn_brute_force(pts, k))
    assert idx[:, 0].tolist() == list(range(len(pts)))  # the point itself comes first
    assert np.all(np.diff(dist, axis=1) >= 0)


@pytest.mark.parametrize("k", [5, 9, 13])
def test_knn_breaks_grid_ties_by_index(arch, k):
    pts = grid_points()
    idx, _ = tpkern.nearest_neighbours(pts, k)
    assert np.array_equal(idx, reference.knn_brute_force(pts, k))


def test_knn_of_outside_queries(arch, rng):
    pts = np.column_stack([rng.uniform(0, 1, (500, 2)), np.zeros(500)])
    query = rng.uniform(-2, 3, (200, 2))
    idx, _ = tpkern.nearest_neighbours(pts, 7, query=query)
    assert np.array_equal(idx, reference.knn_brute_force(pts, 7, query))


@pytest.mark.parametrize("k", [3, 13, 32])
def test_knn_searches_ring_after_ring_across_a_hole(arch, rng, k):
    """Queries in an annulus's empty middle search many rings, whose rows the grid's edges
    clip on either side: the same neighbours as brute force."""
    angle, radius = rng.uniform(0, 2 * np.pi, 2000), rng.uniform(0.8, 1.0, 2000)
    pts = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(2000)])
    query = np.vstack([rng.uniform(-0.3, 0.3, (100, 2)), rng.uniform(-1.5, 1.5, (100, 2))])
    idx, _ = tpkern.nearest_neighbours(pts, k, query=query)
    assert np.array_equal(idx, reference.knn_brute_force(pts, k, query))


def test_z_order_visits_a_grid_quadrant_by_quadrant(rng):
    """z_order walks an 8 x 8 grid, given shuffled, along the Morton curve: the bits of x and
    y interleaved (x in the even bits). A far corner point sets the box so that the grid's
    steps are exactly 8192 of its 65536; NaN rows and tiny inputs still give a permutation."""
    from tpkern.method.neighbours import z_order

    ix, iy = np.meshgrid(np.arange(8), np.arange(8))
    cells = np.column_stack([ix.ravel(), iy.ravel()])[rng.permutation(64)]
    code = sum(((cells[:, 0] >> b) & 1) << (2 * b) | ((cells[:, 1] >> b) & 1) << (2 * b + 1)
               for b in range(3))
    corner = 65535 / 8192  # exact in binary: the box's side, so a grid step is 8192 cells
    order = z_order(np.vstack([cells - 3.0, [[corner - 3.0, corner - 3.0]]]))
    assert order[-1] == 64 and np.array_equal(code[order[:-1]], np.arange(64))
    with_nan = np.vstack([cells * 1.0, [[np.nan, 2.0]]])
    assert np.array_equal(np.sort(z_order(with_nan)), np.arange(65))
    assert z_order(np.zeros((0, 2))).size == 0 and np.array_equal(z_order(np.ones((1, 2))), [0])


def test_kernels_walking_the_cell_order_answer_every_point_in_its_own_row(arch, rng):
    """The per-point kernels visit a cloud in its cell order: a scattered cloud shuffled
    gives each point the same normal, quadratic slope and flank fit as before, bit for bit
    (no distance ties, so the same neighbours summed in the same order), and an index of
    other points is refused rather than leaving rows unvisited."""
    from tpkern.method.envelope import flank_jets
    from tpkern.method.neighbours import build_cell_index
    from tpkern.method.normals import quadratic_fit_normals

    xy = rng.uniform(-1.0, 1.0, (3000, 2))
    pts = np.column_stack([xy, 0.05 * xy[:, 0] ** 2 + 0.02 * np.sin(3 * xy[:, 1])])
    perm = rng.permutation(len(pts))
    shuffled = pts[perm]
    assert np.array_equal(tpkern.estimate_normals(shuffled, 5),
                          tpkern.estimate_normals(pts, 5)[perm])
    assert np.array_equal(quadratic_fit_normals(shuffled), quadratic_fit_normals(pts)[perm])
    jets, residual, chord = flank_jets(pts, build_cell_index(pts))
    jets_s, residual_s, chord_s = flank_jets(shuffled, build_cell_index(shuffled))
    assert np.array_equal(jets_s, jets[perm]) and np.array_equal(residual_s, residual[perm])
    assert np.array_equal(chord_s, chord[perm])
    with pytest.raises(ValueError, match="cell index holds 2999 points, the cloud 3000"):
        tpkern.estimate_normals(pts, 5, index=build_cell_index(pts[1:]))


def test_index_refuses_points_without_a_finite_xy(arch, rng):
    """A NaN or infinite x or y would give the index a NaN box: refused by name and count."""
    from tpkern.errors import CloudGeometryError
    from tpkern.method.neighbours import build_cell_index

    pts = rng.normal(size=(1000, 3))
    pts[17, 1] = np.nan
    pts[400, 0] = np.inf
    with pytest.raises(CloudGeometryError, match="2 point.s. with a NaN or infinite x or y"):
        build_cell_index(pts)
    pts[:, :2] = np.nan_to_num(pts[:, :2], nan=0.0, posinf=0.0)
    pts[5, 2] = np.nan  # a height dropout does not stop the index of XY
    assert build_cell_index(pts).cell_point.size == 1000


@pytest.mark.parametrize("cloud", ["grid", "scattered"])
def test_flank_fits_started_from_the_normals_neighbours_are_the_same_fits(arch, rng, cloud,
                                                                         monkeypatch):
    """The flank fits' 21-nearest search, handed each point's 9 nearest from the quadratic
    normals, finds the same 21 in the same order: the same fits to the bit, on a grid (whose
    equal distances the index order breaks) and on scattered points. Lists that cannot be
    the nearest of these points (too long, another cloud's) are refused."""
    from tpkern.method.envelope import JET_NEIGHBOURS, flank_jets
    from tpkern.method.folds import FOLD_NEIGHBOURS
    from tpkern.method.neighbours import build_cell_index
    from tpkern.method.normals import quadratic_fit_normals

    # the search itself: a grid's points would read their stencil from a lattice index
    monkeypatch.setattr("tpkern.method.envelope.lattice_index", lambda points: None)
    if cloud == "grid":
        pts = grid_points(n=61, h=0.01)
        pts[:, 2] = np.abs(pts[:, 0] - 0.05) * 0.3 + pts[:, 1] ** 2  # a kink along x = 0.05
    else:
        xy = rng.uniform(-1.0, 1.0, (4000, 2))
        pts = np.column_stack([xy, np.abs(xy[:, 0]) * 0.2 + 0.05 * xy[:, 1] ** 3])
    index = build_cell_index(pts)
    known = np.empty((len(pts), FOLD_NEIGHBOURS), dtype=np.int32)
    quadratic_fit_normals(pts, index=index, neighbour_index=known)
    searched = flank_jets(pts, index)
    started = flank_jets(pts, index, known)
    assert all(np.array_equal(a, b) for a, b in zip(started, searched))
    assert searched[1].max() > 1e-4  # the kink is there: fits that straddle it
    with pytest.raises(ValueError, match="do not fit"):
        flank_jets(pts, index, np.zeros((len(pts), JET_NEIGHBOURS + 1), dtype=np.int32))
    with pytest.raises(ValueError, match="do not fit"):
        flank_jets(pts, index, known[1:])


def test_smallest_eigenpair_matches_numpy_eigh(arch, rng):
    # random SPD matrices and flat-patch covariances (one eigenvalue ~1e-10 of the others)
    a = rng.normal(size=(2000, 3, 3))
    spd = a @ np.swapaxes(a, 1, 2)
    flat = rng.normal(size=(2000, 20, 3)) * np.array([1.0, 0.7, 1e-5])
    flat -= flat.mean(axis=1, keepdims=True)
    mats = np.concatenate([spd, np.einsum("nki,nkj->nij", flat, flat)])
    value = np.empty(len(mats))
    vector = np.empty((len(mats), 3))
    covariance.smallest_eigvec_batch(mats, value, vector)
    w, v = np.linalg.eigh(mats)
    ref = v[:, :, 0]
    sign = np.sign(np.sum(ref * vector, axis=1))[:, None]
    # an eigenvector is determined to eps * largest / gap: compare where the gap is not tiny
    # (every surface neighbourhood: its gap is ~ the in-plane spread), residuals everywhere
    gap = (w[:, 1] - w[:, 0]) / w[:, 2]
    conditioned = gap > 1e-3
    assert conditioned[2000:].all()
    assert np.abs(vector - sign * ref)[conditioned].max() < 1e-12
    scale = w[:, 2]
    assert (np.abs(value - w[:, 0]) / scale).max() < 1e-12
    residual = np.einsum("nij,nj->ni", mats, vector) - value[:, None] * vector
    assert (np.linalg.norm(residual, axis=1) / scale).max() < 1e-13


@pytest.mark.parametrize("k", [3, 5, 9, 13])
def test_normals_match_numpy_plane_fit(arch, rng, k):
    xy = rng.uniform(-5, 5, (5000, 2))
    pts = tpkern.surfaces.analytic.CosineSurface(3.0).sample(xy)
    normals = tpkern.estimate_normals(pts, k)
    nb = reference.knn_brute_force(pts, k)
    ref = reference.normals_numpy(pts, nb)
    # a normal is determined to about eps * largest / (middle - smallest) eigenvalue
    d = pts[nb] - pts[nb].mean(axis=1, keepdims=True)
    w = np.linalg.eigvalsh(np.einsum("nki,nkj->nij", d, d))
    gap = (w[:, 1] - w[:, 0]) / w[:, 2]
    error = np.abs(normals - ref).max(axis=1)
    assert np.all(error <= 1e-15 + 1e-14 / gap)
    assert error[gap > 1e-2].max() < 1e-12
    assert np.all(normals[:, 2] > 0)


def test_normals_of_a_plane_are_exact(arch):
    pts = grid_points()
    pts[:, 2] = 0.2 * pts[:, 0] - 0.1 * pts[:, 1] + 3.0
    n = tpkern.estimate_normals(pts, 5)
    exact = np.array([-0.2, 0.1, 1.0]) / np.sqrt(1.05)
    assert np.abs(n - exact).max() < 1e-14


@pytest.mark.parametrize("rake", [0.0, 7.5, -12.0])
def test_tool_center_matches_closed_form(arch, rng, rake):
    xy = rng.uniform(-4, 4, (4000, 2))
    xy[0] = 0.0  # the spindle-axis point: theta = 0
    surface = tpkern.surfaces.analytic.EvenAsphere(radius=-30.0, conic=-0.5, coefficients=(1e-5,))
    pts = surface.sample(xy)
    normals = surface.normal(xy[:, 0], xy[:, 1])
    tool = tpkern.Tool(radius=0.8, rake_angle=rake)
    v = tpkern.tool_center_cloud(pts, normals, tool)
    assert np.abs(v - reference.tool_center_numpy(pts, normals, 0.8, rake)).max() < 1e-14
    assert np.allclose(np.linalg.norm(v - pts, axis=1), 0.8, atol=1e-14)


@pytest.mark.parametrize("rake", [0.0, 7.5, -12.0])
def test_tool_centers_by_ratios_are_the_seeds_within_1e_12_nm(arch, rng, rake):
    """A gridded cloud's rake planes from x / rho and y / rho instead of atan2, sin and cos:
    against the seed's arithmetic and the NumPy twin within 1e-12 mm (1e-6 nm), the axis
    point (theta = 0) included."""
    xy = rng.uniform(-4, 4, (4000, 2))
    xy[0] = 0.0
    surface = tpkern.surfaces.analytic.EvenAsphere(radius=-30.0, conic=-0.5, coefficients=(1e-5,))
    pts, normals = surface.sample(xy), surface.normal(xy[:, 0], xy[:, 1])
    tool = tpkern.Tool(radius=0.8, rake_angle=rake)
    fast = offset_cloud(pts, normals, tool, by_ratios=True)
    seed = tpkern.tool_center_cloud(pts, normals, tool)
    assert 0 < np.abs(fast - seed).max() < 1e-12 or rake == 0.0  # not the same arithmetic
    assert np.abs(fast - seed).max() < 1e-12
    assert np.abs(fast - reference.tool_center_numpy(pts, normals, 0.8, rake)).max() < 1e-12


def test_tool_center_of_rotationally_symmetric_surface_is_the_normal_offset(arch, rng):
    # the normal of a sphere centred on the axis lies in the radial plane: no projection
    xy = rng.uniform(-4, 4, (2000, 2))
    sphere = tpkern.surfaces.analytic.Sphere(25.0)
    pts, n = sphere.sample(xy), sphere.normal(xy[:, 0], xy[:, 1])
    v = tpkern.tool_center_cloud(pts, n, tpkern.Tool(radius=1.0))
    assert np.abs(v - (pts + n)).max() < 1e-14


@pytest.mark.parametrize("kwargs", [dict(r_out=2.0, feed=0.05, angle_step=1.0),
                                    dict(r_out=1.5, r_in=0.25, feed=0.013, angle_step=0.7),
                                    dict(r_out=1.0, feed=0.1, angle_step=3.0, start_angle=15.0,
                                         direction=-1)])
def test_spiral_matches_closed_form(arch, kwargs):
    c, xy = tpkern.spiral_points(tpkern.Spiral(**kwargs))
    c_ref, xy_ref = reference.spiral_numpy(**kwargs)
    assert c.shape == c_ref.shape
    assert np.abs(c - c_ref).max() < 1e-9
    assert np.abs(xy - xy_ref).max() < 1e-12
    assert np.isclose(np.hypot(*xy[-1]), kwargs.get("r_in", 0.0), atol=1e-12)


def test_spiral_arc_length_cap(arch):
    spiral = tpkern.Spiral(r_out=5.0, feed=0.1, angle_step=2.0, max_arc_length=0.05)
    c, xy = tpkern.spiral_points(spiral)
    steps = np.diff(c)
    rho = np.hypot(xy[:, 0], xy[:, 1])
    arc = np.deg2rad(steps) * rho[:-1]
    assert steps.max() <= 2.0 + 1e-12
    assert arc.max() <= 0.05 * (1 + 1e-12)
    capped = rho[:-1] > 0.05 / np.deg2rad(2.0) * 1.01
    assert np.allclose(arc[capped], 0.05, rtol=1e-9)
    free = rho[:-2] < 0.05 / np.deg2rad(2.0) * 0.99  # the last step only reaches the axis
    assert np.allclose(steps[:-1][free], 2.0)


def test_linear_interpolation_matches_scipy_delaunay(arch, rng):
    centers = np.column_stack([rng.uniform(-1, 1, (4000, 2)), np.zeros(4000)])
    centers[:, 2] = np.sin(3 * centers[:, 0]) * np.cos(2 * centers[:, 1])
    query = rng.uniform(-0.9, 0.9, (3000, 2))
    w = linear_weights(centers, query)
    z = w.apply(centers[:, 2])
    ref = reference.linear_scipy(centers, centers[:, 2], query)
    assert np.abs(z - ref).max() < 1e-12
    assert np.mean(w.status == 0) > 0.99  # proven Delaunay by the kernel; the rest by patches


def test_linear_interpolation_on_exact_grid_is_consistent(arch):
    # cocircular cells: one diagonal per cell for all its queries, so a bilinear-free
    # function (z = x + 2y) is reproduced exactly and z = x*y gets a single triangulation
    centers = grid_points(21, 0.05)
    centers[:, 2] = centers[:, 0] * centers[:, 1]
    g = np.linspace(-0.45, 0.45, 301)
    qx, qy = [a.ravel() for a in np.meshgrid(g, g)]
    w = linear_weights(centers, np.column_stack([qx, qy]))
    diagonals = {tuple(sorted(t)) for t in w.triangle.tolist()}
    cells = {(int(np.floor(x / 0.05)), int(np.floor(y / 0.05))) for x, y in zip(qx, qy)}
    assert len(diagonals) <= 2 * len(cells) + 4 * 18  # two triangles a cell (edges shared)
    plane = centers[:, 0] + 2 * centers[:, 1]
    assert np.abs(w.apply(plane) - (qx + 2 * qy)).max() < 1e-13


def test_point_outside_the_cloud_is_an_error(arch):
    centers = grid_points(11, 0.1)
    with pytest.raises(tpkern.BeyondCloudError, match="covers radius"):
        linear_weights(centers, np.array([[0.0, 0.0], [2.0, 0.0]]))


def test_cubic_fit_beyond_the_cloud_is_an_error_inside_its_hull_is_not(arch):
    from tpkern.method.cubic import cubic_weights
    from tpkern.method.linear import covered_radius

    centers = grid_points(41, 0.06)  # the square [-1.2, 1.2]^2
    covered = covered_radius(centers)
    assert covered < 1.15  # a conservative estimate: the square's corners reach 1.7
    corner = np.array([[1.15, 1.15], [-1.1, 1.19]])  # beyond covered, inside the square
    fit = cubic_weights(centers, corner, covered=covered)
    product = fit.apply(centers[:, 0] * centers[:, 1])
    assert np.abs(product - corner[:, 0] * corner[:, 1]).max() < 1e-12
    with pytest.raises(tpkern.BeyondCloudError, match="covers radius"):
        cubic_weights(centers, np.array([[0.0, 0.0], [1.25, 0.0]]), covered=covered)


def test_the_arch_fixture_resets_taichi_after_each_test(pytester):
    """Its docstring promised a reset after each test; it used to leave Taichi running."""
    pytester.makepyfile("""
        from tpkern import runtime

        def test_runs_on_its_arch(arch):
            assert runtime.current_arch() == arch

        def test_after_it_nothing_runs():
            assert runtime.current_arch() is None
    """)
    from tpkern import runtime

    runtime.reset()
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider", "-q")
    result.assert_outcomes(passed=2)


def test_cut_kernel_matches_its_numpy_twin(arch, rng):
    """The nose envelope of a wavy spiral path at scattered positions, against the NumPy
    twin (np.interp at every pass): within 1e-12 mm, inf where the nose never reaches."""
    from tpkern.kernels import cutting

    c = np.arange(0.0, 5 * 360.0 + 1e-9, 3.0)
    X = 1.0 - 0.15 * c / 360.0
    z = 0.3 + 0.01 * np.sin(np.radians(7 * c)) + 0.002 * X
    xy = rng.uniform(-1.2, 1.2, (4000, 2))
    cut = np.empty(len(xy))
    cutting.cut_heights(xy, c, X, z, 0.2, cut, np.zeros(2), 0.0, 0.0)
    twin = reference.cut_heights_numpy(xy, c, X, z, 0.2)
    assert np.array_equal(np.isinf(cut), np.isinf(twin)) and np.isinf(cut).any()
    finite = np.isfinite(cut)
    assert np.abs(cut[finite] - twin[finite]).max() < 1e-12


def test_cut_kernel_with_an_edge_profile_matches_its_numpy_twin(arch, rng):
    """The same with a measured edge's profile (40 nm of cos 3 phi on a 0.2 mm nose) in
    place of the arc: within 1e-12 mm, inf where the edge's reach ends."""
    from tpkern.kernels import cutting
    from tpkern.tool.edge import ToolEdge

    phi = np.radians(np.linspace(-45, 45, 181))
    edge = ToolEdge.from_samples(0.2, None, phi, 40e-6 * np.cos(3 * phi), smoothing=1e-12)
    first, step, heights = edge.profile(2001)
    c = np.arange(0.0, 5 * 360.0 + 1e-9, 3.0)
    X = 1.0 - 0.15 * c / 360.0
    z = 0.3 + 0.01 * np.sin(np.radians(7 * c)) + 0.002 * X
    xy = rng.uniform(-1.2, 1.2, (4000, 2))
    cut = np.empty(len(xy))
    cutting.cut_heights(xy, c, X, z, 0.2, cut, heights, first, step)
    twin = reference.cut_heights_numpy(xy, c, X, z, 0.2, (first, step, heights))
    assert np.array_equal(np.isinf(cut), np.isinf(twin)) and np.isinf(cut).any()
    finite = np.isfinite(cut)
    assert np.abs(cut[finite] - twin[finite]).max() < 1e-12


def test_sector_reach_kernel_matches_its_numpy_twin(arch, rng):
    from tpkern.kernels import offset

    centers = np.column_stack([rng.normal(size=(5000, 2)), np.zeros(5000)])
    centers[0, :2] = 0.0  # the axis: polar angle 0 by the documented choice
    outer = np.zeros(97)
    offset.sector_reach(centers, outer)
    # the same sector for every point; the radii to the last bit of sqrt (1e-15 mm)
    assert np.abs(outer - reference.sector_reach_numpy(centers, 97)).max() < 1e-15 * 4


def test_quadratic_slopes_are_the_jets_columns_to_the_bit(arch, rng):
    """The normals' kernel writes the jets' f_x, f_y, k-th distance and residual into arrays
    of their own: the same values, bit for bit; and marks the points whose XY repeats."""
    from tpkern.kernels import quadratic
    from tpkern.method.neighbours import build_cell_index

    xy = rng.uniform(-1, 1, (3000, 2))
    xy[11] = xy[5]
    pts = np.column_stack([xy, np.cos(2 * xy[:, 0]) * np.sin(3 * xy[:, 1])])
    index = build_cell_index(pts)
    jet = np.empty((len(pts), 7))
    quadratic.quadratic_jets(pts, 9, *index.kernel_args(), jet)
    slope, reach, residual = np.empty((2, len(pts))), np.empty(len(pts)), np.empty(len(pts))
    twins = np.empty(len(pts), dtype=np.int32)
    quadratic.quadratic_slopes(pts, 9, *index.kernel_args(), slope, reach, residual, twins,
                               np.empty((1, 0), dtype=np.int32))
    assert np.array_equal(slope, jet[:, :2].T) and np.array_equal(reach, jet[:, 5])
    assert np.array_equal(residual, jet[:, 6])
    assert np.flatnonzero(twins).tolist() == [5, 11]


def test_quadratic_jets_match_numpy_lstsq(arch, rng):
    """The jets behind quadratic-fit normals and the cut checks: the uniform quadratic of
    the k nearest points, against numpy.linalg.lstsq, within 1e-9 of each derivative."""
    from tpkern.kernels import quadratic
    from tpkern.method.neighbours import build_cell_index

    xy = rng.uniform(-1, 1, (3000, 2))
    pts = np.column_stack([xy, np.cos(2 * xy[:, 0]) * np.sin(3 * xy[:, 1])])
    index = build_cell_index(pts)
    jet = np.empty((len(pts), 7))
    quadratic.quadratic_jets(pts, 12, *index.kernel_args(), jet)
    idx, _ = tpkern.nearest_neighbours(pts, 12)
    rows = rng.choice(len(pts), 50, replace=False)
    twin = reference.quadratic_fit_numpy(pts, idx[rows], pts[rows, :2])
    # the kernel's jet: f_x, f_y, f_xx, f_xy, f_yy, then the k-th neighbour's distance and
    # (a 7th column asked for) the fit's RMS residual, here against lstsq's of the same design
    assert np.abs(jet[rows, :5] - twin[:, 1:]).max() < 1e-9
    for row in rows[:10]:
        d = pts[idx[row]] - pts[row]
        design = np.column_stack([np.ones(12), d[:, 0], d[:, 1], d[:, 0] ** 2,
                                  d[:, 0] * d[:, 1], d[:, 1] ** 2])
        fit = np.linalg.lstsq(design, d[:, 2], rcond=None)[0]
        rms = np.sqrt(np.mean((design @ fit - d[:, 2]) ** 2))
        assert abs(jet[row, 6] - rms) < 1e-9 * max(rms, 1e-6)


def test_the_command_line_keeps_freed_memory_for_the_next_array():
    """glibc's allocator is asked to reuse freed pages (the tiled run's windows): where the C
    library is glibc (this project's Linux CI) it takes effect."""
    import platform

    from tpkern.runtime import keep_freed_memory

    if platform.libc_ver()[0] != "glibc":  # pragma: no cover
        pytest.skip("mallopt is glibc's")
    assert keep_freed_memory() is True


def test_the_front_end_shortcuts_keep_kernels_and_class_kernels_working(arch):
    """tpkern reads each Taichi function's source once, and tells a kernel defined in a
    class (``@ti.data_oriented``) from a module's by the line its frame runs, read from the
    file's cached lines: both kinds still compile and run, and the source is looked up from
    the cache the second time."""
    import taichi as ti
    from taichi.lang import kernel_impl

    @ti.kernel
    def doubled(a: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in range(a.shape[0]):
            a[i] = 2.0 * a[i]

    @ti.data_oriented
    class Adder:
        def __init__(self, amount):
            self.amount = amount

        @ti.kernel
        def add(self, a: ti.types.ndarray(dtype=ti.f64, ndim=1)):
            for i in range(a.shape[0]):
                a[i] = a[i] + self.amount

    values = np.arange(4.0)
    doubled(values)
    Adder(0.5).add(values)
    assert values.tolist() == [0.5, 2.5, 4.5, 6.5]
    lookups = kernel_impl.getsourcelines.cache_info()
    doubled(values)  # compiled already: no second front-end pass
    assert kernel_impl.getsourcelines.cache_info().misses == lookups.misses
    assert lookups.hits + lookups.misses > 0


def test_weighted_sums_match_numpy_gather_and_einsum(arch, rng):
    """The interpolation's weighted sums against NumPy's gather and einsum, within 1e-15 of
    the values' size (the kernel sums in order, einsum may not); an empty slot (index -1,
    NaN weight) gives NaN, as NumPy's wrapped index does; per-point values (N,) keep their
    shape."""
    from tpkern.method.linear import weighted_sum

    values = rng.normal(size=(500, 4))
    index = rng.integers(0, 500, (300, 20)).astype(np.int32)
    weight = rng.normal(size=(300, 20))
    index[7, 3], weight[7, 3] = -1, np.nan
    got = weighted_sum(values, index, weight)
    expected = np.einsum("mkd,mk->md", values[index], weight)
    finite = np.isfinite(expected[:, 0])
    assert np.abs(got[finite] - expected[finite]).max() <= 1e-15 * 20 * np.abs(values).max()
    assert np.isnan(got[7]).all() and finite.sum() == 299
    flat = weighted_sum(values[:, 0], index, weight)
    assert flat.shape == (300,) and np.array_equal(flat, got[:, 0], equal_nan=True)


@pytest.mark.parametrize("shape", [(40, 57), (1, 1), (0, 5), (6, 0)])
def test_the_node_image_kernel_numbers_the_finite_nodes_row_major(arch, rng, shape):
    """window_nodes (a kernel, rows in parallel) against NumPy's flat indices of the same
    mask: the point of every node (-1 where none) and every point's flat node."""
    from tpkern.method.grid_fits import window_nodes

    finite = rng.random(shape) < 0.7
    if finite.size:
        finite[0, 0], finite[-1, -1] = False, True
    node_of, at = window_nodes(finite)
    expected_at = np.flatnonzero(finite.ravel())
    expected = np.full(shape, -1, dtype=np.int32)
    expected.ravel()[expected_at] = np.arange(expected_at.size)
    assert node_of.dtype == np.int32 and at.dtype == np.int64
    assert np.array_equal(node_of, expected) and np.array_equal(at, expected_at)
