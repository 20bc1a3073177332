"""Tool paths from clouds larger than memory: tiles with halos, restartable, here or on Dask.

The cloud is a tiled store (:mod:`tpkern.chunked`). The work runs in two passes over its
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
import hashlib
import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from . import runtime
from .chunked import Tile, open_chunked, plan_tiles, tile_index
from .errors import BeyondCloudError, HaloError, ToolpathParameterError
from .cubic import cubic_weights, fitted_heights
from .highorder import FIT_NEIGHBOURS, global_contact_heights
from .interpolation import check_r_out, linear_weights, radius_from_sectors, sector_count
from .kernels import offset
from .neighbours import build_cell_index, check_k, nearest_neighbours
from .normals import estimate_normals, quadratic_fit_normals, raise_for_flags
from .progress import ProgressCallback
from .schedulers import KERNEL_LOCK, Scheduler
from .spiral import angles_to_points, spiral_checkpoints, swept_angles, with_r_out
from .tool_center import tool_center_cloud
from .toolpath import (AXIS_FIT_POINTS, SolvedRows, axis_slope2, axis_zone_from, folded_reach,
                       grown_zone, resolve_methods)
from .types import PathSummary, Spiral, Tool, ToolPath, typical_angle_step

HALO_NORMALS_SPACINGS = 8.0   # default normals halo, in point spacings (k_n <= 32 reach ~3)
HALO_CENTERS_SPACINGS = 12.0  # default margin beyond the largest shift, in point spacings
AXIS_WINDOW_SPACINGS = 16.0   # the axis zone's points reach this far beyond what it needs
TILED_NORMALS = ("plane-fit", "quadratic-fit")
BYTES_NORMALS = 300           # peak bytes per window point in pass 1
BYTES_HEIGHTS = 200           # ... and in pass 2
BASE_BYTES = 500e6            # the interpreter, Taichi and zarr before any tile
CHECKPOINT_POINTS = 1 << 16   # spiral points between sweep checkpoints (= work path chunk)
BLOCK_POINTS = 1 << 20        # spiral points per block written to the output
FIT_BATCH_POINTS = 1 << 17    # spiral points per cubic-fit batch (~150 MB of temporaries)
WORK_FORMAT = "tpkern.work"


@dataclass(frozen=True)
class TileJob:
    """What a tile task needs (picklable: it travels to Dask workers)."""

    store: str
    work: str
    tool: Tool
    neighbors: int
    halo_normals: float
    halo_centers: float
    arch: Optional[str]
    per_side: int
    sectors: int
    spacing: float
    memory_limit: float
    interp: str = "linear"
    normals: str = "plane-fit"


def work_path_for(out: Path) -> Path:
    return out.with_name(f".{out.name}.tpkern-work.zarr")


def tiles_per_side(cloud, memory_limit: float, workers: int, halo: float,
                   bytes_per_point: float) -> int:
    """The largest tile (in units a side) whose window fits the memory limit per worker."""
    budget = memory_limit / max(workers, 1) - BASE_BYTES
    if isinstance(getattr(cloud, "chunk", None), tuple):
        unit = np.array(cloud.chunk, dtype=float)
        halo_pts = halo / cloud.spacing[::-1]
    else:
        side = cloud.size / cloud.typical_spacing
        unit = np.array([side, side])
        halo_pts = np.full(2, halo / cloud.typical_spacing)
    per = 1
    while per < max(cloud.units):
        nxt = per + 1
        if np.prod(nxt * unit + 2 * halo_pts) * bytes_per_point > budget:
            break
        per = nxt
    tile = float(np.prod(unit + 2 * halo_pts) * bytes_per_point)
    if tile > budget:
        workers = max(workers, 1)
        need = workers * (BASE_BYTES + tile)
        raise ToolpathParameterError(
            f"--memory-limit {memory_limit / 1e9:.2f} GB is too small: each of {workers} "
            f"worker(s) needs {BASE_BYTES / 1e9:.2f} GB fixed (the interpreter, Taichi, "
            f"zarr) + {tile / 1e9:.2f} GB for one store chunk and its halo; give "
            f"--memory-limit {np.ceil(need / 1e8) / 10:.1f}GB or more, or re-ingest with "
            "smaller chunks (tpkern ingest --chunked --chunk N)")
    return per


def _work(job: TileJob, mode: str = "r+"):
    import zarr

    return zarr.open_group(job.work, mode=mode)


def _init(job: TileJob) -> None:
    if runtime.current_arch() is None:
        runtime.init(job.arch)


def normals_task(job: TileJob, tile: Tile) -> dict:
    """Pass 1 for one tile: tool centers of its own points, and what the spiral needs to know."""
    _init(job)
    cloud = open_chunked(job.store)
    window = cloud.window(tile, job.halo_normals)
    points = window.points
    owned = window.owned
    stats = {"owned": int(owned.sum()), "shift": 0.0, "reach": np.zeros(job.sectors),
             "fold": 0.0, "box": np.array([np.inf, np.inf, -np.inf, -np.inf])}
    if stats["owned"]:
        check_k(job.neighbors, max(points.shape[0], job.neighbors))
        if points.shape[0] < job.neighbors:
            p = points[owned][0]
            raise HaloError(
                f"{job.store}: tile {tile.number}: its window holds {points.shape[0]} point(s), "
                f"fewer than k_n = {job.neighbors}, around x = {p[0]:.6f}, y = {p[1]:.6f} mm "
                f"(sparse data); rerun with a --halo above {job.halo_normals:.4f} mm")
        reach = np.empty(points.shape[0])
        flags = np.zeros(points.shape[0], dtype=np.int32)
        with KERNEL_LOCK:
            cells = build_cell_index(points)
            if job.normals == "quadratic-fit":
                normals = quadratic_fit_normals(points, job.neighbors, index=cells, reach=reach)
            else:
                normals = estimate_normals(points, job.neighbors, index=cells, reach=reach,
                                           flags=flags)
        mine = points[owned]
        raise_for_flags(mine, flags[owned])
        room = window.inside_distance(mine)
        reach = reach[owned]
        short = np.flatnonzero(reach >= room)
        if short.size:
            p = mine[short[0]]
            need = float((reach - room).max())
            raise HaloError(
                f"{job.store}: tile {tile.number}: {short.size} point(s) have neighbours beyond "
                f"the tile's halo of {job.halo_normals:.6f} mm, the first at x = {p[0]:.6f}, "
                f"y = {p[1]:.6f} mm (sparse data or a large dropout); rerun with --halo "
                f"{job.halo_normals + need + job.spacing:.4f} or more")
        with KERNEL_LOCK:
            if job.interp == "high-order":
                centers, own_plane = tool_center_cloud(mine, normals[owned], job.tool,
                                                       center_rake_plane=True,
                                                       with_own_plane=True)
                centers[~own_plane] = np.nan  # the rake angle's hole: left out, as in memory
            else:
                centers, own_plane = tool_center_cloud(mine, normals[owned], job.tool), None
            real = slice(None) if own_plane is None else own_plane
            offset.sector_reach(np.ascontiguousarray(centers[real]), stats["reach"])
        shift2 = ((centers[real, 0] - mine[real, 0]) ** 2
                  + (centers[real, 1] - mine[real, 1]) ** 2)
        stats["shift"] = float(np.sqrt(shift2.max())) if shift2.size else 0.0
        stats["fold"] = folded_reach(mine[real], centers[real])
        stats["box"] = np.concatenate([mine[:, :2].min(axis=0), mine[:, :2].max(axis=0)])
    else:
        centers = np.empty((0, 3))
    cloud.write_centers(_work(job), tile, window, centers)
    return stats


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
    slack = 1e-9 * (1 + spiral.r_out)
    phi_lo = (spiral.r_out - rho_max - slack) * 360.0 / spiral.feed
    phi_hi = (spiral.r_out - rho_min + slack) * 360.0 / spiral.feed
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
                 covered: float, tile: Tile):
    """Pass 2 for one tile: tool-center heights and contact points of its spiral points.

    Returns (indices, values (n, 4) = z, cx, cy, cz, non-Delaunay count). The spiral points
    go through in batches, so the temporaries stay bounded however long the path is.
    """
    _init(job)
    cloud = open_chunked(job.store)
    halo = shift + job.halo_centers
    window = None
    results, non_delaunay = [], 0
    # a cubic fit holds 20 neighbours and their values per spiral point: smaller batches
    batch = BLOCK_POINTS if job.interp == "linear" else FIT_BATCH_POINTS
    for index, xy in tile_spiral(cloud, job, tile, spiral, checkpoints, batch):
        if window is None:  # read the window only for tiles the spiral reaches
            window = cloud.window(tile, halo)
            centers = cloud.read_centers(_work(job), window)
            surface = window.points
            real = np.isfinite(centers[:, 0])  # NaN: no center in its own rake plane
            if not real.all():
                centers, surface = centers[real], surface[real]
            with KERNEL_LOCK:
                cells = build_cell_index(centers)
        with KERNEL_LOCK:
            if job.interp == "linear":
                weights = linear_weights(centers, xy, index=cells, outside="nan",
                                         patch_spacing=job.spacing)
            else:
                weights = cubic_weights(centers, xy, index=cells, covered=covered)
        lost = np.flatnonzero(np.isnan(weights.weight[:, 0]))
        if lost.size:
            rho = np.hypot(xy[lost, 0], xy[lost, 1])
            raise BeyondCloudError(
                f"{lost.size} spiral point(s) of tile {tile.number} lie outside the tool-center "
                f"cloud, the first at radius {rho[0]:.6f} mm; the cloud covers radius "
                f"{covered:.6f} mm")
        room = window.inside_distance(xy)
        short = np.flatnonzero(weights.reach + shift >= room)
        if short.size:
            q = xy[short[0]]
            need = float((weights.reach + shift - room).max())
            raise HaloError(
                f"{job.store}: tile {tile.number}: {short.size} spiral point(s) depend on tool "
                f"centers beyond the tile's halo of {halo:.6f} mm (largest tool-center shift "
                f"{shift:.6f} mm + {job.halo_centers:.6f} mm), the first at x = {q[0]:.6f}, "
                f"y = {q[1]:.6f} mm; rerun with --halo "
                f"{job.halo_centers + need + job.spacing:.4f} or more")
        values = np.empty((index.size, 4))
        if job.interp == "linear":
            values[:, 0] = weights.apply(centers[:, 2])
            values[:, 1:] = weights.apply(window.points)
            non_delaunay += int((weights.status != 0).sum())
        else:
            values[:, 0], values[:, 1:] = fitted_heights(weights, centers, surface, xy,
                                                         job.tool)
        results.append((index, values))
    if not results:
        return np.empty(0, np.int64), np.empty((0, 4)), 0
    index, values = (np.concatenate(p) for p in zip(*results))
    return index, values, non_delaunay


def write_rows(path_rows, index: np.ndarray, values: np.ndarray) -> None:
    """Put a tile's path rows (``index`` ascending) into the work array, chunk by chunk."""
    chunk = path_rows.chunks[0]
    cuts = np.flatnonzero(np.diff(index // chunk)) + 1
    for rows, vals in zip(np.split(index, cuts), np.split(values, cuts)):
        if not rows.size:
            continue
        first = int(rows[0]) // chunk * chunk
        last = min(first + chunk, path_rows.shape[0])
        block = np.asarray(path_rows[first:last])
        block[rows - first] = vals
        path_rows[first:last] = block


class TiledRun:
    """One tiled tool-path job: its tiles, its work store, and how far it has got."""

    def __init__(self, store, out, *, tool: Tool = Tool(), spiral: Spiral = Spiral(),
                 neighbors: Optional[int] = None, memory_limit: float = 2e9, scheduler=None,
                 halo: Optional[float] = None, arch: Optional[str] = None,
                 tile_units: Optional[int] = None, interp: str = "high-order",
                 normals: Optional[str] = None,
                 progress: Optional[ProgressCallback] = None):
        # a scan's own triangulation needs the whole scan
        normals, neighbors = resolve_methods(interp, normals, neighbors, TILED_NORMALS)
        self.interp, self.normals = interp, normals
        self.store, self.out = Path(store), Path(out)
        self.cloud = open_chunked(self.store)
        self.tool, self.spiral_given, self.neighbors = tool, spiral, neighbors
        self.scheduler = Scheduler(scheduler)
        self.progress = progress
        spacing = self.cloud.typical_spacing
        halo_normals = halo if halo is not None else HALO_NORMALS_SPACINGS * spacing
        halo_centers = halo if halo is not None else HALO_CENTERS_SPACINGS * spacing
        self.tile_units = tile_units
        per = tile_units or tiles_per_side(self.cloud, memory_limit, self.scheduler.workers,
                                           halo_normals, BYTES_NORMALS)
        self.tiles = plan_tiles(self.cloud.units, per)
        sectors = sector_count(self.cloud.points_valid)
        self.work_path = work_path_for(self.out)
        self.job = TileJob(str(self.store.resolve()), str(self.work_path.resolve()), tool,
                           neighbors, float(halo_normals), float(halo_centers), arch, per,
                           sectors, spacing, float(memory_limit), interp, normals)
        self.resumed = {"normals": 0, "heights": 0}

    # -- the work store -----------------------------------------------------------------------
    def _fingerprint(self) -> str:
        marker = self.store / "zarr.json"
        identity = {"store": self.job.store,
                    "store_mtime_ns": marker.stat().st_mtime_ns if marker.exists() else 0,
                    "tool": dataclasses.asdict(self.tool),
                    "spiral": dataclasses.asdict(self.spiral_given),
                    "neighbors": self.neighbors, "interp": self.interp,
                    "normals": self.normals, "halo": [self.job.halo_normals,
                                                          self.job.halo_centers],
                    "per_side": self.job.per_side, "tiles": len(self.tiles),
                    "memory_limit": self.job.memory_limit, "tile_units": self.tile_units,
                    "workers": self.scheduler.workers}
        return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()

    def _open_work(self):
        """Open the work store of an interrupted run of this very job, or start a new one."""
        import zarr

        fingerprint = self._fingerprint()
        if self.work_path.exists():
            try:
                work = zarr.open_group(str(self.work_path), mode="r+")
                meta = dict(work.attrs).get("tpkern", {})
                if meta.get("format") == WORK_FORMAT and meta.get("job") == fingerprint:
                    return work, True
            except Exception:  # a damaged or foreign folder: start again
                pass
            shutil.rmtree(self.work_path)
        work = zarr.open_group(str(self.work_path), mode="w", zarr_format=3)
        n = len(self.tiles)
        work.create_array("done", shape=(n,), dtype="int8", chunks=(1,), fill_value=0)
        work.create_array("shift", shape=(n,), dtype="float64", chunks=(1,), fill_value=0.0)
        work.create_array("owned", shape=(n,), dtype="int64", chunks=(1,), fill_value=0)
        work.create_array("sector_reach", shape=(n, self.job.sectors), dtype="float64",
                          chunks=(1, self.job.sectors), fill_value=0.0)
        work.create_array("fold", shape=(n,), dtype="float64", chunks=(1,), fill_value=0.0)
        work.create_array("box", shape=(n, 4), dtype="float64", chunks=(1, 4),
                          fill_value=np.nan)
        self.cloud.create_center_array(work)
        work.attrs["tpkern"] = {"format": WORK_FORMAT, "version": 1, "job": fingerprint,
                                "output": str(self.out)}
        return work, False

    def _report(self, step: str, done: int, total: int) -> None:
        if self.progress:
            self.progress(step, done, total)

    # -- the passes ---------------------------------------------------------------------------
    def run(self, writer=None, options=None) -> PathSummary:
        """Compute the path and write it to ``out`` (an NC program with ``writer``)."""
        try:
            return self._run(writer, options)
        finally:
            self.scheduler.close()

    def _run(self, writer, options) -> PathSummary:
        t0 = time.perf_counter()
        timings = {}
        work, _ = self._open_work()
        done = np.asarray(work["done"][...])
        n = len(self.tiles)
        self.resumed["normals"] = int(done.sum())

        pending = [t for t in self.tiles if not done[t.number]]
        finished = [n - len(pending)]

        def record_normals(tile, stats):
            work["shift"][tile.number] = stats["shift"]
            work["owned"][tile.number] = stats["owned"]
            work["sector_reach"][tile.number] = stats["reach"]
            work["fold"][tile.number] = stats["fold"]
            work["box"][tile.number] = stats["box"]
            work["done"][tile.number] = 1
            finished[0] += 1
            self._report("tiles: normals", finished[0], n)

        t = time.perf_counter()
        self.scheduler.run(functools.partial(normals_task, self.job), pending, record_normals)
        timings["normals"] = time.perf_counter() - t

        shift = float(np.asarray(work["shift"][...]).max())
        reach = np.asarray(work["sector_reach"][...]).max(axis=0)
        covered = radius_from_sectors(reach)
        check_r_out(self.spiral_given.r_out, covered, reach.shape[0])
        spiral = with_r_out(self.spiral_given, covered)
        checkpoints = spiral_checkpoints(spiral, CHECKPOINT_POINTS)
        total = int(checkpoints[-1, 0])
        if "path" not in work:
            work.create_array("path", shape=(total, 4), dtype="float64",
                              chunks=(CHECKPOINT_POINTS, 4), fill_value=np.nan, compressors=None)
        path_rows = work["path"]

        # pass 2 tiles: sized for the halo the largest shift asks for
        job = dataclasses.replace(self.job, per_side=self.tile_units or tiles_per_side(
            self.cloud, self.job.memory_limit, self.scheduler.workers,
            shift + self.job.halo_centers, BYTES_HEIGHTS))
        tiles = plan_tiles(self.cloud.units, job.per_side)
        if "done_heights" not in work:
            work.create_array("done_heights", shape=(len(tiles),), dtype="int8", chunks=(1,),
                              fill_value=0)
            work.create_array("non_delaunay", shape=(len(tiles),), dtype="int64", chunks=(1,),
                              fill_value=0)
        done = np.asarray(work["done_heights"][...])
        self.resumed["heights"] = int(done.sum())
        pending = [t for t in tiles if not done[t.number]]
        n = len(tiles)
        finished = [n - len(pending)]

        def record_heights(tile, result):
            index, values, non_delaunay = result
            write_rows(path_rows, index, values)
            work["non_delaunay"][tile.number] = non_delaunay
            work["done_heights"][tile.number] = 1
            finished[0] += 1
            self._report("tiles: heights", finished[0], n)

        t = time.perf_counter()
        task = functools.partial(heights_task, job, spiral, checkpoints, shift, covered)
        self.scheduler.run(task, pending, record_heights)
        timings["interpolation"] = time.perf_counter() - t

        used = int(np.asarray(work["owned"][...]).sum())
        axis_points = 0
        if self.interp == "high-order":
            t = time.perf_counter()
            axis_points = self._axis_zone(work, spiral, checkpoints, path_rows, used)
            timings["axis_zone"] = time.perf_counter() - t
        read = self.cloud.shape[0] * self.cloud.shape[1] if self.cloud.kind == "grid" else used
        stats = {"points_read": read, "points_dropped": read - used, "points_used": used,
                 "neighbors": self.neighbors, "normals": self.normals, "interp": self.interp,
                 "axis_contact_points": axis_points,
                 "covered_radius": covered, "spiral_points": total,
                 "non_delaunay_points": int(np.asarray(work["non_delaunay"][...]).sum()),
                 "tiles": [len(self.tiles), len(tiles)],
                 "tiles_per_side_units": [self.job.per_side, job.per_side],
                 "tiles_resumed": dict(self.resumed), "largest_shift_mm": shift,
                 "halo_mm": [self.job.halo_normals, shift + self.job.halo_centers],
                 "scheduler": self.scheduler.name, "seconds": timings}
        t = time.perf_counter()
        summary = self._summary(spiral, checkpoints, path_rows, total, stats)
        blocks = functools.partial(self._blocks, spiral, checkpoints, path_rows, total)
        if writer is not None:
            from .nc import write_program_blocks

            write_program_blocks(summary, blocks, writer, self.out, options)
        else:
            from .io import write_toolpath_blocks

            write_toolpath_blocks(summary, blocks, self.out)
        timings["write"] = time.perf_counter() - t
        stats["seconds_total"] = time.perf_counter() - t0
        shutil.rmtree(self.work_path, ignore_errors=True)
        return summary

    # -- the axis zone (high-order) ---------------------------------------------------------
    def _axis_window(self, half_width: float, around: np.ndarray, k: int,
                     reaches: float = 1.0) -> np.ndarray:
        """The cloud's points in whole units covering the square |x|, |y| <= half_width,
        widened until each XY of ``around`` sees its k nearest points, ``reaches`` times
        over, inside it (a dropout at the axis pushes them out), as the whole cloud would."""
        while True:
            corners = np.array([[-half_width, -half_width], [half_width, half_width]])
            (uy0, uy1), (ux0, ux1) = self.cloud.unit_of(corners)
            tile = Tile(-1, int(uy0), int(uy1) + 1, int(ux0), int(ux1) + 1)
            points = self.cloud.window(tile, 0.0).points
            whole = (tile.uy0 == 0 and tile.ux0 == 0 and tile.uy1 >= self.cloud.units[0]
                     and tile.ux1 >= self.cloud.units[1])
            if points.shape[0] >= k:
                with KERNEL_LOCK:
                    _, dist = nearest_neighbours(points, k, query=around)
                need = float((np.abs(around).max(axis=1) + reaches * dist[:, -1]).max())
                if need < half_width or whole:
                    return points
            elif whole:
                return points
            half_width *= 2.0

    def _axis_zone(self, work, spiral, checkpoints, path_rows, used: int) -> int:
        """Exact contact solves near the axis, as in memory (:func:`grown_zone`).

        The zone is small (around the rake angle's hole, the fold and the band where the
        tool-center surface is singular), so the points around the axis are read into memory
        whole, with their normals: the zone grows ring by ring as in memory, on a window that
        is doubled until it holds everything the rings read.
        """
        box = np.asarray(work["box"][...])
        lo, hi = np.nanmin(box[:, :2], axis=0), np.nanmax(box[:, 2:], axis=0)
        spacing = float(np.sqrt(max(float(np.prod(hi - lo)), 1e-300) / used))
        near_axis = self._axis_window(AXIS_WINDOW_SPACINGS * spacing, np.zeros((1, 2)),
                                      AXIS_FIT_POINTS)
        fold = float(np.asarray(work["fold"][...]).max())
        start = axis_zone_from(fold, axis_slope2(near_axis), spacing, self.tool)
        if start == 0.0:
            return 0
        gather = 2.0 * start + self.tool.radius
        while True:
            rows, xy = self._spiral_within(spiral, checkpoints, gather)
            z_fit = np.asarray(path_rows.get_orthogonal_selection((rows, slice(0, 1))))[:, 0]
            width = self.tool.radius + AXIS_WINDOW_SPACINGS * spacing
            points = self._axis_window(gather + width, np.zeros((1, 2)), FIT_NEIGHBOURS)
            with KERNEL_LOCK:
                normals = quadratic_fit_normals(points, self.neighbors)
                index = build_cell_index(points)

            def solve(query):
                with KERNEL_LOCK:
                    return global_contact_heights(points, normals, query, self.tool,
                                                  index=index, spacing=spacing)

            rho = np.hypot(xy[:, 0], xy[:, 1])
            solved = SolvedRows(solve, xy)
            zone, reach = grown_zone(rho, z_fit, solved.heights, start, spacing, spiral.r_out)
            if reach < gather or gather >= 0.5 * spiral.r_out:
                break
            gather *= 2.0
        inside = np.flatnonzero(rho < zone)
        if inside.size == 0:
            return 0
        z, contact = solved(inside)
        write_rows(path_rows, rows[inside], np.column_stack([z, contact]))
        return int(inside.size)

    def _spiral_within(self, spiral, checkpoints, radius: float):
        """Path rows and XY of the spiral points within ``radius`` of the axis."""
        rows, xy = [], []
        for j in reversed(range(checkpoints.shape[0] - 1)):  # the path ends at the axis
            first, last = int(checkpoints[j, 0]), int(checkpoints[j + 1, 0])
            _, part = angles_to_points(spiral, swept_angles(spiral, checkpoints[j, 1:].copy(),
                                                            last - first))
            inside = np.flatnonzero(np.hypot(part[:, 0], part[:, 1]) < radius)
            rows.append(first + inside)
            xy.append(part[inside])
            if inside.size < part.shape[0]:
                break
        return np.concatenate(rows[::-1]), np.concatenate(xy[::-1])

    # -- assembling the path ------------------------------------------------------------------
    def _blocks(self, spiral, checkpoints, path_rows, total):
        """The path in blocks of BLOCK_POINTS, regenerated from the checkpoints."""
        per_block = BLOCK_POINTS // CHECKPOINT_POINTS
        for j in range(0, checkpoints.shape[0] - 1, per_block):
            first = int(checkpoints[j, 0])
            last = int(checkpoints[min(j + per_block, checkpoints.shape[0] - 1), 0])
            yield self._rows(spiral, checkpoints[j, 1:].copy(), first, last, path_rows)

    def _rows(self, spiral, state, first, last, path_rows) -> ToolPath:
        phi_block = swept_angles(spiral, state, last - first)
        c, xy = angles_to_points(spiral, phi_block)
        values = np.asarray(path_rows[first:last])
        missing = np.flatnonzero(np.isnan(values).any(axis=1))
        if missing.size:
            raise HaloError(f"{self.work_path}: spiral point {first + missing[0]} was never "
                            "computed; the work store is inconsistent (remove it and rerun)")
        z = values[:, 0]
        phi = (c - spiral.start_angle) * spiral.direction
        return ToolPath(c=c, x=xy[:, 0].copy(), y=xy[:, 1].copy(), z=z,
                        X=spiral.r_out - spiral.feed * phi / 360.0, Z=z - self.tool.radius,
                        cx=values[:, 1].copy(), cy=values[:, 2].copy(), cz=values[:, 3].copy(),
                        tool=self.tool, spiral=spiral)

    def _summary(self, spiral, checkpoints, path_rows, total, stats) -> PathSummary:
        # the median step needs every step: C alone, regenerated block by block (8 B a point)
        counts = np.diff(checkpoints[:, 0]).astype(int)
        c = np.concatenate([
            angles_to_points(spiral, swept_angles(spiral, checkpoints[j, 1:].copy(), count))[0]
            for j, count in enumerate(counts)])
        step = typical_angle_step(c, spiral.angle_step)
        del c
        j = int(np.searchsorted(checkpoints[:, 0], total - 1, side="right") - 1)
        first_block = self._rows(spiral, checkpoints[0, 1:].copy(), 0, 1, path_rows)
        tail = self._rows(spiral, checkpoints[j, 1:].copy(), int(checkpoints[j, 0]), total,
                          path_rows)
        last_row = tail.rows(len(tail) - 1, None)
        return PathSummary(tool=self.tool, spiral=spiral, points=total, angle_step=step,
                           first=first_block, last=last_row, stats=stats)


def generate_toolpath_tiled(store, out, *, tool: Tool = Tool(), spiral: Spiral = Spiral(),
                            neighbors: Optional[int] = None, memory_limit: float = 2e9,
                            scheduler=None, halo: Optional[float] = None, writer=None,
                            options=None, arch: Optional[str] = None,
                            tile_units: Optional[int] = None, interp: str = "high-order",
                            normals: Optional[str] = None,
                            progress: Optional[ProgressCallback] = None) -> PathSummary:
    """Compute the tool path of a tiled cloud store and write it to ``out``.

    Parameters
    ----------
    store : path
        A tiled cloud store (``tpkern ingest --chunked``).
    out : path
        ``.csv`` / ``.zarr`` tool path, or with ``writer`` an NC program.
    memory_limit : float
        Bytes all workers together may use; sets the tile size.
    scheduler : None, "threads", "processes", a Dask address or Client
        See :class:`tpkern.schedulers.Scheduler`.
    halo : float, optional
        Halo in mm for both passes (default: 8 and 12 point spacings, the second added to
        the largest tool-center shift).
    tile_units : int, optional
        Tiles of this many chunks (bins) a side, instead of the size the memory limit picks.
    interp, normals, neighbors
        As for :func:`tpkern.generate_toolpath` (plane-fit or quadratic-fit normals); the
        high-order mode's axis zone is solved in memory from the points around the axis.

    Returns
    -------
    PathSummary
        Its ``stats`` hold points, tiles (and how many a restart skipped), times.
    """
    run = TiledRun(store, out, tool=tool, spiral=spiral, neighbors=neighbors,
                   memory_limit=memory_limit, scheduler=scheduler, halo=halo, arch=arch,
                   tile_units=tile_units, interp=interp, normals=normals, progress=progress)
    return run.run(writer=writer, options=options)
