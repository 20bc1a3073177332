"""The tool centers a tile's spiral points read in pass 2: its window of centers, and the few
of them near its spiral points.

A tile's window holds millions of tool centers; at a finishing feed and a coarse angle step
its spiral points read a fifth of them or fewer. The cubic fits' neighbour search runs over
the centers within ``margin`` of a batch of spiral points (:meth:`CentersWindow.around`,
kept in the window's order, so ties break as over the whole window). It finds the whole
window's neighbours exactly when every point's farthest neighbour lies closer than the
margin: nothing the search could have chosen was left out. A batch where one does not is
searched over the whole window (:func:`tpkern.pipeline.tiled.heights_task`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from ..method.grid_fits import grid_quadratic_fits, window_nodes
from ..method.neighbours import CellIndex, build_cell_index
from . import prefetch
from .schedulers import KERNEL_LOCK
from .work import work_group

AROUND_SPACINGS = 4.0  # the margin around spiral points, in point spacings (a cubic fit's
                       # 20 nearest reach about 2.5 on a lattice)


@dataclass
class CentersWindow:
    """A tile's tool centers with their halo, and the surface points they belong to."""

    window: object
    centers: np.ndarray
    surface: np.ndarray
    folded: np.ndarray  # which centers' points fold, tear, are rough (pass 1's flags) or,
                        # with a flank scale, whose flank fit straddles a kink
    index: Optional[CellIndex] = None
    margin: float = np.inf  # every center within this of the queries is here (inf: all)

    @property
    def cells(self) -> CellIndex:
        """The centers' cell index, built when first searched."""
        if self.index is None:
            with KERNEL_LOCK:
                self.index = build_cell_index(self.centers)
        return self.index

    def around(self, xy: np.ndarray, margin: float) -> "CentersWindow":
        """The centers within ``margin`` (mm, in x and in y) of any of the points ``xy``,
        and more: those in the cells of side margin / 2 two cells or fewer from a point's
        cell. Itself where they would be most of the window."""
        if not xy.shape[0] or not np.isfinite(margin) or margin <= 0:
            return self
        from scipy.ndimage import binary_dilation

        side = margin / 2
        lo = np.array([xy[:, 0].min(), xy[:, 1].min()]) - 2.5 * side
        hi = np.array([xy[:, 0].max(), xy[:, 1].max()]) + 2.5 * side
        shape = np.ceil((hi - lo) / side).astype(np.int64)[::-1] + 1
        if shape.prod() > 4 * self.centers.shape[0]:
            return self
        marked = np.zeros(tuple(shape), dtype=bool)
        marked[((xy[:, 1] - lo[1]) // side).astype(np.int64),
               ((xy[:, 0] - lo[0]) // side).astype(np.int64)] = True
        marked = binary_dilation(marked, structure=np.ones((5, 5), dtype=bool))
        column = np.floor((self.centers[:, 0] - lo[0]) / side)
        row = np.floor((self.centers[:, 1] - lo[1]) / side)
        inside = (column >= 0) & (column < shape[1]) & (row >= 0) & (row < shape[0])
        keep = np.zeros(self.centers.shape[0], dtype=bool)
        at = np.flatnonzero(inside)
        keep[at] = marked[row[at].astype(np.int64), column[at].astype(np.int64)]
        if np.count_nonzero(keep) > 0.5 * keep.size:
            return self
        return replace(self, centers=np.compress(keep, self.centers, axis=0),
                       surface=np.compress(keep, self.surface, axis=0),
                       folded=np.compress(keep, self.folded), index=None, margin=margin)

    def covers(self, reach: np.ndarray) -> bool:
        """Whether every search that reached ``reach`` saw all it could have chosen (an
        answer that is NaN, beyond the cloud, is the whole window's too)."""
        return bool((~(reach >= self.margin)).all())


def centers_window(cloud, job, tile, halo: float, scale=None, near=None,
                   margin: float = np.inf, *, timer, normal_reach: float = 0.0) -> CentersWindow:
    """A tile's tool centers with a halo of ``halo`` mm, as pass 1 wrote them, or computed
    again from the heights for a height map's fits (``job.grid``): there only those that
    may lie within ``margin`` (mm) of the points ``near`` (XY) where both are given, and
    none of the points within ``normal_reach`` (the farthest any fit reached in pass 1) of
    the window's open edge, where a fit may reach past it: such a point lies farther than
    its shift plus any answer's reach from every spiral point the tile's reach check
    passes, so the whole cloud's answer never reads its center. With ``scale`` (a
    FlankScale) the points whose flank fit straddles a kink count as folded (``timer``: a
    StepTimer, for "read" and "centers")."""
    with timer("read"):
        window = prefetch.window(cloud, tile, halo)
        work = work_group(job)
        folded = cloud.read_points(work, "fold_bits", window)[:, 0] != 0
        if scale is not None:  # as Envelopes in memory: the flanks pass's residuals
            residual = cloud.read_points(work, "flank_residual", window)[:, 0]
            folded |= ~(residual <= scale.threshold)
        if not job.grid:
            centers, surface = cloud.read_centers(work, window), window.points
    rows = None
    selected = job.grid and near is not None and np.isfinite(margin)
    if job.grid:  # the node image's fits: cheaper than writing the centers and reading them
        with timer("centers"):
            with KERNEL_LOCK:
                node_of, at = window_nodes(window.slots[-1])
            r0, r1, c0, c1 = window.slots[:4]
            # the nodes' x and y as the window computes them (HeightMapCloud.window)
            xs = cloud.origin[0] + np.arange(c0, c1) * cloud.spacing[0]
            ys = cloud.origin[1] + np.arange(r0, r1) * cloud.spacing[1]
            wanted = (wanted_nodes(cloud, work, window, node_of, xs, ys, near, margin)
                      if selected else np.ones(window.points.shape[0], dtype=np.int8))
            wanted[_edge_points(window, node_of, xs, ys, normal_reach)] = 0
            rows = np.flatnonzero(wanted)
            with KERNEL_LOCK:
                fits = grid_quadratic_fits(window.points, node_of, at, job.spacing, rows)
                surface = fits.surface
                centers, kept = job.method.tool_centers(surface, fits.normals, job.tool,
                                                        gridded=True)
            if kept is not None:
                centers[~kept] = np.nan
    if rows is not None:
        folded = folded[rows]
    real = np.isfinite(centers[:, 0])  # NaN: no center in its own rake plane, or unproven
    if not real.all():
        centers, surface, folded = centers[real], surface[real], folded[real]
    return CentersWindow(window, centers, surface, folded,
                         margin=margin if selected else np.inf)


def _edge_points(window, node_of: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                 reach: float) -> np.ndarray:
    """The window's points within ``reach`` of an open side (as Window.inside_distance)."""
    room_x = np.minimum(xs - window.open_lo[0], window.open_hi[0] - xs)
    room_y = np.minimum(ys - window.open_lo[1], window.open_hi[1] - ys)
    edge = np.concatenate([node_of[:, room_x <= reach].ravel(),
                           node_of[room_y <= reach, :].ravel()])
    return edge[edge >= 0]


def wanted_nodes(cloud, work, window, node_of, xs: np.ndarray, ys: np.ndarray,
                 near: np.ndarray, margin: float) -> np.ndarray:
    """Which of a window's points (int8) may have their tool center within ``margin`` mm
    (in x and in y) of one of the points ``near``: the point plus its cell's shift box
    (pass 1's ``shift_box``) meets a cell of side ``margin`` / 2 at most two cells from one
    of theirs."""
    from scipy.ndimage import maximum_filter

    from ..kernels import grid
    from .tiled_grid import SHIFT_CELL, shift_cells

    r0, r1, c0, c1 = window.slots[:4]
    (cy, cx), (ncy, ncx) = cloud.chunk, shift_cells(cloud)
    uy, ux = r0 // cy, c0 // cx
    boxes = np.asarray(work["shift_box"][uy * ncy:-(-r1 // cy) * ncy,
                                         ux * ncx:-(-c1 // cx) * ncx])
    side = margin / 2
    lo = np.array([near[:, 0].min(), near[:, 1].min()]) - 2.5 * side
    shape = (np.ceil((np.array([near[:, 1].max(), near[:, 0].max()]) - lo[::-1]) / side)
             .astype(np.int64) + 3)
    marked = np.zeros(tuple(shape), dtype=np.int8)
    marked[((near[:, 1] - lo[1]) // side).astype(np.int64),
           ((near[:, 0] - lo[0]) // side).astype(np.int64)] = 1
    marked = maximum_filter(marked, size=5, mode="constant")
    wanted = np.zeros(window.points.shape[0], dtype=np.int8)
    cells = np.array([SHIFT_CELL, cy, cx, r0 - uy * cy, c0 - ux * cx], dtype=np.int32)
    with KERNEL_LOCK:
        grid.wanted_nodes(node_of, xs, ys, cells, boxes, marked, float(lo[0]),
                          float(lo[1]), float(side), wanted)
    return wanted
