"""Clouds that are lattices (tpkern.method.lattice): found from x y z rows alone, turned and
shuffled or not, and interpolated in their own cells; scattered clouds are not taken for
one. The registration of a lattice measurement against its scattered twin."""
import numpy as np
import pytest

from tpkern.method.lattice import detect_lattice, interpolation_weights


def turned_lattice(spacing=0.04, turn_deg=17.0, n=41, decimals=None, seed=0):
    grid = np.arange(n) * spacing
    u, v = [a.ravel() for a in np.meshgrid(grid, grid)]
    t = np.radians(turn_deg)
    xy = np.column_stack([np.cos(t) * u - np.sin(t) * v + 0.3,
                          np.sin(t) * u + np.cos(t) * v - 0.7])
    if decimals is not None:
        xy = np.round(xy, decimals)
    order = np.random.default_rng(seed).permutation(len(xy))
    return xy[order], (u[order], v[order])


@pytest.mark.parametrize("turn", [0.0, 17.0, -33.0, 45.0])
def test_a_turned_shuffled_lattice_is_found_as_written(turn):
    xy, _ = turned_lattice(turn_deg=turn, decimals=6)
    lattice = detect_lattice(xy)
    assert lattice is not None
    assert lattice.spacing == pytest.approx((0.04, 0.04), abs=1e-9)
    assert abs((lattice.angle_deg - turn + 45.0) % 90.0 - 45.0) < 1e-4
    assert lattice.shape == (41, 41) and lattice.deviation_mm <= 1e-6  # 6 decimals
    # every point at its own node
    nodes = lattice.origin + np.outer(lattice.i, lattice.a) + np.outer(lattice.j, lattice.b)
    assert np.abs(nodes - xy).max() <= 1e-6


def test_a_rectangular_lattice_and_one_with_missing_nodes_are_found():
    x, y = [a.ravel() for a in np.meshgrid(np.arange(30) * 0.01, np.arange(20) * 0.025)]
    xy = np.column_stack([x, y])
    lattice = detect_lattice(xy)
    assert sorted(lattice.spacing) == pytest.approx([0.01, 0.025], abs=1e-12)
    column = np.abs(x - 0.12) > 1e-9  # a NaN column of a map, its rows dropped
    holed = detect_lattice(xy[column])
    assert holed is not None and holed.shape == lattice.shape


@pytest.mark.parametrize("cloud", ["random", "halton", "jittered"])
def test_scattered_clouds_are_no_lattice(cloud):
    from scipy.stats import qmc

    rng = np.random.default_rng(1)
    if cloud == "random":
        xy = rng.random((2000, 2))
    elif cloud == "halton":
        xy = qmc.Halton(d=2, seed=3).random(2000)
    else:  # a lattice whose points stray by 1 um: not one to interpolate by index
        xy, _ = turned_lattice()
        xy = xy + rng.normal(scale=1e-3, size=xy.shape)
    assert detect_lattice(xy) is None


def test_bilinear_in_the_cells_reproduces_a_bilinear_function_exactly():
    """z = a + b u + c v + d u v in the lattice's own coordinates is what bilinear
    interpolation reproduces; queries outside the lattice are NaN."""
    xy, (u, v) = turned_lattice(decimals=None)
    z = 1.0 + 2.0 * u - 3.0 * v + 5.0 * u * v
    rng = np.random.default_rng(2)
    qu, qv = rng.uniform(-0.2, 1.8, 4000), rng.uniform(-0.2, 1.8, 4000)
    t = np.radians(17.0)
    query = np.column_stack([np.cos(t) * qu - np.sin(t) * qv + 0.3,
                             np.sin(t) * qu + np.cos(t) * qv - 0.7])
    got = interpolation_weights(np.column_stack([xy, z]), query).apply(z)
    inside = (qu >= 0) & (qu <= 1.6) & (qv >= 0) & (qv <= 1.6)
    assert np.isfinite(got[inside]).all() and np.isnan(got[~inside]).all()
    exact = 1.0 + 2.0 * qu - 3.0 * qv + 5.0 * qu * qv
    assert np.abs(got[inside] - exact[inside]).max() < 1e-12


