"""Non-smooth surfaces: lenslet arrays, steps, kinks, digs. Where the tool-center cloud folds
(concave kinks) or tears (convex kinks) the offsets of the two flanks no longer make one
smooth sheet; the run finds those places and says so."""
import numpy as np
import pytest
from typer.testing import CliRunner

import tpkern
from tpkern.method import resolve_method
from tpkern.method.folds import find_folds
from tpkern.paper.accuracy import z1_cloud
from tpkern.sampling import cartesian_disc
from tpkern.surfaces import (
    CosineSurface,
    DefectSurface,
    KinkedSurface,
    LensletArray,
    Sphere,
    StepSurface,
    TiltedPlane,
    lattice_centres,
)
from tpkern.testing.reference import exact_envelope_height

H = 0.0213  # the seed's spacing at 1E6 points in its 12 mm disc


def folds_of(points, rake=0.0, radius=0.5):
    method = resolve_method("high-order")
    normals = method.surface_normals(points)
    tool = tpkern.Tool(radius, rake)
    centers, kept = method.tool_centers(points, normals, tool)
    if kept is not None:
        centers = np.where(kept[:, None], centers, np.nan)
    return find_folds(points, normals, centers, tool)


@pytest.mark.parametrize("lattice", ["square", "hexagonal"])
def test_lattice_centres_are_the_nearest_lattice_points(rng, lattice):
    xy = rng.uniform(-3, 3, (5000, 2))
    if lattice == "square":
        nodes = np.array([(i, j) for i in range(-5, 6) for j in range(-5, 6)], float)
    else:
        row = np.sqrt(3) / 2
        nodes = np.array([(i + 0.5 * (j % 2), j * row) for i in range(-6, 7)
                          for j in range(-8, 9)], float)
    nearest = nodes[((xy[:, None] - nodes[None]) ** 2).sum(-1).argmin(1)]
    cx, cy = lattice_centres(xy[:, 0], xy[:, 1], 1.0, lattice)
    assert np.array_equal(np.column_stack([cx, cy]), nearest)


@pytest.mark.parametrize("surface", [LensletArray(1.0, 2.0, "hexagonal", False), StepSurface(),
                                     KinkedSurface(), DefectSurface(CosineSurface(0.1))])
def test_gradients_of_the_non_smooth_surfaces(rng, surface):
    xy = rng.uniform(-2, 2, (400, 2))
    e = 1e-7
    fx, fy = surface.gradient(xy[:, 0], xy[:, 1])
    nx = (surface.height(xy[:, 0] + e, xy[:, 1]) - surface.height(xy[:, 0] - e, xy[:, 1])) / 2 / e
    ny = (surface.height(xy[:, 0], xy[:, 1] + e) - surface.height(xy[:, 0], xy[:, 1] - e)) / 2 / e
    smooth = (np.abs(nx - fx) < 1e-5) & (np.abs(ny - fy) < 1e-5)
    assert smooth.mean() > 0.97  # all but the few probes that straddle a kink or a step


@pytest.mark.parametrize("rake", [0.0, 5.0, -25.0])
def test_smooth_surfaces_have_no_folds(rake):
    """No false alarm on the seed's and the smooth cases, axis included (a rake angle's hole
    and centers carried across the axis are the axis zone's, not a kink)."""
    xy, _ = cartesian_disc(2.5, spacing=2 * H)
    for points, radius in ((z1_cloud(3.0, 1e5), 1.0), (CosineSurface(1.0).sample(xy), 0.5),
                           (Sphere(3.0).sample(xy), 0.5), (Sphere(-3.0).sample(xy), 0.5),
                           (TiltedPlane(10.0).sample(xy), 0.5)):
        folds = folds_of(points, rake, radius)
        assert not folds.any.any()


