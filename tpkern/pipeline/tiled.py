"""Tool paths from clouds larger than memory: tiles with halos, restartable, here or on Dask.

The cloud is a tiled store (:mod:`tpkern.io.chunked`). The work runs in two passes over its
tiles, each tile read with a halo, as dask's ``map_overlap`` does:

1. **normals** — each tile's points with a halo of ``halo_normals`` mm: normals from the k_n
   nearest neighbours (plane or quadratic fits), tool centers of the points the tile owns,
   written to the work store.
   Every owned point's farthest neighbour must lie closer than the window's open edge (else a
   :class:`~tpkern.errors.HaloError`): then its normal is the one the whole cloud gives.
2. **heights** — the spiral points whose XY falls in the tile, interpolated from the tool
   centers of the tile's points with a halo of s + ``halo_centers`` mm, s the largest XY
   shift between a point and its tool center over the whole cloud (known after pass 1, at
   most r_T). Each spiral point's answer depends on no tool center farther than its
   candidate reach (linear: its Delaunay candidates; cubic and high-order: its 20th-nearest
   tool center); that reach plus s must lie inside the window, or it is a HaloError.
3. **axis zone** (high-order) — the few spiral points near the spindle axis that take an
   exact contact solve, done at the end from the points around the axis, read whole.

Both passes go through :meth:`TiledRun.run_pass`; the work store is
:class:`~tpkern.pipeline.work.WorkStore`, the axis zone :mod:`tpkern.pipeline.tiled_axis`, and
the path is assembled block by block as in memory (:func:`tpkern.pipeline.assembly.assemble_path`).
Points keep the cloud's order inside every window, so ties break as in one piece: a tiled
run gives the in-memory tool path to the last bit. Each finished tile is recorded in the work
store beside the output (``.<name>.tpkern-work.zarr``); a run stopped at any point and
started again with the same options skips the finished tiles. The output (tool path or NC
program) is written block by block under a temporary name and renamed when complete; then
the work store is removed.
"""
from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..errors import HaloError, ToolpathParameterError
from ..io.chunk_cache import keeping_chunks
from ..io.chunked import HeightMapCloud, Tile, open_chunked
from ..kernels import offset
from ..method import Method, resolve_method
from ..method.axis_zone import folded_reach
from ..method.folds import FOLD_NEIGHBOURS, Folds, find_folds, rough_points
from ..method.linear import check_r_out, radius_from_sectors, raise_beyond_cloud, sector_count
from ..method.neighbours import build_cell_index, check_k
from ..method.normals import raise_for_flags
from ..method.spiral import angles_to_points, spiral_checkpoints, swept_angles, with_r_out
from ..method.strategy import NormalFit
from ..progress import ProgressCallback, StepTimer
from ..types import PathSummary, RunStats, Spiral, Tool, ToolPath, typical_angle_step
from . import prefetch
from .assembly import assemble_path
from .schedulers import KERNEL_LOCK, Scheduler
from .tiled_axis import tiled_axis_zone
from .tiled_centers import AROUND_SPACINGS, CentersWindow, centers_window
from .tiled_envelope import envelope_stats, flank_scale, flanks_task, join_labels, labels_task
from .tiled_grid import create_shift_boxes, grid_applies, grid_pass1, halo_short, too_few
from .tiles import plan_tiles, tile_index
from .work import (
    FOLD_BITS,
    PASS1_STEPS,
    PASS2_STEPS,
    WorkStore,
    fingerprint,
    job_cloud,
    start_worker,
    work_group,
    work_path_for,
)

HALO_NORMALS_SPACINGS = 8.0   # default normals halo, in point spacings (k_n <= 32 reach ~3)
HALO_CENTERS_SPACINGS = 12.0  # default margin beyond the largest shift, in point spacings
BYTES_NORMALS = 300           # peak bytes per window point in pass 1
BYTES_HEIGHTS = 200           # ... and in pass 2
BASE_BYTES = 500e6            # the interpreter, Taichi and zarr before any tile
CHECKPOINT_POINTS = 1 << 16   # spiral points between sweep checkpoints (= work path chunk)
BLOCK_POINTS = 1 << 20        # spiral points per block written to the output
FIT_BATCH_POINTS = 1 << 17    # spiral points per cubic-fit batch (~150 MB of temporaries)
PREVIEW_POINTS = 400_000      # the path points a tiled run keeps for its page, at most


