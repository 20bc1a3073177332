"""Host side of the XY cell index and k-nearest-neighbour queries."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import runtime
from ..errors import CloudGeometryError, ToolpathParameterError
from ..kernels import hashgrid

K_MIN, K_MAX = 3, hashgrid.KMAX
# measured fastest for k = 5 on grids (0.5...3 tried); the 3 x 3 block holds ~7
POINTS_PER_CELL = 0.75


@dataclass(frozen=True)
class CellIndex:
    """Counting-sorted uniform XY cells over a point set (see :mod:`tpkern.kernels.hashgrid`)."""

    points: np.ndarray      # (N, 3) float64, the indexed points
    origin_x: float
    origin_y: float
    cell_size: float
    nx: int
    ny: int
    cell_start: np.ndarray  # (nx * ny + 1,) int32
    cell_point: np.ndarray  # (N,) int32, point indices in cell order
    cell_xy: np.ndarray     # (N, 2) float64, their XY in the same order

    def kernel_args(self) -> tuple:
        return (self.cell_xy, self.cell_start, self.cell_point, self.origin_x, self.origin_y,
                self.cell_size, self.nx, self.ny)


def build_cell_index(points: np.ndarray, points_per_cell: float = POINTS_PER_CELL) -> CellIndex:
    """Bin points (N, 3) into XY cells holding about ``points_per_cell`` points on average."""
    runtime.ensure_initialized()
    points = np.ascontiguousarray(points, dtype=np.float64)
    n = points.shape[0]
    if n == 0:
        raise CloudGeometryError("cannot index an empty cloud")
    # column by column: numpy reduces a strided (N, 2) view about 7x slower (a kernel
    # doing it in one pass cost 70-80 ms to load in every process, for 4-20 ms saved)
    lo = np.array([points[:, 0].min(), points[:, 1].min()])
    hi = np.array([points[:, 0].max(), points[:, 1].max()])
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        bad = int((~np.isfinite(points[:, 0]) | ~np.isfinite(points[:, 1])).sum())
        raise CloudGeometryError(f"cannot index {bad} point(s) with a NaN or infinite x or y; "
                                 "drop them first (tpkern.clean_points)")
    extent = hi - lo
    area = float(extent[0] * extent[1])
    if area > 0:
        cell = np.sqrt(area * points_per_cell / n)
    else:  # all points on one line or one spot: fall back to 1-D binning
        cell = max(float(extent.max()) * points_per_cell / n, 1e-12)
    # never more cells than ~4 per point, whatever the shape of the bounding box
    while (int(extent[0] / cell) + 1) * (int(extent[1] / cell) + 1) > 4 * n + 16:
        cell *= 1.5
    return binned(points, float(lo[0]), float(lo[1]), float(cell), int(extent[0] / cell) + 1,
                  int(extent[1] / cell) + 1)


def binned(points: np.ndarray, origin_x: float, origin_y: float, cell: float, nx: int,
           ny: int) -> CellIndex:
    """The counting sort of ``points`` (N, 3) into nx x ny cells of side ``cell`` from
    (origin_x, origin_y) (:mod:`tpkern.kernels.hashgrid`)."""
    n = points.shape[0]
    point_cell, point_rank = np.empty(n, dtype=np.int32), np.empty(n, dtype=np.int32)
    cell_count = np.zeros(nx * ny, dtype=np.int32)
    hashgrid.count_cells(points, origin_x, origin_y, cell, nx, ny, point_cell, point_rank,
                         cell_count)
    cell_start = np.zeros(nx * ny + 1, dtype=np.int32)
    np.cumsum(cell_count, out=cell_start[1:])
    cell_point = np.empty(n, dtype=np.int32)
    cell_xy = np.empty((n, 2), dtype=np.float64)
    hashgrid.scatter_points(points, point_cell, point_rank, cell_start, cell_point, cell_xy)
    return CellIndex(points, origin_x, origin_y, cell, nx, ny, cell_start, cell_point, cell_xy)


LATTICE_SLACK = 1e-10  # spacings: how far off its node a lattice's point may lie (rounding)


def lattice_index(points: np.ndarray) -> CellIndex | None:
    """The cell index of points on one square lattice (a height map's nodes, dropouts
    allowed): a cell a node, centred on it; None where the points are not such a lattice
    (:func:`square_lattice`) or fill under a quarter of its box (a cell a node would waste
    memory). Over it a point's 21 nearest are the points of its 21 stencil cells wherever
    each holds one (the stencil reaches sqrt(5) spacings, the next nodes lie sqrt(8) out),
    which the flank fits read without a search, and every one passes their own check of its
    node (1e-9 spacings)."""
    found = square_lattice(points, SPARSE_INDEX)
    if found is None:
        return None
    h, (low_x, low_y), (nx, ny), _i, _j = found
    return binned(points, low_x - 0.5 * h, low_y - 0.5 * h, h, nx, ny)


MAX_NODES_PER_POINT = 16  # a node image beyond 16 nodes a point (a sparse set) is not built
SPARSE_INDEX = 4  # a cell index of one cell a node: at most 4 cells a point
STEP_SAMPLE = 1 << 20  # consecutive pairs whose steps give the spacing


def lattice_nodes(points: np.ndarray):
    """Where points on one square lattice (:func:`square_lattice`) sit on it: the node
    image (rows j, columns i; the point at each node, -1 where none), each point's (i, j)
    and the spacing; None where they are no such lattice, or two points share a node."""
    from ..kernels import lattice

    found = square_lattice(points, MAX_NODES_PER_POINT)
    if found is None:
        return None
    h, _low, (nx, ny), i, j = found
    image = np.full((ny, nx), -1, dtype=np.int32)
    if lattice.fill_image(i, j, image):
        return None  # two points on one node
    return image, i, j, h


def square_lattice(points: np.ndarray, nodes_per_point: float):
    """Points on one square lattice: its spacing h, the low corner node (x, y), the nodes
    (nx, ny) of its box and each point's node (i, j); None where any point lies more than
    LATTICE_SLACK spacings off a node, or the box holds more than ``nodes_per_point`` nodes
    a point. The spacing is the smallest step between consecutive points in x or y (a height
    map's rows, a shuffled map's many pairs; the first 2^20 pairs) made exact as the span
    over its whole number of steps, so any subset of a lattice (a tile's window, a map with
    dropouts, any order) is found as one: a point's block is read the same in memory and in
    tiles. Two passes in Taichi kernels (:mod:`tpkern.kernels.lattice`)."""
    from ..kernels import lattice

    runtime.ensure_initialized()
    points = np.ascontiguousarray(points, dtype=np.float64)
    n = points.shape[0]
    if n < 9:
        return None
    head = points[:STEP_SAMPLE + 1]
    steps = np.concatenate([np.abs(np.diff(head[:, 0])), np.abs(np.diff(head[:, 1]))])
    low = [float(points[:, c].min()) for c in (0, 1)]
    spans = [float(points[:, c].max()) - low[c] for c in (0, 1)]
    span = max(spans)
    steps = steps[steps > 1e-9 * span]
    if not steps.size or not np.isfinite(span):
        return None
    # the span over its whole number of steps: a step taken from two coordinates carries
    # their rounding (1e-13), which 2000 steps would carry past the slack
    h = span / round(span / float(steps.min()))
    offsets = (head[:, :2] - points[0, :2]) / h
    if not np.abs(offsets - np.rint(offsets)).max() <= LATTICE_SLACK:
        return None  # the sample is off the lattice already: no pass over every point
    nx, ny = (round(s / h) + 1 for s in spans)
    if nx * ny > nodes_per_point * n + 1024:
        return None
    i, j = np.empty(n, dtype=np.int32), np.empty(n, dtype=np.int32)
    if lattice.assign_nodes(points, low[0], low[1], 1.0 / h, LATTICE_SLACK, i, j):
        return None
    return h, (low[0], low[1]), (nx, ny), i, j


def typical_spacing(points: np.ndarray) -> float:
    """Mean point spacing of a cloud, mm: sqrt(bounding-box area / N)."""
    area = float(np.ptp(points[:, 0]) * np.ptp(points[:, 1]))
    return float(np.sqrt(max(area, 1e-300) / points.shape[0]))


def own_index(points: np.ndarray, index: CellIndex | None = None) -> CellIndex:
    """``index`` (built if None) as the cell index of ``points`` themselves: the kernels that
    walk a cloud's points in its cell order (so that each query finds its cells cached,
    whatever order the file gave) visit every point once only through their own index."""
    if index is None:
        return build_cell_index(points)
    if index.cell_point.shape[0] != points.shape[0]:
        raise ValueError(f"the cell index holds {index.cell_point.shape[0]} points, the cloud "
                         f"{points.shape[0]}: pass the index of these points")
    return index


Z_ORDER_BITS = 16  # per axis: 65536 steps across the box, far finer than any search


def z_order(xy: np.ndarray) -> np.ndarray:
    """A permutation of the rows of ``xy`` (M, 2+) along a Z-order (Morton) curve over their
    bounding box, ties in their own order. Queries taken in it come near one another, so
    each reads the cells, points and fits its predecessor left in the cache; spiral order
    puts a query's neighbours one turn apart. A kernel whose queries are independent gives
    the same results in any order."""
    m = xy.shape[0]
    if m < 2:
        return np.arange(m)
    x, y = np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1])
    lo_x, lo_y = np.nanmin(x), np.nanmin(y)
    span = max(np.nanmax(x) - lo_x, np.nanmax(y) - lo_y, 1e-300)
    steps = (1 << Z_ORDER_BITS) - 1
    code = np.zeros(m, dtype=np.uint64)
    for shift, v in ((0, x - lo_x), (1, y - lo_y)):
        cell = np.nan_to_num(np.clip(v * (steps / span), 0, steps)).astype(np.uint64)
        for bit, mask in ((8, 0x00FF00FF), (4, 0x0F0F0F0F), (2, 0x33333333),
                          (1, 0x55555555)):  # spread the 16 bits to every other one
            cell = (cell | (cell << np.uint64(bit))) & np.uint64(mask)
        code |= cell << np.uint64(shift)
    return np.argsort(code, kind="stable")


def check_k(k: int, n_points: int) -> None:
    if not K_MIN <= k <= K_MAX:
        raise ToolpathParameterError(f"neighbours k_n must lie in {K_MIN}...{K_MAX}, got {k}")
    if n_points < k:
        raise CloudGeometryError(
            f"the cloud has {n_points} valid points, fewer than k_n = {k} neighbours")


def nearest_neighbours(points: np.ndarray, k: int, query: np.ndarray | None = None,
                       index: CellIndex | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The k nearest points in XY of every query point (default: the points themselves).

    Parameters
    ----------
    points : ndarray (N, 3)
        Indexed points, mm.
    k : int
        Neighbours per query, 3...32; a query point of the cloud is its own first neighbour.
    query : ndarray (M, 2 or 3), optional
        Query positions, mm (only x, y are used).
    index : CellIndex, optional
        A prebuilt index of ``points``.

    Returns
    -------
    index : ndarray (M, k) int32
        Neighbour indices sorted by (distance, index).
    distance : ndarray (M, k) float64
        XY distances, mm.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    check_k(k, points.shape[0])
    index = index or build_cell_index(points)
    query = points if query is None else np.ascontiguousarray(query, dtype=np.float64)
    if query.shape[1] == 2:
        query = np.column_stack([query, np.zeros(len(query))])
    out_index = np.empty((query.shape[0], k), dtype=np.int32)
    out_d2 = np.empty((query.shape[0], k), dtype=np.float64)
    hashgrid.query_knn(query, k, *index.kernel_args(), out_index, out_d2)
    return out_index, np.sqrt(out_d2)