@pytest.mark.parametrize("convex, kind", [(True, "crossed"), (False, "torn")])
def test_lenslet_boundaries_are_found(convex, kind):
    """Convex lenslets meet in valleys (the flanks' centers cross), concave ones in ridges
    (they tear apart); every point found lies near a cell boundary."""
    xy, _ = cartesian_disc(2.5, spacing=H)
    surface = LensletArray(1.0, 2.0, "square", convex)
    folds = folds_of(surface.sample(xy))
    found = getattr(folds, kind)
    assert found.sum() > 1000
    # distance to the nearest boundary of the square cells (half-integer lines)
    to_boundary = np.minimum(np.abs(np.abs(xy[:, 0] - np.round(xy[:, 0])) - 0.5),
                             np.abs(np.abs(xy[:, 1] - np.round(xy[:, 1])) - 0.5))
    reach = 0.5 * 0.26 + 3 * H  # r_T times the slope at the boundary, and a few spacings
    assert to_boundary[folds.any].max() < reach


def test_a_lenslet_path_warns_and_strict_refuses(tmp_path):
    xy, _ = cartesian_disc(2.0, spacing=2 * H)
    np.save(tmp_path / "lenslets.npy", LensletArray().sample(xy))
    from tpkern_cli import app

    common = ["toolpath", str(tmp_path / "lenslets.npy"), "--tool-radius", "0.5", "--r-out",
              "1.2", "--feed", "0.05"]
    result = CliRunner().invoke(app, [*common, "-o", str(tmp_path / "p.csv")])
    flat = " ".join(result.output.split())
    assert result.exit_code == 0 and "not smooth at the nose's scale" in flat
    strict = CliRunner().invoke(app, [*common, "-o", str(tmp_path / "s.csv"), "--strict"])
    assert strict.exit_code == 1 and not (tmp_path / "s.csv").exists()


@pytest.mark.xfail(strict=True, reason="the no-gouge envelope where the tool-center cloud "
                   "folds is not built yet: the path follows the cloud there")
def test_the_path_over_lenslets_does_not_gouge():
    """Tried as a new user would: convex lenslets (R = 2 mm, pitch 1 mm) under a 0.5 mm nose.
    The path interpolates across the crossed offsets of neighbouring cells and sits micrometres
    below the envelope of the surface (it would cut into the next lenslet)."""
    xy, _ = cartesian_disc(2.0, spacing=2 * H)
    surface = LensletArray(1.0, 2.0, "square", True)
    path = tpkern.generate_toolpath(surface.sample(xy), tool=tpkern.Tool(0.5),
                                    spiral=tpkern.Spiral(r_out=1.2, feed=0.05))
    query = np.column_stack([path.x, path.y])[::7]
    exact = exact_envelope_height(surface, query, 0.5)
    gouge_nm = (exact - path.z[::7]).max() * 1e6
    assert gouge_nm <= 1.0


@pytest.mark.parametrize("rake", [0.0, 5.0])
def test_fold_kernel_matches_its_numpy_twin(rake):
    from tpkern.testing.reference import fold_flags_numpy

    xy, _ = cartesian_disc(1.6, spacing=H)
    points = LensletArray(0.5, 1.0, "hexagonal", True).sample(xy)
    method = resolve_method("high-order")
    normals = method.surface_normals(points)
    tool = tpkern.Tool(0.5, rake)
    centers, kept = method.tool_centers(points, normals, tool)
    if kept is not None:
        centers = np.where(kept[:, None], centers, np.nan)
    folds = find_folds(points, normals, centers, tool)
    neighbours, _ = tpkern.nearest_neighbours(points, 9)
    twin = fold_flags_numpy(points, normals, centers, 0.5, rake, neighbours)
    assert folds.any.sum() > 100
    flags = folds.crossed.astype(int) + 2 * folds.torn.astype(int) + 4 * folds.sharp.astype(int)
    assert np.array_equal(flags, twin)


