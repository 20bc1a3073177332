"""Quadratic-fit normals and fold flags of a height map's window, from its node image.

The lattice path of :func:`tpkern.method.normals.quadratic_fit_normals` finds a square
lattice's nodes from its points, then indexes and searches the whole cloud for the few points
its stencil cannot take. A window of a gridded store knows its nodes already (its finite
mask), so here the stencil runs over the node image (:mod:`tpkern.kernels.grid`) and the
general fit only over the points within a few nodes of those it leaves: beside a dropout, at
the aperture's or the window's edge. The general fit finds the whole window's neighbours
there exactly when its farthest lies closer than the nodes gathered around it; a point whose
does not is fitted again over a wider block, up to the whole window. The points keep the
window's order, so ties break as over the whole cloud: the same bits as the lattice path.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .. import runtime
from ..kernels import covariance
from ..kernels.hashgrid import INDEX_NONE
from .folds import FOLD_NEIGHBOURS, SHARP_CONCAVE, SHARP_CONVEX, TEAR_RATIO
from .neighbours import build_cell_index

BLOCK_NEIGHBOURS = 9  # the fit of a node and its 8 neighbours (normals.QUADRATIC_NEIGHBOURS)

GATHER_NODES = 3  # nodes gathered on each side of a point the stencil leaves, at first


@dataclass
class GridFits:
    """What the normals' fits of a window's points give, row s for the s-th point fitted
    (every point of the window in its order, or the rows asked for)."""

    normals: np.ndarray     # (N, 3) unit normals
    reach: np.ndarray       # (N,) the farthest of each fit's 9 neighbours, mm
    residual: np.ndarray    # (N,) each fit's RMS residual, mm
    flags: np.ndarray       # (N,) int32 covariance.FLAG_* (duplicate XY, no finite fit)
    node_of: np.ndarray     # (ny, nx) int32, the point at each node, -1 where none
    listed_row: np.ndarray  # (N,) int32, the row of ``listed`` of a general fit, -1: stencil
    listed: np.ndarray      # (M, FOLD_NEIGHBOURS) int32, the general fits' nearest, in order
    surface: Optional[np.ndarray] = None  # (N, 3) the points fitted, where rows were asked


def window_nodes(finite: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The node image and each point's flat node of a window whose points are the finite
    nodes ``finite`` (ny, nx), row-major (a kernel: NumPy's passes over the image had
    cost 20 ms a 4E6-node window)."""
    from ..kernels import grid

    runtime.ensure_initialized()
    finite = np.ascontiguousarray(finite)
    counts = np.count_nonzero(finite, axis=1)
    row_start = np.zeros(finite.shape[0], dtype=np.int64)
    np.cumsum(counts[:-1], out=row_start[1:])
    node_of = np.empty(finite.shape, dtype=np.int32)
    at = np.empty(int(counts.sum()), dtype=np.int64)
    if finite.size:
        grid.node_image(finite.view(np.uint8), row_start, node_of, at)
    return node_of, at


def grid_quadratic_fits(points: np.ndarray, node_of: np.ndarray, at: np.ndarray,
                        spacing: float, rows: Optional[np.ndarray] = None,
                        neighbour_index: Optional[np.ndarray] = None) -> GridFits:
    """The fits of ``points`` on a square lattice of step ``spacing`` (mm), in any order:
    ``node_of`` (ny, nx) the point at each node (-1: none), ``at`` (N,) each point's flat
    node (row * nx + column); of the points ``rows`` (sorted, int64) only where given, row
    s of each result for point rows[s] (and ``surface`` those points), of every point
    else. ``neighbour_index`` (N, m), m <= 9, if given (every point), receives each point's
    m nearest in the search's order (distance, then index)."""
    from ..kernels import grid

    runtime.ensure_initialized()
    n = points.shape[0] if rows is None else rows.shape[0]
    normals, reach, residual = np.empty((n, 3)), np.empty(n), np.empty(n)
    stencil = np.empty(n, dtype=np.int32)
    kept = np.empty((1, 0), dtype=np.int32) if neighbour_index is None else neighbour_index
    every = rows is None
    written = np.empty((0 if every else n, 3))  # the points asked for, where rows are
    asked = np.arange(n, dtype=np.int64) if every else rows
    grid.grid_quadratic_normals(points, node_of, np.ascontiguousarray(at, dtype=np.int64),
                                asked, reach, residual, stencil, normals, written, kept)
    surface = None if every else written
    flags = np.zeros(n, dtype=np.int32)
    listed_row = np.full(n, -1, dtype=np.int32)
    left = np.flatnonzero(stencil == 0)
    listed = np.empty((left.size, FOLD_NEIGHBOURS), dtype=np.int32)
    listed_row[left] = np.arange(left.size, dtype=np.int32)
    fits = GridFits(normals, reach, residual, flags, node_of, listed_row, listed, surface)
    _general_fits(fits, points, at, left, left if rows is None else rows[left], spacing)
    if kept.shape[1] and left.size:  # the general fits' lists, nearest first
        kept[left] = listed[:, :kept.shape[1]]
    bad = ~np.isfinite(normals[:, 2])
    if bad.any():
        flags[bad] |= covariance.FLAG_COLLINEAR
    return fits