@dataclass(frozen=True)
class TileJob:
    """What a tile task needs (picklable: it travels to Dask workers)."""

    store: str
    work: str
    tool: Tool
    method: Method
    halo_normals: float
    halo_centers: float
    arch: Optional[str]
    per_side: int
    sectors: int
    spacing: float
    memory_limit: float
    grid: bool = False  # a height map's fits from its node image (method.grid_fits); pass 2
                        # computes the centers again instead of reading them


def tiles_per_side(cloud, memory_limit: float, workers: int, halo: float,
                   bytes_per_point: float) -> int:
    """The largest tile (in units a side) whose window fits the memory limit per worker."""
    budget = memory_limit / max(workers, 1) - BASE_BYTES
    per = 1
    while per < max(cloud.units):
        if cloud.window_points(per + 1, halo) * bytes_per_point > budget:
            break
        per += 1
    tile = cloud.window_points(1, halo) * bytes_per_point
    if tile > budget:
        workers = max(workers, 1)
        need = workers * (BASE_BYTES + tile)
        raise ToolpathParameterError(
            f"memory_limit {memory_limit / 1e9:.2f} GB is too small: each of {workers} "
            f"worker(s) needs {BASE_BYTES / 1e9:.2f} GB fixed (the interpreter, Taichi, "
            f"zarr) + {tile / 1e9:.2f} GB for one store chunk and its halo; give a "
            f"memory_limit of {np.ceil(need / 1e8) / 10:.1f} GB or more, or re-ingest the "
            "cloud with smaller chunks")
    return per


_work_group = work_group  # the tasks' names for them (tpkern.pipeline.work holds both)
_init = start_worker


def normals_task(job: TileJob, tile: Tile) -> dict:
    """Pass 1 for one tile: tool centers of its own points, and what the spiral needs to know
    (and its seconds per step, PASS1_STEPS)."""
    _init(job)
    timer = StepTimer()
    with timer("read"):
        cloud = job_cloud(job)
        window = prefetch.window(cloud, tile, job.halo_normals)
    owned = window.owned
    stats = {"owned": int(owned.sum()), "shift": 0.0, "reach": np.zeros(job.sectors),
             "fold": 0.0, "box": np.array([np.inf, np.inf, -np.inf, -np.inf]),
             "fold_counts": np.zeros(len(FOLD_BITS), dtype=np.int64),
             "fold_at": np.full(2, np.nan)}
    stats["normal_reach"] = 0.0
    if stats["owned"]:
        check_k(job.method.neighbours, max(window.points.shape[0], job.method.neighbours))
        too_few(job, tile, window)
    if job.grid:  # the node image's fits; pass 2 computes the centers it reads again
        if stats["owned"]:
            grid_pass1(job, cloud, tile, window, stats, timer)
        stats["seconds"] = np.array([timer.seconds.get(step, 0.0) for step in PASS1_STEPS])
        return stats
    centers, bits = np.empty((0, 3)), np.empty(0, dtype=np.int8)
    if stats["owned"]:
        with timer("normals"):
            fitted = _window_normals(job, tile, window)
        stats["normal_reach"] = fitted.reach
        with timer("centers"):
            centers, bits = _owned_centers(job, window, fitted, stats)
    with timer("write"):
        work = _work_group(job)
        cloud.write_centers(work, tile, window, centers)
        cloud.write_points(work, "fold_bits", tile, window, bits)
    stats["seconds"] = np.array([timer.seconds.get(step, 0.0) for step in PASS1_STEPS])
    return stats