def test_a_dropout_leaves_the_cells_around_it_linear_on_their_three_nodes():
    """Beside a missing node a cell keeps the triangle of its three: a plane exactly; the
    half of the cell that touches the missing node is outside (NaN)."""
    xy, (u, v) = turned_lattice(n=11, spacing=0.1, decimals=None)
    missing = (np.abs(u - 0.5) < 1e-9) & (np.abs(v - 0.5) < 1e-9)
    xy, u, v = xy[~missing], u[~missing], v[~missing]
    plane = 0.5 + 0.25 * xy[:, 0] - 0.75 * xy[:, 1]
    t = np.radians(17.0)
    qu, qv = np.meshgrid(np.linspace(0.301, 0.699, 41), np.linspace(0.301, 0.699, 41))
    qu, qv = qu.ravel(), qv.ravel()
    query = np.column_stack([np.cos(t) * qu - np.sin(t) * qv + 0.3,
                             np.sin(t) * qu + np.cos(t) * qv - 0.7])
    got = interpolation_weights(np.column_stack([xy, plane]), query).apply(plane)
    exact = 0.5 + 0.25 * query[:, 0] - 0.75 * query[:, 1]
    finite = np.isfinite(got)
    assert np.abs(got[finite] - exact[finite]).max() < 1e-14
    # the diamond |u - 0.5| + |v - 0.5| < 0.1 around the dropout is outside; the rest is in
    diamond = np.abs(qu - 0.5) + np.abs(qv - 0.5) < 0.1 - 1e-9
    assert not finite[diamond].any() and finite[np.abs(qu - 0.5) + np.abs(qv - 0.5) > 0.1
                                              + 1e-9].all()


def test_a_lattice_measurement_registers_as_its_scattered_twin():
    """The same part measured on a turned lattice (interpolated in its cells) and on a
    scattered cloud of the same density (the lattice jittered, on its triangles): the six
    parameters agree within their uncertainties."""
    from tpkern.correction.registration import NAMES, moved, register_rigid
    from tpkern.surfaces.analytic import XYPolynomial

    surface = XYPolynomial({(2, 0): 0.004, (0, 2): 0.002, (1, 1): 0.001, (3, 0): 2e-4})
    grid = np.arange(-3.0, 3.0001, 0.1)
    gx, gy = [a.ravel() for a in np.meshgrid(grid, grid)]
    keep = np.hypot(gx, gy) <= 3.0
    nominal = np.column_stack([gx[keep], gy[keep], surface.height(gx[keep], gy[keep])])
    truth = np.array([0.004, -0.003, 2e-5, 1e-4, -5e-5, 2e-3])
    xy, _ = turned_lattice(spacing=0.06, n=121, turn_deg=17.0)
    xy = xy - xy.mean(axis=0)
    # the twin: every node jittered by up to a third of the spacing, no lattice left
    scattered = xy + np.random.default_rng(5).uniform(-0.02, 0.02, xy.shape)

    def measured(points_xy):
        # the part's surface where the nominal, moved by the truth, lies
        inside = np.hypot(*points_xy.T) <= 3.3
        p = points_xy[inside]
        back = moved(np.column_stack([p, np.zeros(len(p))]), -truth)[:, :2]  # ~ inverse
        return np.column_stack([p, surface.height(back[:, 0], back[:, 1]) + truth[2]])

    assert detect_lattice(measured(xy)[:, :2]) is not None
    assert detect_lattice(measured(scattered)[:, :2]) is None
    on_lattice = register_rigid(measured(xy), nominal)
    on_triangles = register_rigid(measured(scattered), nominal)
    for name in NAMES:
        if name in on_lattice.unobservable or name in on_triangles.unobservable:
            continue
        u = np.hypot(on_lattice.uncertainty[name], on_triangles.uncertainty[name])
        assert abs(on_lattice.values[name] - on_triangles.values[name]) <= 2 * u + 1e-12, name


def _sphere_lattice(spacing=0.02, half=2.0):
    from tpkern.surfaces.analytic import EvenAsphere
    from tpkern.types import GridInfo

    g = np.arange(-half, half + spacing / 2, spacing)
    x, y = np.meshgrid(g, g)
    z = EvenAsphere(radius=20.0).height(x, y)
    return x, y, z, GridInfo((-half, -half), (spacing, spacing), (len(g), len(g)))


