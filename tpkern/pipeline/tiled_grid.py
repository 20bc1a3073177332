"""Both passes of a tiled run over a height map whose normals take its node image.

Pass 1 writes no tool centers. Writing 1E8 of them and reading them back had cost more than
computing again the few that pass 2 reads: at a finishing feed and a 1 degree angle step
the spiral's cubic fits read about a tenth of them. Instead pass 1 keeps, for every cell of
SHIFT_CELL x SHIFT_CELL nodes, the box its points' shifts (center - point, in XY) span
(array ``shift_box`` of the work store, whole cells in each store chunk, so tiles never
write the same chunk). Pass 2 then fits only the nodes whose center may lie within a margin
of one of its spiral points (the node plus its cell's box meets a marked cell), and the
cubic fits' search runs over those centers: the same neighbours as over every center, for
each spiral point whose farthest neighbour lies within the margin
(:meth:`tpkern.pipeline.tiled_centers.CentersWindow.covers`).
"""
from __future__ import annotations

import numpy as np

from ..errors import HaloError
from ..method.grid_fits import (
    BLOCK_NEIGHBOURS,
    fold_rule,
    grid_quadratic_fits,
    grid_rough,
    listed_fold_flags,
    window_nodes,
)
from ..method.normals import raise_for_flags
from .schedulers import KERNEL_LOCK
from .work import work_group

SHIFT_CELL = 16   # nodes a side of a shift box's cell (at most 16: kernels.grid.wanted_nodes)
INT_NONE = np.iinfo(np.int32).max


def grid_applies(method, spacing) -> bool:
    """Whether a window of a map at ``spacing`` (dx, dy) takes the node image's fits: the
    quadratic fit of 9 on a square lattice."""
    from ..method.strategy import NormalFit

    dx, dy = (float(s) for s in spacing)
    return (method.normals is NormalFit.quadratic_fit
            and method.neighbours == BLOCK_NEIGHBOURS and abs(dx - dy) <= 1e-12 * dx)


def too_few(job, tile, window) -> None:
    """HaloError where a tile's window holds fewer points than a fit takes."""
    points, k = window.points, job.method.neighbours
    if points.shape[0] < k:
        p = points[window.owned][0]
        raise HaloError(
            f"{job.store}: tile {tile.number}: its window holds {points.shape[0]} point(s), "
            f"fewer than k_n = {k}, around x = {p[0]:.6f}, y = {p[1]:.6f} mm (sparse data); "
            f"rerun with a halo above {job.halo_normals:.4f} mm")


def halo_short(job, tile, count: int, first, need: float) -> HaloError:
    """The error of ``count`` points whose fits reach past the window's open edge, the
    first at ``first``, the farthest by ``need`` mm."""
    return HaloError(
        f"{job.store}: tile {tile.number}: {count} point(s) have neighbours beyond the "
        f"tile's halo of {job.halo_normals:.6f} mm, the first at x = {first[0]:.6f}, "
        f"y = {first[1]:.6f} mm (sparse data or a large dropout); rerun with a halo of "
        f"{job.halo_normals + need + job.spacing:.4f} mm or more")


def shift_cells(cloud) -> tuple[int, int]:
    """Cells a store chunk holds, in rows and columns (the last of each may be partial)."""
    cy, cx = cloud.chunk
    return -(-cy // SHIFT_CELL), -(-cx // SHIFT_CELL)


def sector_edges(sectors: int) -> np.ndarray:
    """The unit vectors of the sectors' edges (sectors + 1, 2): edge k at the polar angle
    -pi + 2 pi k / sectors (:func:`tpkern.kernels.offset.sector_reach`'s sectors)."""
    angle = -np.pi + 2.0 * np.pi * np.arange(sectors + 1) / sectors
    return np.column_stack([np.cos(angle), np.sin(angle)])


def create_shift_boxes(cloud, group) -> None:
    ncy, ncx = shift_cells(cloud)
    group.create_array("shift_box", shape=(cloud.units[0] * ncy, cloud.units[1] * ncx, 4),
                       dtype="float64", chunks=(ncy, ncx, 4), fill_value=np.nan,
                       compressors=None)


def grid_pass1(job, cloud, tile, window, stats: dict, timer) -> None:
    """Pass 1 of one tile from its window's node image: the fold bits of its own block (an
    image, 0 where no point) and its shift boxes written to the work store, and in
    ``stats`` what :func:`tpkern.pipeline.tiled.normals_task` records."""
    from ..kernels import grid

    points = window.points
    r0, _r1, c0, _c1, finite = window.slots
    i0, i1, j0, j1 = cloud.node_range(tile)
    with timer("normals"), KERNEL_LOCK:
        node_of, at = window_nodes(finite)
        fits = grid_quadratic_fits(points, node_of, at, job.spacing)
    with timer("centers"), KERNEL_LOCK:
        centers, kept = job.method.tool_centers(points, fits.normals, job.tool, gridded=True)
        if kept is not None:
            centers[~kept] = np.nan
        fold = listed_fold_flags(points, fits, centers, job.tool)
        if job.method.solves_axis_zone:  # the quadratic fits' residuals: rough points
            fold |= grid_rough(points, fits).astype(np.int32) << 3
        ncy, ncx = shift_cells(cloud)
        boxes = np.empty(((tile.uy1 - tile.uy0) * ncy, (tile.ux1 - tile.ux0) * ncx, 4))
        boxes[..., :2], boxes[..., 2:] = np.inf, -np.inf
        bits = np.zeros((i1 - i0, j1 - j0), dtype=np.int8)
        found = np.array([0.0, np.inf, np.inf, -np.inf, -np.inf, 0.0, -np.inf, 0.0, 0.0])
        first = np.array([INT_NONE, INT_NONE, 0], dtype=np.int32)
        own = np.array([i0 - r0, i1 - r0, j0 - c0, j1 - c0], dtype=np.int32)
        grid.owned_pass(points, fits.normals, centers, node_of, fits.reach, fits.listed_row,
                        fold, np.array(fold_rule(job.tool)), fits.flags, own,
                        np.concatenate([window.open_lo, window.open_hi]),
                        np.array([SHIFT_CELL, *cloud.chunk], dtype=np.int32), bits,
                        stats["reach"], sector_edges(stats["reach"].size), boxes, found,
                        first)
    if first[1] != INT_NONE:  # a fit's flags: the in-memory run's error, for the first kind
        raise_for_flags(points[window.owned], fits.flags[window.owned])
    if first[0] != INT_NONE:
        raise halo_short(job, tile, int(found[7]), points[first[0]], float(found[6]))
    stats["shift"] = float(np.sqrt(found[0]))
    stats["box"] = found[1:5].copy()
    stats["fold"] = float(found[5])
    stats["normal_reach"] = float(found[8])
    stats["fold_counts"] = np.array([np.count_nonzero(bits & (1 << k)) for k in range(4)])
    if stats["fold_counts"].any():
        bi, bj = np.unravel_index(int(np.flatnonzero(bits)[0]), bits.shape)
        stats["fold_at"] = points[node_of[own[0] + bi, own[2] + bj], :2].copy()
    boxes[~np.isfinite(boxes[..., 0])] = np.nan  # a cell without a center
    work = work_group(job)
    with timer("write"):
        work["shift_box"][tile.uy0 * ncy:tile.uy1 * ncy, tile.ux0 * ncx:tile.ux1 * ncx] = boxes
        work["fold_bits"][i0:i1, j0:j1] = bits[..., None]