def _owned_centers(job: TileJob, window, fitted: "WindowNormals", stats: dict):
    """The tool centers of a tile's own points (NaN in the rake angle's hole, left out as in
    memory) and their fold flags (bit k: FOLD_BITS[k], :func:`tpkern.method.folds.find_folds`
    over the window: a point's 9 nearest and theirs lie inside the normals' halo); their
    sector reach, largest shift, fold, box and fold counts go to ``stats``."""
    points, owned, mine, rough = window.points, window.owned, fitted.mine, fitted.rough
    with KERNEL_LOCK:
        every, kept = job.method.tool_centers(points, fitted.normals, job.tool)
        if kept is not None:
            every[~kept] = np.nan
        folds = fitted.folds(every)
        # np.compress: a row gather 3-4x faster than boolean indexing of an (N, 3) array
        centers = np.compress(owned, every, axis=0)
        real = np.isfinite(centers[:, 0])
        # without a hole every center is real: views, not copies (0.3 s a 4E6-point tile each)
        every_real = bool(real.all())
        real_centers = centers if every_real else centers[real]
        offset.sector_reach(real_centers, stats["reach"])
    folds.rough = rough
    bits = np.zeros(int(owned.sum()), dtype=np.int8)
    for k, name in enumerate(FOLD_BITS):
        if getattr(folds, name) is not None:
            bits |= getattr(folds, name)[owned].astype(np.int8) << k
    stats["fold_counts"] = np.array([np.count_nonzero(bits & (1 << k))
                                     for k in range(len(FOLD_BITS))])
    if bits.any():
        stats["fold_at"] = mine[np.flatnonzero(bits)[0], :2]
    real_mine = mine if every_real else mine[real]
    shift2 = ((real_centers[:, 0] - real_mine[:, 0]) ** 2
              + (real_centers[:, 1] - real_mine[:, 1]) ** 2)
    stats["shift"] = float(np.sqrt(shift2.max())) if shift2.size else 0.0
    stats["fold"] = folded_reach(real_mine, real_centers)
    # column by column: numpy reduces a strided (N, 2) view several times slower
    stats["box"] = np.array([mine[:, 0].min(), mine[:, 1].min(), mine[:, 0].max(),
                             mine[:, 1].max()])
    return centers, bits


@dataclass
class WindowNormals:
    """A window's normals, which points are rough (None but for quadratic fits), the tile's
    own points, their normals' farthest reach (mm) and how to find the folds given the
    window's tool centers."""

    normals: np.ndarray
    rough: Optional[np.ndarray]
    mine: np.ndarray
    reach: float
    folds: Callable[[np.ndarray], Folds]


def _window_normals(job: TileJob, tile: Tile, window) -> WindowNormals:
    """The normals of a window's points (the search's fits: a height map's node image goes
    through :func:`tpkern.pipeline.tiled_grid.grid_pass1`), each of the tile's own proven
    to be the whole cloud's (every point's farthest neighbour lies inside the window's open
    edge), which points are rough (:func:`tpkern.method.folds.rough_points`; a point's 25
    nearest lie inside the same halo on a grid) and how to find the folds: against each
    point's FOLD_NEIGHBOURS nearest as its fit found them (quadratic fits of as many or
    more), or searched again."""
    points, owned = window.points, window.owned
    quadratic = (job.method.normals is NormalFit.quadratic_fit
                 and job.method.solves_axis_zone)
    reach = np.empty(points.shape[0])
    flags = np.zeros(points.shape[0], dtype=np.int32)
    roughness = np.zeros(points.shape[0]) if quadratic else None
    near = (np.empty((points.shape[0], FOLD_NEIGHBOURS), dtype=np.int32)
            if job.method.normals is NormalFit.quadratic_fit
            and job.method.neighbours >= FOLD_NEIGHBOURS else None)
    with KERNEL_LOCK:
        index = build_cell_index(points)
        normals = job.method.surface_normals(points, index=index, reach=reach, flags=flags,
                                             residual=roughness, neighbour_index=near)
        rough = rough_points(points, roughness, index) if roughness is not None else None
    folds = functools.partial(find_folds, points, normals, tool=job.tool, index=index,
                              neighbour_index=near)
    mine = np.compress(owned, points, axis=0)
    raise_for_flags(mine, flags[owned])
    room = window.inside_distance(mine)
    reach = reach[owned]
    short = np.flatnonzero(reach >= room)
    if short.size:
        raise halo_short(job, tile, short.size, mine[short[0]], float((reach - room).max()))
    return WindowNormals(normals, rough, mine, float(reach.max()) if reach.size else 0.0,
                         folds)