def test_a_fit_across_a_kink_is_no_contact_solve():
    """The exact solve's degree-4 fit reports its RMS residual: nm-free on a smooth surface,
    micrometres where its points straddle a step; the global solve then gives no answer."""
    from tpkern.method.axis_zone import MAX_FIT_RESIDUAL_MM
    from tpkern.method.contact import contact_heights_kernel, global_contact_heights

    xy, _ = cartesian_disc(1.0, spacing=H)
    tool = tpkern.Tool(0.5)
    query = np.array([[0.3, 0.05], [-0.4, 0.2]])  # near the step at x = 0.3, and far from it
    guess = np.column_stack([query, np.zeros(2)])
    for surface, expected in ((Sphere(3.0), [False, False]), (StepSurface(), [True, False])):
        points = surface.sample(xy)
        rms = np.empty(2)
        contact_heights_kernel(points, query, tool, guess, refits=0, residual=rms)
        assert list(rms > MAX_FIT_RESIDUAL_MM) == expected
        if not any(expected):
            assert rms.max() < 1e-9  # 0.001 nm: a smooth surface's fit explains its points
    normals = resolve_method("high-order").surface_normals(StepSurface().sample(xy))
    z, _ = global_contact_heights(StepSurface().sample(xy), normals, np.array([[0.3, 0.0]]),
                                  tool, max_residual=0.0)
    assert np.isnan(z).all()  # nothing answers when no fit may leave a residual


def test_valleys_between_convex_lenslets_take_the_exact_solve(monkeypatch):
    """Where the interpolation mixes crossed tool centers, the exact global contact solve
    (fits kept on one flank, the search within its fit's points) answers: over a hexagonal
    array of convex lenslets the spiral points more than 1 nm off the envelope fall from
    31 % to 6 % (the rest lie where the nose meets a kink's own neighbourhood)."""
    import tpkern.pipeline.memory as memory

    xy, _ = cartesian_disc(2.0, spacing=H)
    surface = LensletArray(1.0, 2.0, "hexagonal", True)

    def off_by_more_than_1nm():
        path = tpkern.generate_toolpath(surface.sample(xy), tool=tpkern.Tool(0.5),
                                        spiral=tpkern.Spiral(r_out=1.2, feed=0.02))
        query = np.column_stack([path.x, path.y])[::3]
        error = np.abs(path.z[::3] - exact_envelope_height(surface, query, 0.5)) * 1e6
        return float((error > 1.0).mean()), path.stats.folds["exact_spiral_points"]

    with_solve, solved = off_by_more_than_1nm()
    monkeypatch.setattr(memory, "_fold_band", lambda *args, **kwargs: 0)
    without, _ = off_by_more_than_1nm()
    assert solved > 1000 and with_solve < 0.1 < 0.25 < without


def test_the_fit_residual_is_numpy_lstsq_s():
    """The contact kernel's RMS residual against numpy.linalg.lstsq of the same degree-4
    design: its 28 nearest points around the guess, offsets over the 28th distance."""
    from tpkern.method.contact import FIT_NEIGHBOURS, contact_heights_kernel

    xy, _ = cartesian_disc(1.0, spacing=H)
    points = StepSurface().sample(xy)
    query = np.array([[0.3, 0.05], [-0.4, 0.2], [0.31, -0.3]])
    rms = np.empty(3)
    contact_heights_kernel(points, query, tpkern.Tool(0.5), np.column_stack([query, [0] * 3]),
                           refits=0, residual=rms)
    idx, dist = tpkern.nearest_neighbours(points, FIT_NEIGHBOURS, query=query)
    for q in range(3):
        near = points[idx[q]]
        u, v = ((near[:, :2] - query[q]) / dist[q, -1]).T
        design = np.column_stack([u ** i * v ** (d - i) for d in range(5)
                                  for i in range(d, -1, -1)])
        fit = np.linalg.lstsq(design, near[:, 2] - near[0, 2], rcond=None)[0]
        twin = np.sqrt(np.mean((design @ fit - (near[:, 2] - near[0, 2])) ** 2))
        assert abs(rms[q] - twin) < 1e-12 + 1e-9 * twin