def _general_fits(fits: GridFits, points, at: np.ndarray, left: np.ndarray,
                  of: np.ndarray, spacing: float) -> None:
    """The general fit of the points ``of`` (into rows ``left`` of ``fits``), each over the
    points of the (2g + 1)^2 nodes around it, g doubling until its farthest neighbour lies
    inside them."""
    from ..kernels import grid

    shape = fits.node_of.shape
    gather = GATHER_NODES
    while left.size:
        whole = 2 * gather + 1 >= 2 * max(shape)
        if whole:
            near = np.arange(points.shape[0])
        else:
            marked = np.zeros(shape, dtype=np.int8)
            grid.mark_blocks(np.ascontiguousarray(at[of], dtype=np.int64), gather, marked)
            near = fits.node_of[marked > 0]
            near = np.sort(near[near >= 0])  # the points' own order: ties break as theirs
        subset = np.ascontiguousarray(points[near])
        index = build_cell_index(subset)
        query = np.searchsorted(near, of).astype(np.int32)
        m = left.size
        normal, reach, residual = np.empty((m, 3)), np.empty(m), np.empty(m)
        twin = np.zeros(subset.shape[0], dtype=np.int32)
        nearest = np.full((subset.shape[0], FOLD_NEIGHBOURS), INDEX_NONE, dtype=np.int32)
        grid.quadratic_slopes_at(subset, BLOCK_NEIGHBOURS, *index.kernel_args(), query,
                                 normal, reach, residual, twin, nearest)
        # exact where all 9 were found and the farthest lies inside the gathered nodes'
        # square (an isolated point's block may hold fewer than 9)
        found = nearest[query]
        done = np.ones(m, dtype=bool) if whole else (
            (reach < gather * spacing * (1 - 1e-9)) & (found != INDEX_NONE).all(axis=1))
        rows, found = left[done], found[done]
        fits.normals[rows] = normal[done]
        fits.reach[rows] = reach[done]
        fits.residual[rows] = residual[done]
        fits.flags[rows] |= np.where(twin[query[done]] > 0, covariance.FLAG_DUPLICATE,
                                     0).astype(np.int32)
        fits.listed[fits.listed_row[rows]] = np.where(found == INDEX_NONE, INDEX_NONE,
                                                      near[np.minimum(found, near.size - 1)])
        left, of = left[~done], of[~done]
        gather *= 2


def fold_rule(tool) -> tuple[float, ...]:
    """The folds' thresholds for ``tool`` (:func:`tpkern.kernels.folds.fold_flag`'s)."""
    return (float(tool.radius), float(np.sin(np.radians(tool.rake_angle))), TEAR_RATIO,
            SHARP_CONCAVE / tool.radius, SHARP_CONVEX / tool.radius)


def listed_fold_flags(points: np.ndarray, fits: GridFits, centers: np.ndarray,
                      tool) -> np.ndarray:
    """The folds' flags (:func:`tpkern.kernels.folds.fold_flag`: bit 0 crossed, 1 torn,
    2 sharp) of the points the general fit took, against the neighbours it listed; 0 for
    the rest (a stencil point's block is tested where its records are kept:
    :func:`tpkern.kernels.grid.owned_pass`)."""
    from ..kernels import grid

    flags = np.zeros(points.shape[0], dtype=np.int32)
    if fits.listed.shape[0]:  # listed in the points' order: row s is the s-th such point
        rows = np.flatnonzero(fits.listed_row >= 0).astype(np.int32)
        grid.fold_flags_rows(points, fits.normals, np.ascontiguousarray(centers), rows,
                             fits.listed, *fold_rule(tool), flags)
    return flags


def grid_rough(points: np.ndarray, fits: GridFits, index=None) -> np.ndarray:
    """:func:`tpkern.method.folds.rough_points` (its cell index built only where a fit's
    residual passes the floor: a smooth map's do not)."""
    from .folds import ROUGH_FLOOR_MM, rough_points

    if not (fits.residual > ROUGH_FLOOR_MM).any():
        return np.zeros(points.shape[0], dtype=bool)
    return rough_points(points, fits.residual, index or build_cell_index(points))
