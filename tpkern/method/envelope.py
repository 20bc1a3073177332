"""The no-gouge envelope where the surface is not smooth at the nose's scale (a drop cutter).

Where the tool-center cloud folds or tears (:mod:`tpkern.method.folds`) no interpolation of
it is the envelope. There the tool-center height is found as a drop cutter finds it, as the
highest the nose must sit so that no point of its edge dips below the surface, on the
surface itself: every point's cubic fit of its 21 nearest neighbours, kept where the fit
stays on one flank (its RMS residual is small), and across each kink the two flanks' fits up
to where they cross (:mod:`tpkern.kernels.envelope`). A step, whose wall lies somewhere
between two samples, is taken where it leaves the tool above both levels: material may stay
within a spacing of the wall, the tool never cuts below the surface. The contact of every
such point is recorded with its kind: on a flank, at a ridge's corner, or at a step's edge.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels.envelope import flank_fits, flank_maps, heights
from ..kernels.envelope.cubic_terms import TERMS
from ..kernels.envelope.stencil import STENCIL_POINTS
from ..types import Tool
from .neighbours import (
    CellIndex,
    build_cell_index,
    lattice_index,
    own_index,
    typical_spacing,
    z_order,
)

JET_NEIGHBOURS = 21         # a 5 x 5 block less its corners: a cubic cannot absorb a kink
SMOOTH_RESIDUAL_MM = 0.1e-6  # a quadratic fit leaving more RMS than this straddles a kink...
NOISE_FACTOR = 6.0          # ... or more than this many times the residual that a tenth
NOISE_QUANTILE = 0.1        # of the cloud's fits stay below (its noise)
CONTACT_TOL_MM = 1e-6       # contacts this close: a bridge; flank fits this close: a corner
SAMPLES_PER_SPACING = 1.0   # nose samples per point spacing of arc
GAP_SPACINGS = 1.0          # a sample this far from every smooth point lies in a kink's gap
GOLDEN_STEPS = 12          # the last refinement's (then made exact at a corner or an end)
MAP_STEP_SPACINGS = 0.7     # the nearest-smooth-point raster's cell, spacings
CHUNK = 8192                # queries per kernel call (the scratch is CHUNK x MAX_SAMPLES)
KINDS = ("flank", "corner", "step", "bridge")


@dataclass(frozen=True)
class FlankScale:
    """What the whole cloud decides for its flank fits, and a tile takes from its run: the
    residual that tells smooth from not (``threshold``, mm), the point spacing (mm), the
    steepest chord between neighbours and the box of all points (x_lo, y_lo, x_hi, y_hi),
    which the nearest-smooth-point raster covers."""

    threshold: float
    spacing: float
    steepest: float
    box: tuple

    @classmethod
    def of(cls, points: np.ndarray, residual: np.ndarray, chord: np.ndarray) -> "FlankScale":
        rank = noise_rank(residual.size)
        quiet = float(np.partition(residual, rank)[rank])
        x, y = points[:, 0], points[:, 1]  # column by column: a strided (N, 2) is slower
        box = (float(x.min()), float(y.min()), float(x.max()), float(y.max()))
        return cls(noise_threshold(quiet), typical_spacing(points), float(chord.max()), box)

    @property
    def step(self) -> float:
        return MAP_STEP_SPACINGS * self.spacing

    def raster_cells(self) -> tuple[float, float, int, int]:
        """The raster's origin (multiples of its step) and its rows and columns."""
        step = self.step
        x0, y0 = (float(np.floor(v / step) * step) for v in self.box[:2])
        cols = int(np.ceil((self.box[2] - x0) / step)) + 1
        rows = int(np.ceil((self.box[3] - y0) / step)) + 1
        return x0, y0, rows, cols

    def cells_of(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The raster row and column of each point (N, 2+)."""
        x0, y0, _, _ = self.raster_cells()
        return (np.floor((points[:, 1] - y0) / self.step).astype(np.int64),
                np.floor((points[:, 0] - x0) / self.step).astype(np.int64))


def noise_rank(n: int) -> int:
    """The order statistic of the fits' residuals that stands for the noise: NOISE_QUANTILE
    of the way up (an order statistic, not an interpolated quantile: tiles find the same
    one by counting)."""
    return int(NOISE_QUANTILE * (n - 1))


def noise_threshold(quiet: float) -> float:
    """The residual beyond which a fit straddles a kink: NOISE_FACTOR times the noise's
    (``quiet``: the fits' residual at :func:`noise_rank`), SMOOTH_RESIDUAL_MM at least
    (where kinks lie close, most fits straddle one)."""
    return max(SMOOTH_RESIDUAL_MM, NOISE_FACTOR * quiet)


@dataclass(frozen=True)
class FlankFits:
    """The smooth points (their quadratic fits stay on one flank), the fits and an index."""

    points: np.ndarray   # (S, 4): x, y, z and the point's row in the cloud
    jets: np.ndarray     # (N, 10): the cubic about every point of the cloud, mm
    index: CellIndex
    threshold: float     # the residual that told smooth from not, mm
    spacing: float       # the whole cloud's point spacing, mm
    labels: np.ndarray   # (S,) int32: the flank of each (see :func:`nearest_raster`)
    smooth: np.ndarray   # (N,) bool over the cloud: which points these are
    near_map: tuple      # (x0, y0, step, i0, j0, (rows, cols) int32): the nearest smooth
                         # point per raster cell, the raster's part from cell (i0, j0)
    steepest: float      # the steepest chord between neighbouring points of the cloud
    cloud: CellIndex     # the whole cloud's index (its points tell a step's side)
    covered: np.ndarray  # (rows, cols) int8: the raster's cells within a gap of a smooth point
    gap_map: np.ndarray  # (rows, cols, 3) int32: near a gap the other flanks' nearest smooth
                         # points of each raster cell (see gap_flanks)

    @classmethod
    def of(cls, points: np.ndarray, index: CellIndex | None = None,
           scale: FlankScale | None = None, cells: tuple | None = None,
           labels_of=None, known: np.ndarray | None = None) -> "FlankFits":
        """The fits of ``points``: the whole cloud, or a tile's window with the cloud's
        ``scale``, its part of the raster (``cells``: i0, i1, j0, j1) and ``labels_of``
        (raster rows, columns -> the cloud's flank labels). ``known``: each point's nearest
        in ``index``, found before (see :func:`flank_jets`)."""
        points = np.ascontiguousarray(points, dtype=np.float64)
        index = own_index(points, index)
        jets, residual, chord = flank_jets(points, index, known)
        scale = scale or FlankScale.of(points, residual, chord)
        smooth = residual <= scale.threshold
        rows = np.flatnonzero(smooth)
        # x, y, z and the point's row in the cloud (its fit's): the fits stay where they are
        kept = np.empty((rows.size, 4))
        kept[:, :3] = np.take(points, rows, axis=0)
        kept[:, 3] = rows
        kept_index = build_cell_index(kept)
        x0, y0, n_rows, n_cols = scale.raster_cells()
        i0, i1, j0, j1 = cells or (0, n_rows, 0, n_cols)
        near_map, covered = nearest_raster(kept_index, (x0, y0, scale.step, i0, j0),
                                           (i1 - i0, j1 - j0), GAP_SPACINGS * scale.spacing)
        i, j = scale.cells_of(kept)
        if labels_of is None:
            from scipy import ndimage

            parts, _ = ndimage.label(covered)
            labels = parts[i - i0, j - j0].astype(np.int32)
        else:
            labels = labels_of(i, j).astype(np.int32)
        return cls(kept, jets, kept_index, scale.threshold, scale.spacing, labels, smooth,
                   near_map, scale.steepest, index, covered,
                   gap_flanks(kept_index, near_map, covered, labels))


def flank_jets(points: np.ndarray, index: CellIndex, known: np.ndarray | None = None,
               on_lattice: np.ndarray | None = None):
    """Every point's cubic fit of its JET_NEIGHBOURS nearest, its RMS residual and its
    steepest chord to a neighbour (:func:`tpkern.kernels.envelope.flank_fits.flank_jets`). ``known``
    (N, m), if given: each point's m nearest in ``index`` as its searches order them (the
    quadratic normals' ``neighbour_index``), which the fits' search then starts from: the
    same fits, found faster. ``on_lattice`` (N,) int8, if given, is set to 1 where a point's
    nearest are a square lattice's stencil, whose exact fit it took (a height map's points)."""
    k = min(JET_NEIGHBOURS, points.shape[0])
    if known is None:
        known = np.empty((1, 0), dtype=np.int32)
    elif known.shape[0] != points.shape[0] or known.shape[1] > k or known.dtype != np.int32:
        raise ValueError(f"known neighbours {known.shape} {known.dtype} do not fit "
                         f"{points.shape[0]} points and {k} neighbours: (N, m <= k) int32")
    jets = np.empty((points.shape[0], TERMS))
    residual, chord = np.empty(points.shape[0]), np.empty(points.shape[0])
    if on_lattice is None:
        on_lattice = np.empty(points.shape[0], dtype=np.int8)
    # on a lattice's own index the stencil's points are read, not searched for
    lattice = lattice_index(points) if k == STENCIL_POINTS else None
    flank_fits.flank_jets(points, k, *(lattice or index).kernel_args(), known, jets,
                                residual, chord, on_lattice, int(lattice is not None))
    return jets, residual, chord


def nearest_raster(index: CellIndex, raster: tuple, shape: tuple, gap: float):
    """The nearest smooth point of every cell of a raster of side ``step`` (``raster``: x0,
    y0, step, i0, j0: the cloud's raster, anchored at multiples of ``step``, from its cell
    (i0, j0); a tile takes its window's part): a nose sample looks its fit up there instead
    of searching. And which cells lie within ``gap`` of a smooth point: their connected
    parts (4-neighbour) are the flanks, which a kink's gap, wider than ``gap`` on either
    side of it, parts."""
    x0, y0, step, i0, j0 = raster
    near = np.empty(shape, dtype=np.int32)
    covered = np.empty(shape, dtype=np.int8)
    # the index cells' summed-area table of points: a raster cell off the cloud (a disc's
    # corners) knows at once that its search would find nothing
    filled = np.zeros((index.ny + 1, index.nx + 1), dtype=np.int32)
    counts = np.diff(index.cell_start).reshape(index.ny, index.nx)
    # along the rows first, then down the columns in place: the same integers, without a
    # temporary or a cumsum across strided rows (0.01 s against 0.04-0.06 s at 1E6)
    np.cumsum(counts, axis=1, out=filled[1:, 1:])
    np.cumsum(filled[1:, 1:], axis=0, out=filled[1:, 1:])
    flank_maps.nearest_map(float(x0), float(y0), float(step), int(i0), int(j0),
                                 float(gap), *index.kernel_args(), filled, near, covered)
    return (float(x0), float(y0), float(step), int(i0), int(j0), near), covered


def gap_flanks(index: CellIndex, near_map: tuple, covered: np.ndarray,
               labels: np.ndarray) -> np.ndarray:
    """For every raster cell in or next to a kink's gap the nearest smooth point of each
    other flank, searched once from its centre
    (:func:`tpkern.kernels.envelope.flank_maps.gap_flank_map`): the samples look them up."""
    x0, y0, step, i0, j0, near = near_map
    out = np.empty((*near.shape, flank_maps.OTHER_FLANKS), dtype=np.int32)
    if near.size:
        flank_maps.gap_flank_map(x0, y0, step, i0, j0, labels, *index.kernel_args(),
                                       near, covered, out)
    return out


@dataclass(frozen=True)
class Envelope:
    """Heights (M,), contacts (M, 3), the contact's kind (KINDS: on a flank, at a ridge's
    corner, at a step's edge, bridging two flanks), the second contact of a bridging position
    (NaN elsewhere) and how many nose samples saw more than one flank (``kinked``; 0: the arc
    lay on one flank)."""

    z: np.ndarray
    contact: np.ndarray
    kind: np.ndarray
    second: np.ndarray
    kinked: np.ndarray


def row_reach(tool: Tool, spacing: float) -> float:
    """How far from a mark (a point that folds, tears or straddles a kink) spiral points
    take the envelope: the nose's reach in XY, r_T (1 + |sin beta|), and 4 spacings."""
    return tool.radius * (1.0 + abs(np.sin(np.radians(tool.rake_angle)))) + 4 * spacing


def nose_samples(tool: Tool, spacing: float) -> int:
    """Samples over the lower half of the nose: SAMPLES_PER_SPACING per point spacing."""
    wanted = int(np.ceil(np.pi * tool.radius / spacing * SAMPLES_PER_SPACING)) + 1
    return int(np.clip(wanted, 33, heights.MAX_SAMPLES))


def sample_range(samples: int, steepest: float, tool: Tool) -> tuple[int, int]:
    """The nose samples that can touch: the nose touches where its normal is the surface's,
    or at a corner between two flanks' normals, so within atan(steepest slope) of its bottom
    (the rake angle and two samples more); the steepest chord between neighbours bounds the
    slope, a step's wall included."""
    dphi = np.pi / (samples - 1)
    reach = np.arctan(steepest) + abs(np.radians(tool.rake_angle)) + 2 * dphi
    first = int(np.clip(np.floor((np.pi / 2 - reach) / dphi), 0, samples - 1))
    return first, int(np.clip(np.ceil((np.pi / 2 + reach) / dphi), first, samples - 1))


def envelope_heights(fits: FlankFits, query_xy: np.ndarray, tool: Tool,
                     spacing: float | None = None) -> Envelope:
    """The no-gouge tool-center height at every query (M, 2) over the fits."""
    query_xy = np.ascontiguousarray(query_xy, dtype=np.float64)
    spacing = fits.spacing if spacing is None else spacing
    m = query_xy.shape[0]
    out = Envelope(np.empty(m), np.empty((m, 3)), np.empty(m, dtype=np.int32),
                   np.empty((m, 3)), np.empty(m, dtype=np.int32))
    samples = nose_samples(tool, spacing)
    tol = max(CONTACT_TOL_MM, fits.threshold)
    scratch = np.empty((min(CHUNK, max(m, 1)), samples, heights.GAP_SLOT + 1),
                       dtype=np.int32)
    g_own = np.empty(scratch.shape[:2])
    phi = -np.pi + np.arange(samples) * (np.pi / (samples - 1))  # as the kernel steps
    cos_t, sin_t = np.cos(phi), np.sin(phi)
    order = z_order(query_xy)  # neighbouring arcs one after another: their fits stay cached
    for start in range(0, m, CHUNK):
        part = order[start:start + CHUNK]
        z, contact = np.empty(part.size), np.empty((part.size, 3))
        kind, kinked = np.empty_like(z, dtype=np.int32), np.empty_like(z, dtype=np.int32)
        second = np.empty_like(contact)
        heights.envelope_heights(
            np.ascontiguousarray(query_xy[part]), fits.points, fits.jets, fits.labels,
            fits.cloud.points, *fits.cloud.kernel_args(),
            *fits.index.kernel_args(), *fits.near_map, fits.gap_map, float(tool.radius),
            float(np.radians(tool.rake_angle)), samples,
            *sample_range(samples, fits.steepest, tool), GAP_SPACINGS * spacing, tol,
            GOLDEN_STEPS, cos_t, sin_t, scratch, g_own, z, contact, kind, second, kinked)
        out.z[part], out.contact[part], out.kind[part] = z, contact, kind
        out.second[part], out.kinked[part] = second, kinked
    return out


def kinked_rows(fits: FlankFits, query_xy: np.ndarray, tool: Tool,
                spacing: float | None = None) -> np.ndarray:
    """Which queries' nose arcs see more than one flank (``Envelope.kinked > 0``), told
    without the envelope (:func:`tpkern.kernels.envelope.heights.kinked_rows`)."""
    query_xy = np.ascontiguousarray(query_xy, dtype=np.float64)
    spacing = fits.spacing if spacing is None else spacing
    samples = nose_samples(tool, spacing)
    phi = -np.pi + np.arange(samples) * (np.pi / (samples - 1))  # as the kernel steps
    out = np.zeros(query_xy.shape[0], dtype=np.int32)
    if query_xy.shape[0]:
        order = z_order(query_xy)  # as in envelope_heights
        kinked = np.empty_like(out)
        heights.kinked_rows(
            np.ascontiguousarray(query_xy[order]), fits.points, fits.labels,
            *fits.index.kernel_args(), *fits.near_map, fits.gap_map, float(tool.radius),
            float(np.radians(tool.rake_angle)),
            *sample_range(samples, fits.steepest, tool), GAP_SPACINGS * spacing,
            np.cos(phi), np.sin(phi), kinked)
        out[order] = kinked
    return out > 0


def rows_near(xy: np.ndarray, marks: np.ndarray, reach: float) -> np.ndarray:
    """The rows of ``xy`` (M, 2) within about ``reach`` (mm, at least, at most 2 sqrt(2)
    times) of any of the points ``marks`` (K, 2+): cells of side ``reach`` that hold a mark,
    and their 8 neighbours."""
    if not len(marks) or not len(xy):
        return np.zeros(0, dtype=np.int64)
    # cells anchored at multiples of reach: a tile's rows find the same cells as the cloud's
    cell_of_mark = np.floor(marks[:, :2] / reach).astype(np.int64)
    cell_of_row = np.floor(xy[:, :2] / reach).astype(np.int64)
    lo = np.minimum(cell_of_mark.min(axis=0), cell_of_row.min(axis=0))
    cell_of_mark -= lo
    cell_of_row -= lo
    width = int(max(cell_of_mark[:, 0].max(), cell_of_row[:, 0].max())) + 3
    marked = np.unique((cell_of_mark[:, 1] + 1) * width + cell_of_mark[:, 0] + 1)
    near = np.unique((marked[:, None] + np.array([dy * width + dx for dy in (-1, 0, 1)
                                                   for dx in (-1, 0, 1)])[None, :]).ravel())
    rows = (cell_of_row[:, 1] + 1) * width + cell_of_row[:, 0] + 1
    return np.flatnonzero(np.isin(rows, near))