def test_a_store_whose_grid_misstates_the_spacing_is_refused_naming_it(tmp_path):
    """Points on a 0.04 mm lattice, the grid attribute saying 0.05 mm: one line naming the
    file, the attribute and a point off it; no program written."""
    from typer.testing import CliRunner

    from tpkern.io.files import write_cloud
    from tpkern.types import Cloud, GridInfo
    from tpkern_cli import app

    g = np.arange(-1.0, 1.0001, 0.04)
    x, y = np.meshgrid(g, g)
    points = np.column_stack([x.ravel(), y.ravel(), (x * x + y * y).ravel() / 80])
    write_cloud(Cloud(points, kind="grid", grid=GridInfo((-1.0, -1.0), (0.05, 0.05),
                                                         (len(g), len(g)))),
                tmp_path / "map.zarr")
    result = CliRunner().invoke(app, ["toolpath", str(tmp_path / "map.zarr"), "-o",
                                      str(tmp_path / "part.nc"), "--dialect", "gcode",
                                      "--tool-radius", "0.5", "--feed", "0.05"])
    assert result.exit_code == 1
    line = " ".join(result.output.split())
    assert "map.zarr: attribute 'tpkern.grid'" in line and "spacing (0.05, 0.05) mm" in line
    assert "is on no node; the points' x step is 0.04 mm" in line
    assert not (tmp_path / "part.nc").exists()


def test_a_lattice_with_a_nan_column_gives_the_full_lattices_path():
    """A column of dropouts across the aperture (x = 0.4 mm): the fits beside it reach over
    it; the path is the full lattice's within 0.001 nm, no NaN."""
    import tpkern
    from tpkern.types import Cloud

    x, y, z, grid = _sphere_lattice()
    holed = z.copy()
    holed[:, 120] = np.nan
    kw = dict(tool=tpkern.Tool(radius=0.5), spiral=tpkern.Spiral(r_out=1.4, feed=0.02))
    full = tpkern.generate_toolpath(Cloud(np.column_stack([x.ravel(), y.ravel(), z.ravel()]),
                                          kind="grid", grid=grid), **kw)
    hole = tpkern.generate_toolpath(Cloud(np.column_stack([x.ravel(), y.ravel(),
                                                           holed.ravel()]),
                                          kind="grid", grid=grid), **kw)
    assert np.isfinite(hole.z).all()
    assert np.abs(hole.z - full.z).max() * 1e6 < 0.001


def test_a_one_node_wide_lattice_is_one_clear_line(tmp_path):
    from typer.testing import CliRunner

    from tpkern.io.files import write_cloud
    from tpkern.types import Cloud, GridInfo
    from tpkern_cli import app

    g = np.arange(-2.0, 2.0001, 0.04)
    write_cloud(Cloud(np.column_stack([g, np.zeros_like(g), g * g / 80]), kind="grid",
                      grid=GridInfo((-2.0, 0.0), (0.04, 0.04), (1, len(g)))),
                tmp_path / "line.zarr")
    result = CliRunner().invoke(app, ["toolpath", str(tmp_path / "line.zarr"), "-o",
                                      str(tmp_path / "part.nc"), "--dialect", "gcode",
                                      "--tool-radius", "0.5", "--feed", "0.05"])
    assert result.exit_code == 1
    assert "line.zarr" in result.output and "collinear" in result.output
    assert len(result.output.strip().splitlines()) <= 3  # one message, wrapped
    assert not (tmp_path / "part.nc").exists()


