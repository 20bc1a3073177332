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
from tpkern.surfaces.analytic import (
    CosineSurface,
    DefectSurface,
    KinkedSurface,
    LensletArray,
    Sphere,
    StepSurface,
    TiltedPlane,
    lattice_centres,
)
from tpkern.surfaces.sampling import cartesian_disc
from tpkern.testing.reference import exact_envelope_height

H = 0.0213  # the seed's spacing at 1E6 points in its 12 mm disc


def folds_of(points, rake=0.0, radius=0.5):
    method = resolve_method("high-order")
    roughness = np.empty(len(points))
    normals = method.surface_normals(points, residual=roughness)
    tool = tpkern.Tool(radius, rake)
    centers, kept = method.tool_centers(points, normals, tool)
    if kept is not None:
        centers = np.where(kept[:, None], centers, np.nan)
    return find_folds(points, normals, centers, tool, roughness=roughness)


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
def test_smooth_surfaces_have_no_folds(rake, rng):
    """No false alarm on the seed's and the smooth cases, axis included (a rake angle's hole
    and centers carried across the axis are the axis zone's, not a kink), a measurement's
    2 nm noise included."""
    xy, _ = cartesian_disc(2.5, spacing=2 * H)
    noisy = z1_cloud(3.0, 1e5)
    noisy[:, 2] += rng.normal(0.0, 2e-6, len(noisy))
    for points, radius in ((z1_cloud(3.0, 1e5), 1.0), (noisy, 1.0),
                           (CosineSurface(1.0).sample(xy), 0.5),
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


def test_a_lenslet_path_says_so_and_strict_refuses_only_without_the_envelope(tmp_path):
    """The default path over lenslets is the envelope and says so; ``--strict`` writes it. The
    cubic mode follows the tool-center cloud across the kinks: a finding, which --strict
    refuses."""
    xy, _ = cartesian_disc(2.0, spacing=2 * H)
    np.save(tmp_path / "lenslets.npy", LensletArray().sample(xy))
    from tpkern_cli import app

    common = ["toolpath", str(tmp_path / "lenslets.npy"), "--tool-radius", "0.5", "--r-out",
              "1.2", "--feed", "0.05"]
    result = CliRunner().invoke(app, [*common, "-o", str(tmp_path / "p.csv"), "--strict"])
    flat = " ".join(result.output.split())
    assert result.exit_code == 0, result.output
    assert "not smooth at the nose's scale" in flat and "no-gouge envelope" in flat
    cubic = CliRunner().invoke(app, [*common, "-o", str(tmp_path / "c.csv"), "--interp",
                                     "cubic"])
    assert cubic.exit_code == 0 and "may cut into the neighbouring flank" in " ".join(
        cubic.output.split())
    strict = CliRunner().invoke(app, [*common, "-o", str(tmp_path / "s.csv"), "--strict",
                                      "--interp", "cubic"])
    assert strict.exit_code == 1 and not (tmp_path / "s.csv").exists()


def test_the_path_over_lenslets_does_not_gouge():
    """Tried as a new user would: convex lenslets (R = 2 mm, pitch 1 mm) under a 0.5 mm nose.
    The path interpolated across the crossed offsets of neighbouring cells and sat micrometres
    below the envelope of the surface (it would cut into the next lenslet); now within 1 nm."""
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
    # the neighbours the quadratic normals found, handed over, give the same flags
    listed = np.empty((len(points), 9), dtype=np.int32)
    again = method.surface_normals(points, neighbour_index=listed)
    assert np.array_equal(again, normals) and np.array_equal(listed, neighbours)
    handed = find_folds(points, normals, centers, tool, neighbour_index=listed)
    for name in ("crossed", "torn", "sharp"):
        assert np.array_equal(getattr(handed, name), getattr(folds, name)), name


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


# -- the envelope -------------------------------------------------------------------------
CASES = {
    "square convex": LensletArray(1.0, 2.0, "square", True),
    "square concave": LensletArray(1.0, 2.0, "square", False),
    "hexagonal convex": LensletArray(1.0, 2.0, "hexagonal", True),
    "hexagonal concave": LensletArray(1.0, 2.0, "hexagonal", False),
    "1 um step": StepSurface(1e-3, 0.3, 0.01),
    "slope kink": KinkedSurface(-0.05, 0.08, 0.2, 0.01),
    "dig and particle": DefectSurface(CosineSurface(0.1), dig_at=(0.6, 0.3),
                                      particle_at=(-0.7, -0.4)),
}


def envelope_errors(surface, rake, radius=1.6, r_out=1.1, every=3, spacing=H):
    """The default path at the seed's 1E6 spacing (or ``spacing``) against the analytic
    envelope: errors (nm), which of them lie farther than 3 spacings from a kink, and the
    path."""
    xy, _ = cartesian_disc(radius, spacing=spacing)
    tool = tpkern.Tool(0.5, rake)
    path = tpkern.generate_toolpath(surface.sample(xy), tool=tool,
                                    spiral=tpkern.Spiral(r_out=r_out, feed=0.02))
    query = np.column_stack([path.x, path.y])[::every]
    exact, where = exact_envelope_height(surface, query, 0.5, rake, contact=True)
    far = ((surface.kink_distance(where[:, 0], where[:, 1]) > 3 * spacing)
           & (surface.kink_distance(path.cx[::every], path.cy[::every]) > 3 * spacing))
    return (path.z[::every] - exact) * 1e6, far, path


@pytest.mark.parametrize("name", list(CASES))
def test_the_envelope_does_not_gouge_and_is_exact_away_from_kinks(name):
    """Every non-smooth case, rake 0: the path never lies more than 1 nm below the analytic
    envelope (no gouge), and within 1 nm of it wherever the exact contact and the path's lie
    farther than 3 point spacings from a kink (near one, material may stay: a step's wall lies
    somewhere between two samples, and the path keeps its corner on the safe side). No NaN."""
    error, far, path = envelope_errors(CASES[name], 0.0)
    assert not np.isnan(path.z).any()
    assert error.min() >= -1.0
    assert np.abs(error[far]).max() <= 1.0 and far.mean() > 0.5
    assert path.stats.folds["envelope_points"] > 0


def test_a_step_the_normals_miss_does_not_gouge_where_the_nose_runs_along_it():
    """At the spacing of 2E5 points in the 12 mm disc (24 um) a 1 um step turns the normals
    too little to be sharp, and the normals' 3 x 3 quadratic fits pass through it (no
    residual); only the flank fits see it. Where the spiral runs along the wall, the nose's
    arc stays on one level, but the cubic interpolation's weights reach the other level's
    tool centers: the path lay 64 nm below the envelope there (bench, 2E5 points). Such rows
    take the envelope."""
    spacing = 0.0238
    surface = StepSurface(1e-3, 0.05, 0.01)  # the wall near the axis: spiral arcs run along it
    points = surface.sample(cartesian_disc(1.6, spacing=spacing)[0])
    folds = folds_of(points)
    near_wall = np.abs(points[:, 0] - 0.05) < spacing
    assert folds.any[near_wall].mean() < 0.05  # what let it slip (the rim's aside)
    error, _, path = envelope_errors(surface, 0.0, every=1, spacing=spacing)
    assert error.min() >= -1.0
    assert path.stats.folds["envelope_points"] > 0


@pytest.mark.parametrize("name", ["square concave", "hexagonal convex", "1 um step"])
def test_the_envelope_at_a_rake_angle(name):
    error, far, _ = envelope_errors(CASES[name], 5.0)
    assert error.min() >= -1.0 and np.abs(error[far]).max() <= 1.0


def test_flank_fits_match_their_numpy_twin():
    """The cubic fits, their residuals and the steepest chords against numpy lstsq of the
    same 21 nearest points; a step's points are no smooth flank, a sphere's all are."""
    from tpkern.kernels.envelope.flank_fits import flank_jets
    from tpkern.method.envelope import JET_NEIGHBOURS, FlankFits
    from tpkern.testing.envelope_twin import flank_jets_numpy

    xy, _ = cartesian_disc(0.6, spacing=H)
    for smooth_one, surface in ((True, Sphere(3.0)), (False, StepSurface(1e-3, 0.1, 0.01))):
        points = surface.sample(xy)
        index = tpkern.method.neighbours.build_cell_index(points)
        jets, residual, chord = (np.empty((len(points), 10)), np.empty(len(points)),
                                 np.empty(len(points)))
        on_lattice = np.empty(len(points), dtype=np.int8)
        flank_jets(points, JET_NEIGHBOURS, *index.kernel_args(),
                           np.empty((1, 0), dtype=np.int32), jets, residual, chord, on_lattice,
                           0)  # searched, not read from a lattice's index
        # a grid: all but the rim take the stencil's fit, which must be the twin's too
        assert 0.8 < on_lattice.mean() < 1.0
        # read from the lattice's own index instead of searched: the same fits to the bit
        read = tpkern.method.envelope.flank_jets(points, index)
        assert all(np.array_equal(a, b) for a, b in zip(read, (jets, residual, chord)))
        near, _ = tpkern.nearest_neighbours(points, JET_NEIGHBOURS)
        twin_jets, twin_residual, twin_chord = flank_jets_numpy(points, near)
        assert np.allclose(jets, twin_jets, rtol=1e-7, atol=1e-12)
        # the kernel's residual comes from the normal equations (sum dz^2 - c . b): exact to
        # about sqrt(eps sum dz^2 / k) (measured: within 2x of it; at most 1.2e-10 mm here),
        # three orders below the 1e-7 mm that tells a smooth fit
        dz2 = ((points[near, 2] - points[:, None, 2]) ** 2).sum(axis=1)
        bound = 4 * np.sqrt(np.finfo(float).eps * dz2 / JET_NEIGHBOURS)
        assert (np.abs(residual - twin_residual) <= bound + 1e-6 * twin_residual).all()
        assert np.allclose(chord, twin_chord, rtol=1e-12)
        smooth = FlankFits.of(points).smooth
        if smooth_one:
            assert smooth.all()
        else:
            step = np.abs(points[:, 0] - 0.1) < H
            assert not smooth[step].any() and smooth.mean() > 0.5


def test_flank_fits_on_a_lattice_are_the_least_squares_fits(rng, monkeypatch):
    """A height map's points take the 21-point stencil's exact fit, read from the lattice's
    own index or searched for (the same bits either way, dropouts or a doubled node or not);
    points nudged off their nodes by more than LATTICE_TOL (no lattice index for them, or
    one forced by a looser slack), a grid turned by 10 degrees and scattered points solve
    their own normal equations. Every fit is numpy lstsq's of the same neighbours
    within 1e-9 of its largest term, and the stencil's constant is the inverse of its
    normal matrix."""
    from tpkern.kernels.envelope import stencil
    from tpkern.kernels.envelope.cubic_terms import POWERS
    from tpkern.kernels.envelope.flank_fits import flank_jets as jets_kernel
    from tpkern.method.envelope import flank_jets
    from tpkern.method.neighbours import build_cell_index, lattice_index
    from tpkern.testing.envelope_twin import flank_jets_numpy

    rows = np.array([[dx ** a * dy ** b for a, b in POWERS]
                     for dx, dy in stencil.STENCIL], dtype=float)  # (21, 10)
    assert len(stencil.STENCIL) == 21 and len(set(stencil.STENCIL)) == 21
    assert np.abs(np.array(stencil.stencil_gram_inverse()) @ (rows.T @ rows)
                  - np.eye(10)).max() < 1e-14
    xy, _ = cartesian_disc(0.3, spacing=0.01)
    nudged = xy.copy()
    nudged[::7] += 1e-7 * 0.01  # 1e-7 spacings: beyond the tolerance
    turn = np.radians(10.0)
    turned = xy @ np.array([[np.cos(turn), np.sin(turn)], [-np.sin(turn), np.cos(turn)]])
    scattered = rng.uniform(-0.3, 0.3, (3000, 2))
    assert lattice_index(np.column_stack([xy, np.zeros(len(xy))])).cell_point.size == len(xy)
    holes = xy[np.random.default_rng(5).random(len(xy)) > 0.05]  # 5 % dropouts
    twice = np.vstack([xy, xy[1000]])  # a second point on one node
    assert lattice_index(np.column_stack([nudged, np.zeros(len(xy))])) is None
    slack = ("nudged, read", nudged, (0.0, 0.2))  # a lattice index despite the nudges
    for name, at, share in (("grid", xy, (0.75, 1.0)), ("holes", holes, (0.15, 0.4)),
                            ("twice", twice, (0.75, 0.99)), ("nudged", nudged, (0.0, 0.2)),
                            slack, ("turned", turned, (0.0, 0.0)),
                            ("scattered", scattered, (0, 0))):
        monkeypatch.setattr("tpkern.method.neighbours.LATTICE_SLACK",
                            0.01 if name == slack[0] else 1e-10)
        points = np.column_stack([at, np.sin(7 * at[:, 0]) * np.cos(5 * at[:, 1]) * 0.01
                                  + np.abs(at[:, 0] - 0.05) * 0.2])  # a kink as well
        on_lattice = np.empty(len(points), dtype=np.int8)
        jets, residual, chord = flank_jets(points, build_cell_index(points),
                                           on_lattice=on_lattice)
        assert share[0] <= on_lattice.mean() <= share[1], name
        # searched over the ordinary index instead of read from the lattice's: the same bits
        index = build_cell_index(points)
        searched = (np.empty_like(jets), np.empty_like(residual), np.empty_like(chord))
        jets_kernel(points, 21, *index.kernel_args(), np.empty((1, 0), dtype=np.int32),
                    *searched, np.empty_like(on_lattice), 0)
        if name != slack[0]:  # (read, the nudged points' fits are solved in the stencil's order)
            assert all(np.array_equal(a, b) for a, b in zip(searched, (jets, residual, chord)))
        near, _ = tpkern.nearest_neighbours(points, 21)
        with np.errstate(invalid="ignore"):  # the doubled node's chord: 0 / 0
            twin_jets, twin_residual, twin_chord = flank_jets_numpy(points, near)
        scale = np.abs(twin_jets).max(axis=0)
        assert (np.abs(jets - twin_jets) <= 1e-9 * scale).all(), name
        assert np.allclose(residual, twin_residual, rtol=1e-6, atol=1e-9), name
        finite = np.isfinite(twin_chord)  # (the twin divides by a doubled node's 0)
        assert finite.sum() >= len(points) - 2  # the doubled node's two points
        assert np.allclose(chord[finite], twin_chord[finite], rtol=1e-12), name


@pytest.mark.parametrize("surface, rake", [(LensletArray(0.5, 1.0, "hexagonal", False), 0.0),
                                           (LensletArray(0.5, 1.0, "square", True), 5.0),
                                           (StepSurface(1e-3, 0.1, 0.01), 0.0)])
def test_envelope_kernel_matches_its_numpy_twin(surface, rake):
    """The Taichi envelope against its NumPy twin (the same rules, searches by brute force)
    at spiral points over ridges, valleys and a step: heights within 1e-9 mm, the same
    contacts' kinds; and the cheap test of which arcs see two flanks says what the twin's
    count does. The queries are scattered, so both kernels' Z-order is undone row by row."""
    from tpkern.method.envelope import FlankFits, envelope_heights, kinked_rows
    from tpkern.testing.envelope_twin import envelope_heights_numpy

    xy, _ = cartesian_disc(1.2, spacing=H)
    fits = FlankFits.of(surface.sample(xy))
    tool = tpkern.Tool(0.5, rake)
    rng = np.random.default_rng(3)
    query = np.vstack([rng.uniform(-0.5, 0.5, (40, 2)),  # and 20 along the step at x = 0.1
                       np.column_stack([rng.uniform(0.05, 0.15, 20), rng.uniform(-0.5, 0.5, 20)])])
    env = envelope_heights(fits, query, tool)
    z, contact, kind, second, kinked = envelope_heights_numpy(fits, query, tool)
    assert (kinked > 0).sum() >= 10
    assert np.abs(env.z - z).max() < 1e-9
    assert np.abs(env.contact - contact).max() < 1e-6
    assert np.array_equal(env.kind, kind) and np.array_equal(env.kinked, kinked)
    assert np.array_equal(kinked_rows(fits, query, tool), kinked > 0)


def test_rows_near_are_the_rows_near_a_mark(rng):
    from tpkern.method.envelope import rows_near

    xy = rng.uniform(-3, 3, (4000, 2))
    marks = rng.uniform(-3, 3, (30, 2))
    rows = rows_near(xy, marks, 0.4)
    d = np.sqrt(((xy[:, None] - marks[None]) ** 2).sum(-1)).min(1)
    inside = np.zeros(len(xy), bool)
    inside[rows] = True
    assert inside[d <= 0.4].all() and not inside[d > 0.4 * 2 * np.sqrt(2)].any()


def test_smooth_paths_take_no_envelope():
    """A smooth surface finds no kink: the path is the interpolation's, bit for bit."""
    xy, _ = cartesian_disc(1.5, spacing=H)
    path = tpkern.generate_toolpath(CosineSurface(1.0).sample(xy), tool=tpkern.Tool(0.5),
                                    spiral=tpkern.Spiral(r_out=1.0, feed=0.05))
    assert "envelope_points" not in path.stats.folds and "envelope" not in path.stats.seconds


@pytest.mark.parametrize("surface", [LensletArray(1.0, 2.0, "square", True),
                                     StepSurface(1e-3, 0.3, 0.01)])
def test_the_simulated_cut_never_goes_below_the_surface(surface):
    """The cut the path makes (the nose's lower envelope over every pass, the same model
    `tpkern simulate` uses) stays above every point of the cloud, to 1 nm: the envelope does
    not gouge between its points either."""
    from tpkern.correction.simulate import simulate_cut

    xy, _ = cartesian_disc(1.4, spacing=H)
    points = surface.sample(xy)
    path = tpkern.generate_toolpath(points, tool=tpkern.Tool(0.5),
                                    spiral=tpkern.Spiral(r_out=1.2, feed=0.01, angle_step=0.5))
    inside = np.hypot(points[:, 0], points[:, 1]) < 0.6
    cut = simulate_cut(path, points[inside, :2])
    assert np.isfinite(cut).all()
    assert (cut - points[inside, 2]).min() >= -1e-6


def test_check_reports_the_corners_the_nose_cannot_reach(tmp_path):
    """With --check, the valleys between convex lenslets (concave radius 0 < r_T) are no
    gouge where the envelope bridges them: the note says how high material stays there,
    and agrees with the simulated cut at the valley's own points."""
    from tpkern.correction.simulate import simulate_cut
    from tpkern.method.checks import check_cut

    xy, _ = cartesian_disc(1.4, spacing=H)
    surface = LensletArray(1.0, 2.0, "square", True)
    points = surface.sample(xy)
    path = tpkern.generate_toolpath(points, tool=tpkern.Tool(0.5), check=True,
                                    spiral=tpkern.Spiral(r_out=1.2, feed=0.01))
    check = path.stats.check
    assert check["gouge_points"] == 0 and check["corner_points"] > 0 and not check["messages"]
    note = check["notes"][0]
    assert "material stays" in note and "nm high" in note
    high = float(note.split("up to ")[1].split(" nm")[0].replace(",", ""))
    normals = resolve_method("high-order").surface_normals(points)
    corners = check_cut(points, normals, 0.5).gouge
    stays = (simulate_cut(path, corners[:, :2]) - corners[:, 2]) * 1e6
    assert abs(np.nanmax(stays[np.isfinite(stays)]) - high) < 0.1 and high > 100


def test_the_rough_rule_skips_noise_by_a_lower_bound_and_finds_what_the_search_finds():
    """A noisy cloud's residuals all pass the rough rule's 1 nm floor. The rule first drops
    the points below ROUGH_FACTOR times a lower bound of their 25 nearest's residuals (the
    least over a box of cells sure to hold them), then searches the rest: the flags are
    those of the search over every candidate, a dig's rim included, in a tenth of the
    searches."""
    from tpkern.kernels import folds as fold_kernels
    from tpkern.method import folds
    from tpkern.method.neighbours import build_cell_index, nearest_neighbours

    surface = DefectSurface(CosineSurface(0.1), dig_at=(0.6, 0.3))
    points = surface.sample(cartesian_disc(2.0, spacing=H)[0])
    points[:, 2] += np.random.default_rng(11).normal(0.0, 2e-6, len(points))  # 2 nm
    roughness = np.empty(len(points))
    resolve_method("high-order").surface_normals(points, residual=roughness)
    index = build_cell_index(points)
    rough = folds.rough_points(points, roughness, index)
    candidates = np.flatnonzero(roughness > folds.ROUGH_FLOOR_MM)
    near, _ = nearest_neighbours(points, folds.ROUGH_NEIGHBOURS, query=points[candidates],
                                 index=index)
    quiet = np.quantile(roughness[near], folds.ROUGH_QUANTILE, axis=1)
    searched = np.zeros(len(points), dtype=bool)
    searched[candidates] = roughness[candidates] > folds.ROUGH_FACTOR * quiet
    assert candidates.size > 0.5 * len(points) and searched.sum() > 10  # the dig's rim
    assert np.array_equal(rough, searched)
    floor = np.empty(candidates.size)
    fold_kernels.quiet_floor(points[candidates], folds.ROUGH_NEIGHBOURS,
                             roughness[index.cell_point], index.cell_start,
                             *index.kernel_args()[3:], floor)
    assert np.all(floor <= roughness[near].min(axis=1))  # a lower bound indeed
    kept = roughness[candidates] > folds.ROUGH_FACTOR * floor
    assert kept.sum() < 0.1 * candidates.size