def _tiled_folds(work) -> Optional[dict]:
    """Pass 1's fold counts, as a run's fold statistics (None: none found)."""
    counts = work.whole("fold_counts").sum(axis=0)
    if not counts.sum():
        return None
    at = work.whole("fold_at")
    first = at[int(np.flatnonzero(np.isfinite(at[:, 0]))[0])]
    return {**{f"{name}_points": int(n) for name, n in zip(FOLD_BITS, counts)},
            "first_xy_mm": first.tolist(), "tiled": True}


def tile_spiral(cloud, job: TileJob, tile: Tile, spiral: Spiral, checkpoints: np.ndarray,
                batch: int = BLOCK_POINTS):
    """Batches (indices, XY) of the spiral points whose XY falls in ``tile``, in path order.

    Only the checkpoint segments whose radii reach the tile's box are swept.
    """
    lo, hi = cloud.unit_bounds(tile)
    near = np.clip(0.0, lo, hi)  # the box's point nearest the axis
    rho_min = float(np.hypot(*near))
    far = np.maximum(np.abs(lo), np.abs(hi))
    rho_max = float(np.hypot(*far))
    r_out = spiral.outer
    slack = 1e-9 * (1 + r_out)
    phi_lo = (r_out - rho_max - slack) * 360.0 / spiral.feed
    phi_hi = (r_out - rho_min + slack) * 360.0 / spiral.feed
    parts, held = [], 0
    for j in range(checkpoints.shape[0] - 1):
        first, last = int(checkpoints[j, 0]), int(checkpoints[j + 1, 0])
        if checkpoints[j, 1] > phi_hi or checkpoints[j + 1, 1] < phi_lo or last == first:
            continue
        with KERNEL_LOCK:
            phi = swept_angles(spiral, checkpoints[j, 1:].copy(), last - first)
            _, xy = angles_to_points(spiral, phi)
        uy, ux = cloud.unit_of(xy)
        mine = np.flatnonzero(tile_index(uy, ux, cloud.units, job.per_side) == tile.number)
        if mine.size:
            parts.append((first + mine, xy[mine]))
            held += mine.size
        if held >= batch:
            yield tuple(np.concatenate(p) for p in zip(*parts))
            parts, held = [], 0
    if parts:
        yield tuple(np.concatenate(p) for p in zip(*parts))


def heights_task(job: TileJob, spiral: Spiral, checkpoints: np.ndarray, shift: float,
                 covered: float, tile: Tile, scale=None, normal_reach: float = 0.0):
    """Pass 2 for one tile: tool-center heights and contact points of its spiral points, and
    with ``scale`` (a FlankScale: the cloud folds) the envelope near its marks.

    Returns (indices, values (n, 4) = z, cx, cy, cz, non-Delaunay count, the envelope's
    records or None, its seconds per step PASS2_STEPS). The spiral points go through in
    batches, so the temporaries stay bounded however long the path is. A height map's fits
    (``job.grid``) compute the centers here again, near the tile's spiral points only
    (:mod:`tpkern.pipeline.tiled_grid`): ``normal_reach``, the farthest any normal's fit
    reached in pass 1, joins the halo, so every center a spiral point could read has the
    whole cloud's normal.
    """
    from .tiled_envelope import TileFlanks

    _init(job)
    cloud = job_cloud(job)
    margin = shift + (normal_reach if job.grid else 0.0)  # what a center's answer spans
    halo = margin + job.halo_centers
    flanks = None
    results, records, non_delaunay = [], [], 0
    timer = StepTimer()
    batch = FIT_BATCH_POINTS if job.method.fits else BLOCK_POINTS
    batches = list(tile_spiral(cloud, job, tile, spiral, checkpoints, batch))
    # read only for tiles the spiral reaches; a height map's, near the spiral's points only
    windows = functools.partial(centers_window, cloud, job, tile, halo, scale, timer=timer,
                                normal_reach=normal_reach)
    if batches and job.grid and job.method.fits:
        whole = windows(np.concatenate([xy for _, xy in batches]),
                        AROUND_SPACINGS * job.spacing)
    elif batches:
        whole = windows()
    for index, xy in batches:
        with timer("search"):
            near, weights = _searched(job, whole, xy, covered, windows)
        _check_reach(job, tile, xy, weights, near.window, margin, covered)
        with timer("heights"):
            values, unproven = job.method.heights(weights, near.centers, near.surface, xy,
                                                  job.tool)
        if scale is not None:
            flanks = flanks or TileFlanks.of(cloud, _work_group(job), scale, tile, job.tool)
            envelope = flanks.envelope(xy)
            envelope.apply(values, job.method.sources(weights), near.folded)
            records.append((index[envelope.rows], *envelope.records()))
        non_delaunay += unproven
        results.append((index, values))
    seconds = np.array([timer.seconds.get(step, 0.0) for step in PASS2_STEPS])
    if not results:
        return np.empty(0, np.int64), np.empty((0, 4)), 0, None, seconds
    index, values = (np.concatenate(p) for p in zip(*results))
    joined = tuple(np.concatenate(p) for p in zip(*records)) if records else None
    return index, values, non_delaunay, joined, seconds