def test_the_stencil_normals_are_the_general_fits_and_skip_the_holes():
    """On a square lattice with dropouts the 3 x 3 stencil gives the general quadratic fit's
    slopes, residuals, reach and neighbours (to rounding); the points beside a dropout or at
    the edge take the general fit, bit for bit; a shuffled copy gives the same normals."""
    from tpkern.kernels import quadratic
    from tpkern.method.neighbours import build_cell_index, lattice_nodes
    from tpkern.method.normals import quadratic_fit_normals

    x, y, z, _ = _sphere_lattice(spacing=0.05, half=1.5)
    z = z + 1e-4 * np.sin(7 * x) * np.cos(5 * y) + 2e-6 * (x * x * y)  # more than a quadratic
    z[np.random.default_rng(3).random(z.shape) < 0.02] = np.nan
    keep = np.isfinite(z)
    points = np.ascontiguousarray(np.column_stack([x[keep], y[keep], z[keep]]))
    n = len(points)
    index = build_cell_index(points)
    general = {"slope": np.empty((2, n)), "reach": np.empty(n), "residual": np.empty(n),
               "twin": np.empty(n, dtype=np.int32), "near": np.empty((n, 9), dtype=np.int32)}
    quadratic.quadratic_slopes(points, 9, *index.kernel_args(), general["slope"],
                               general["reach"], general["residual"], general["twin"],
                               general["near"])
    residual, near = np.empty(n), np.empty((n, 9), dtype=np.int32)
    used = np.empty(n, dtype=np.int32)
    normal = quadratic_fit_normals(points, 9, index=index, residual=residual,
                                   neighbour_index=near, on_stencil=used)
    on = used == 1
    assert 0.7 < on.mean() < 0.95  # the holes' neighbours and the edge take the search
    fx, fy = -normal[:, 0] / normal[:, 2], -normal[:, 1] / normal[:, 2]
    assert np.abs(fx - general["slope"][0])[on].max() < 1e-12
    assert np.abs(fy - general["slope"][1])[on].max() < 1e-12
    assert np.abs(residual - general["residual"])[on].max() < 1e-15
    assert np.array_equal(near[on], general["near"][on])  # the search's order, ties too
    assert np.array_equal(near[on, 0], np.flatnonzero(on))  # itself first
    # and against an independent reference: numpy.linalg.lstsq on the same nine points
    from tpkern.testing.reference import quadratic_fit_numpy

    rows = np.flatnonzero(on)[::37]
    twin = quadratic_fit_numpy(points, near[rows], points[rows, :2])
    assert np.abs(fx[rows] - twin[:, 1]).max() < 1e-13  # slopes ~0.1: rounding only
    assert np.abs(fy[rows] - twin[:, 2]).max() < 1e-13
    # off the stencil: the general fit's own bits
    assert np.array_equal(residual[~on], general["residual"][~on])
    assert np.array_equal(fx[~on], (-normal[:, 0] / normal[:, 2])[~on])
    # the same lattice in another order: the same stencil normals, point for point (the
    # general fit's ties at the edge may go another way in another order)
    order = np.random.default_rng(4).permutation(n)
    assert lattice_nodes(points[order]) is not None
    used_again = np.empty(n, dtype=np.int32)
    again = quadratic_fit_normals(np.ascontiguousarray(points[order]), 9,
                                  on_stencil=used_again)
    assert np.array_equal(used_again, used[order])
    assert np.array_equal(again[used_again == 1], normal[order][used_again == 1])


def test_a_scattered_cloud_takes_no_stencil():
    from tpkern.method.neighbours import lattice_nodes

    x, y, z, _ = _sphere_lattice(spacing=0.05, half=1.0)
    jitter = np.random.default_rng(1).uniform(-1e-4, 1e-4, (x.size, 2))
    points = np.column_stack([x.ravel() + jitter[:, 0], y.ravel() + jitter[:, 1], z.ravel()])
    assert lattice_nodes(points) is None
    # a 0.05 x 0.1 mm grid is found as a square lattice with every other row empty: no 3 x 3
    # block is full, so no point takes the stencil (its 9 nearest are no block)
    image = lattice_nodes(np.column_stack([x.ravel(), 2 * y.ravel(), z.ravel()]))[0]
    full = np.ones((image.shape[0] - 2, image.shape[1] - 2), dtype=bool)
    for dj in range(3):
        for di in range(3):
            full &= image[dj:dj + image.shape[0] - 2, di:di + image.shape[1] - 2] >= 0
    assert not full.any()


def test_a_lattice_as_shuffled_xyz_rows_takes_the_stencil_and_its_gridded_path(tmp_path):
    """The same map as a gridded store and as an x y z file in shuffled order (an
    interferometer's export): both take the lattice's stencil for every full block and give
    the same tool path (z within 1e-6 nm; the general fits beside the rim may break ties in
    another order)."""
    import tpkern
    from tpkern.io.files import read_cloud, write_cloud
    from tpkern.method.neighbours import lattice_nodes
    from tpkern.types import Cloud

    x, y, z, grid = _sphere_lattice(spacing=0.02, half=1.6)
    z[np.hypot(x, y) > 1.6] = np.nan
    write_cloud(Cloud(np.column_stack([x.ravel(), y.ravel(), z.ravel()]), kind="grid",
                      grid=grid), tmp_path / "map.zarr")
    rows = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    rows = rows[np.isfinite(rows[:, 2])][np.random.default_rng(8).permutation(
        int(np.isfinite(z).sum()))]
    np.savetxt(tmp_path / "map.xyz", rows, fmt="%.17g")  # every bit of the map
    shuffled = read_cloud(tmp_path / "map.xyz")
    assert lattice_nodes(np.ascontiguousarray(shuffled.points)) is not None
    kw = dict(tool=tpkern.Tool(radius=0.5), spiral=tpkern.Spiral(r_out=1.2, feed=0.02))
    gridded = tpkern.generate_toolpath(read_cloud(tmp_path / "map.zarr"), **kw)
    again = tpkern.generate_toolpath(shuffled, **kw)
    assert np.abs(again.z - gridded.z).max() * 1e6 < 1e-6