def _searched(job: TileJob, whole: CentersWindow, xy: np.ndarray, covered: float,
              windows: Callable[..., CentersWindow]):
    """The centers a batch of spiral points reads and their weights: a cubic fit's search
    over the centers near the batch (:meth:`CentersWindow.around`; a height map's window
    holds only those already), or over the window's every center where one point reaches
    past them (``windows()``: a height map's computed again); the Delaunay method's over
    the window."""
    near = whole
    if job.method.fits and not np.isfinite(whole.margin):
        near = whole.around(xy, AROUND_SPACINGS * job.spacing)
    while True:
        cells = near.cells  # built under the kernel lock itself
        with KERNEL_LOCK:
            weights = job.method.weights(near.centers, xy, covered=covered, index=cells,
                                         tile_spacing=job.spacing)
        if near.covers(weights.reach):
            return near, weights
        near = windows() if np.isfinite(whole.margin) else whole


def _check_reach(job, tile, xy, weights, window, shift: float, covered: float) -> None:
    """Every spiral point inside the cloud, and its answer inside the tile's window
    (``shift``: how far a center's own answer spans beyond it)."""
    lost = np.flatnonzero(np.isnan(weights.weight[:, 0]))
    if lost.size:
        raise_beyond_cloud(xy[lost], covered, f" of tile {tile.number}")
    room = window.inside_distance(xy)
    short = np.flatnonzero(weights.reach + shift >= room)
    if short.size:
        q = xy[short[0]]
        need = float((weights.reach + shift - room).max())
        raise HaloError(
            f"{job.store}: tile {tile.number}: {short.size} spiral point(s) depend on tool "
            f"centers beyond the tile's halo of {shift + job.halo_centers:.6f} mm (largest "
            f"tool-center shift {shift:.6f} mm + {job.halo_centers:.6f} mm), the first at "
            f"x = {q[0]:.6f}, y = {q[1]:.6f} mm; rerun with a halo of "
            f"{job.halo_centers + need + job.spacing:.4f} mm or more")


class TiledRun:
    """One tiled tool-path job: its tiles, its work store, and how far it has got."""

    def __init__(self, store, out, *, tool: Tool = Tool(), spiral: Spiral = Spiral(),
                 neighbours: Optional[int] = None, memory_limit: float = 2e9, scheduler=None,
                 halo: Optional[float] = None, arch: Optional[str] = None,
                 tile_units: Optional[int] = None, interp: str = "high-order",
                 normals: Optional[str] = None, method: Optional[Method] = None,
                 progress: Optional[ProgressCallback] = None):
        self.method = method or resolve_method(interp, normals, neighbours)
        self.method.check_tiled()
        self.store, self.out = Path(store), Path(out)
        self.cloud = open_chunked(self.store)
        self.tool, self.spiral_given = tool, spiral
        self.scheduler = Scheduler(scheduler)
        self.progress = progress
        spacing = self.cloud.typical_spacing
        halo_normals = halo if halo is not None else HALO_NORMALS_SPACINGS * spacing
        halo_centers = halo if halo is not None else HALO_CENTERS_SPACINGS * spacing
        self.tile_units = tile_units
        per = tile_units or tiles_per_side(self.cloud, memory_limit, self.scheduler.workers,
                                           halo_normals, BYTES_NORMALS)
        self.tiles = plan_tiles(self.cloud.units, per)
        self.work_path = work_path_for(self.out)
        self.job = TileJob(str(self.store.resolve()), str(self.work_path.resolve()), tool,
                           self.method, float(halo_normals), float(halo_centers), arch, per,
                           sector_count(self.cloud.points_valid), spacing, float(memory_limit),
                           grid=isinstance(self.cloud, HeightMapCloud)
                           and grid_applies(self.method, self.cloud.spacing))
        self.resumed = {"normals": 0, "heights": 0}
        self.preview: Optional[ToolPath] = None  # every preview_stride-th point, for the page
        self.preview_stride = 1

    def _identity(self) -> dict:
        marker = self.store / "zarr.json"
        return {"store": self.job.store,
                "store_mtime_ns": marker.stat().st_mtime_ns if marker.exists() else 0,
                "tool": dataclasses.asdict(self.tool),
                "spiral": dataclasses.asdict(self.spiral_given),
                "method": [self.method.interpolation.value, self.method.normals.value,
                           self.method.neighbours],
                "halo": [self.job.halo_normals, self.job.halo_centers],
                "per_side": self.job.per_side, "tiles": len(self.tiles),
                "memory_limit": self.job.memory_limit, "tile_units": self.tile_units,
                "workers": self.scheduler.workers}

    def open_work(self) -> WorkStore:
        """The work store of an interrupted run of this very job, or a new one."""
        work = WorkStore(self.work_path, self.cloud, len(self.tiles), self.job.sectors,
                         fingerprint(self._identity()), self.out, centers=not self.job.grid)
        if self.job.grid and not work.reopened:  # what pass 2 needs to find its centers
            create_shift_boxes(self.cloud, work.group)
        return work

    def run(self, writer=None, options=None) -> PathSummary:
        """Compute the path and write it to ``out`` (an NC program with ``writer``)."""
        try:
            with keeping_chunks(self._chunk_cache_bytes()):
                return self._run(writer, options)
        finally:
            prefetch.forget()
            self.scheduler.close()

    def _chunk_cache_bytes(self) -> int:
        """A height map's chunks one window spans (its tile and a chunk each side): what
        the next tile in the row shares with it; at most an eighth of the memory limit."""
        if not isinstance(self.cloud, HeightMapCloud):
            return 0
        chunk = 8 * self.cloud.chunk[0] * self.cloud.chunk[1]
        return int(min(chunk * (self.job.per_side + 2) ** 2, self.job.memory_limit / 8))

    def run_pass(self, name: str, task, tiles, done: np.ndarray, record,
                 halo: Optional[float] = None) -> None:
        """Run ``task`` on the tiles not yet ``done``, recording each result as it comes
        (``halo``: the task reads each tile's window with it; here, the next one is read
        while a tile computes)."""
        pending = [t for t in tiles if not done[t.number]]
        self.resumed[name] = len(tiles) - len(pending)
        finished = [self.resumed[name]]

        def recorded(tile, result):
            record(tile, result)
            finished[0] += 1
            if self.progress:
                self.progress(f"tiles: {name}", finished[0], len(tiles))

        ahead = (None if halo is None else
                 functools.partial(prefetch.read_ahead, self.cloud, halo=halo))
        self.scheduler.run(task, pending, recorded, ahead)

    def _run(self, writer, options) -> PathSummary:
        timer = StepTimer()
        work = self.open_work()
        with timer("normals"):
            self.run_pass("normals", functools.partial(normals_task, self.job), self.tiles,
                          work.whole("done"), lambda tile, s: work.record_tile(tile.number, s),
                          halo=self.job.halo_normals)
        shift = float(work.whole("shift").max())
        normal_reach = float(work.whole("normal_reach").max())
        covered = radius_from_sectors(work.whole("sector_reach").max(axis=0))
        check_r_out(self.spiral_given.r_out, covered, self.job.sectors)
        spiral = with_r_out(self.spiral_given, covered)
        checkpoints = spiral_checkpoints(spiral, CHECKPOINT_POINTS)
        total = int(checkpoints[-1, 0])
        # pass 2 tiles: sized for the halo the largest shift asks for
        margin = shift + (normal_reach if self.job.grid else 0.0)
        job = dataclasses.replace(self.job, per_side=self.tile_units or tiles_per_side(
            self.cloud, self.job.memory_limit, self.scheduler.workers,
            margin + self.job.halo_centers, BYTES_HEIGHTS))
        tiles = plan_tiles(self.cloud.units, job.per_side)
        used = int(work.whole("owned").sum())
        scale = flanks = None
        if self.method.solves_axis_zone and work.whole("fold_counts").sum():
            with timer("envelope"):
                scale, flanks = self._flanks(work, used)
            work.start_envelope_rows(total, CHECKPOINT_POINTS)
        work.start_heights(len(tiles), total, CHECKPOINT_POINTS)
        with timer("interpolation"):
            task = functools.partial(heights_task, job, spiral, checkpoints, shift, covered,
                                     scale=scale, normal_reach=normal_reach)
            self.run_pass("heights", task, tiles, work.whole("done_heights"),
                          lambda tile, r: work.record_heights(tile.number, *r),
                          halo=margin + self.job.halo_centers)
        axis_points = 0
        if self.method.solves_axis_zone:
            with timer("axis_zone"):
                axis_points = tiled_axis_zone(self.cloud, work, spiral, checkpoints,
                                              self.method, self.tool, used,
                                              envelope=scale is not None)
        folds = _tiled_folds(work)
        if scale is not None and flanks is not None:  # the envelope's counts join the folds'
            folds = {**(folds or {}), **envelope_stats(work, flanks)}
        read = self.cloud.points_stored
        stats = RunStats(
            points_read=read, points_dropped=read - used, points_used=used,
            interp=self.method.interpolation.value, normals=self.method.normals.value,
            neighbours=self.method.neighbours, covered_radius=covered, spiral_points=total,
            non_delaunay_points=int(work.whole("non_delaunay").sum()),
            axis_contact_points=axis_points, seconds=timer.seconds, folds=folds,
            tiles={"tiles": [len(self.tiles), len(tiles)],
                   "per_side_units": [self.job.per_side, job.per_side],
                   "resumed": dict(self.resumed), "largest_shift_mm": shift,
                   "halo_mm": [self.job.halo_normals, margin + self.job.halo_centers],
                   "scheduler": self.scheduler.name,
                   "normals_pass_seconds": dict(zip(PASS1_STEPS, map(
                       float, work.whole("seconds").sum(axis=0)))),
                   "heights_pass_seconds": dict(zip(PASS2_STEPS, map(
                       float, work.whole("heights_seconds").sum(axis=0))))})
        with timer("write"):
            summary = self._write(work, spiral, checkpoints, total, stats, writer, options)
        stats.seconds_total = timer.total()
        work.remove()
        return summary

    def _flanks(self, work, used: int):
        """The envelope's passes over the tiles (:mod:`tpkern.pipeline.tiled_envelope`): the
        cloud's FlankScale and how many flanks it has."""
        self.cloud.create_point_array(work.group, "flank_residual", 1)
        work.start_pass("flanks", len(self.tiles), {"steepest": ("float64", 0.0)})
        self.run_pass("flanks", functools.partial(flanks_task, self.job), self.tiles,
                      work.whole("done_flanks"),
                      lambda tile, s: work.record_pass("flanks", tile.number, s))
        scale = flank_scale(self.cloud, work, used)
        work.start_pass("labels", len(self.tiles), {"label_count": ("int64", 0)})
        self.run_pass("labels", functools.partial(labels_task, self.job, scale), self.tiles,
                      work.whole("done_labels"),
                      lambda tile, s: work.record_pass("labels", tile.number, s))
        return scale, join_labels(work, self.tiles, scale)

    # -- assembling the path ------------------------------------------------------------------
    def _write(self, work, spiral, checkpoints, total, stats, writer, options) -> PathSummary:
        summary = self._summary(work, spiral, checkpoints, total, stats)
        blocks = functools.partial(self._previewed, functools.partial(
            self._blocks, work, spiral, checkpoints), max(1, -(-total // PREVIEW_POINTS)))
        if writer is not None:
            from ..io.nc import write_program_blocks

            write_program_blocks(summary, blocks, writer, self.out, options)
        else:
            from ..io.files import write_toolpath_blocks

            write_toolpath_blocks(summary, blocks, self.out)
        return summary

    def _previewed(self, blocks, stride: int):
        """The blocks as they are, every ``stride``-th point kept in ``self.preview`` (a
        ToolPath of at most PREVIEW_POINTS) for the run's page: its maps and the path."""
        kept, start = [], 0
        for block in blocks():
            first = (-start) % stride
            kept.append({name: values[first::stride] for name, values in block.columns().items()})
            start += len(block)
            yield block
        if kept:
            columns = {name: np.concatenate([k[name] for k in kept]) for name in kept[0]}
            self.preview = ToolPath(**columns, tool=self.tool,  # type: ignore[arg-type]
                                    spiral=block.spiral)
            self.preview_stride = stride

    def _blocks(self, work, spiral, checkpoints):
        """The path in blocks of BLOCK_POINTS, regenerated from the checkpoints."""
        per_block = BLOCK_POINTS // CHECKPOINT_POINTS
        for j in range(0, checkpoints.shape[0] - 1, per_block):
            first = int(checkpoints[j, 0])
            last = int(checkpoints[min(j + per_block, checkpoints.shape[0] - 1), 0])
            yield self._rows(work, spiral, checkpoints[j, 1:].copy(), first, last)

    def _rows(self, work, spiral, state, first, last) -> ToolPath:
        c, xy = angles_to_points(spiral, swept_angles(spiral, state, last - first))
        return assemble_path(c, xy, work.path_rows(first, last), self.tool, spiral)

    def _summary(self, work, spiral, checkpoints, total, stats) -> PathSummary:
        # the median step needs every step: C alone, regenerated block by block (8 B a point)
        counts = np.diff(checkpoints[:, 0]).astype(int)
        c = np.concatenate([
            angles_to_points(spiral, swept_angles(spiral, checkpoints[j, 1:].copy(), count))[0]
            for j, count in enumerate(counts)])
        step = typical_angle_step(c, spiral.angle_step)
        del c
        j = int(np.searchsorted(checkpoints[:, 0], total - 1, side="right") - 1)
        first_block = self._rows(work, spiral, checkpoints[0, 1:].copy(), 0, 1)
        tail = self._rows(work, spiral, checkpoints[j, 1:].copy(), int(checkpoints[j, 0]),
                          total)
        return PathSummary(tool=self.tool, spiral=spiral, points=total, angle_step=step,
                           first=first_block, last=tail.rows(len(tail) - 1, None), stats=stats)


def generate_toolpath_tiled(store, out, *, tool: Tool = Tool(), spiral: Spiral = Spiral(),
                            neighbours: Optional[int] = None, memory_limit: float = 2e9,
                            scheduler=None, halo: Optional[float] = None, writer=None,
                            options=None, arch: Optional[str] = None,
                            tile_units: Optional[int] = None, interp: str = "high-order",
                            normals: Optional[str] = None, method: Optional[Method] = None,
                            progress: Optional[ProgressCallback] = None,
                            neighbors: Optional[int] = None) -> PathSummary:
    """Compute the tool path of a tiled cloud store and write it to ``out``.

    Parameters
    ----------
    store : path
        A tiled cloud store (``tpkern ingest --chunked``).
    out : path
        ``.csv`` / ``.zarr`` tool path, or with ``writer`` an NC program.
    memory_limit : float
        Bytes all workers together may use; sets the tile size.
    scheduler : None, "processes", a Dask address or Client
        See :class:`tpkern.pipeline.schedulers.Scheduler`.
    halo : float, optional
        Halo in mm for both passes (default: 8 and 12 point spacings, the second added to
        the largest tool-center shift).
    tile_units : int, optional
        Tiles of this many chunks (bins) a side, instead of the size the memory limit picks.
    interp, normals, neighbours, method
        As for :func:`tpkern.generate_toolpath` (plane-fit or quadratic-fit normals).

    Returns
    -------
    PathSummary
        Its ``stats`` hold points, tiles (and how many a restart skipped), times.
    """
    from .memory import renamed

    run = TiledRun(store, out, tool=tool, spiral=spiral,
                   neighbours=renamed(neighbours, neighbors), memory_limit=memory_limit,
                   scheduler=scheduler, halo=halo, arch=arch, tile_units=tile_units,
                   interp=interp, normals=normals, method=method, progress=progress)
    return run.run(writer=writer, options=options)
