"""Z of the spiral points from the scattered tool-center cloud (method step 6)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .. import runtime
from ..errors import BeyondCloudError
from ..kernels import interpolate, offset
from ..progress import ProgressCallback, chunks
from .neighbours import CellIndex, build_cell_index, typical_spacing

INTERPOLATIONS = ("linear", "cubic", "high-order")
CANDIDATES = 10       # tool-center points searched per query for its Delaunay triangle
CANDIDATES_RETRY = 32  # second try for the few queries the first could not settle
LOCAL_PATCH_QUERIES_MAX = 20_000  # unproven queries settled by local Delaunay patches


@dataclass(frozen=True)
class LinearWeights:
    """Triangles and barycentric weights of the query points in the tool-center cloud."""

    triangle: np.ndarray  # (M, 3) int32 vertex indices
    weight: np.ndarray    # (M, 3) float64 barycentric weights
    status: np.ndarray    # (M,) int32, see tpkern.kernels.interpolate
    reach: np.ndarray     # (M,) float64: the answer depends on no point farther than this, mm

    def apply(self, values: np.ndarray) -> np.ndarray:
        """Interpolate per-vertex values (N,) or (N, d) at the query points."""
        return weighted_sum(values, self.triangle, self.weight)


def weighted_sum(values: np.ndarray, index: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """sum_k weight[m, k] values[index[m, k]] for per-point values (N,) or (N, d).

    A kernel (:func:`tpkern.kernels.interpolate.weighted_sum`): NumPy's gather and einsum
    built an (M, K, d) temporary slice by slice and took 0.36 s of a 1E6-point path
    (cProfile), the kernel 0.06-0.07 s."""
    runtime.ensure_initialized()
    table = np.ascontiguousarray(values, dtype=np.float64)
    table = table.reshape(table.shape[0], -1)
    out = np.empty((index.shape[0], table.shape[1]))
    if out.size:
        interpolate.weighted_sum(table, np.ascontiguousarray(index, dtype=np.int32),
                                 np.ascontiguousarray(weight, dtype=np.float64), out)
    return out.reshape(index.shape[:1] + values.shape[1:])


def weighted_difference(a: np.ndarray, b: np.ndarray, index: np.ndarray,
                        weight: np.ndarray) -> np.ndarray:
    """weighted_sum(a - b, index, weight) for (N, d) arrays, the difference taken only on
    the rows read (:func:`tpkern.kernels.interpolate.weighted_difference`), to the bit."""
    runtime.ensure_initialized()
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    out = np.empty((index.shape[0], a.shape[1]))
    if out.size:
        interpolate.weighted_difference(a, b, np.ascontiguousarray(index, dtype=np.int32),
                                        np.ascontiguousarray(weight, dtype=np.float64), out)
    return out


def linear_weights(centers: np.ndarray, query_xy: np.ndarray, *,
                   index: Optional[CellIndex] = None,
                   progress: Optional[ProgressCallback] = None,
                   outside: str = "raise",
                   patch_spacing: Optional[float] = None) -> LinearWeights:
    """Locate every query point in the Delaunay triangulation of the points ``centers`` (XY).

    ``outside="nan"`` gives queries outside the cloud NaN weights (their values come out NaN)
    instead of raising. ``patch_spacing`` (mm) sizes the rare local Delaunay patches; a tile
    of a larger cloud passes the whole cloud's spacing so that its patches are the same.

    Raises
    ------
    BeyondCloudError
        A query point lies outside the cloud (``outside="raise"``).
    """
    centers = np.ascontiguousarray(centers, dtype=np.float64)
    query_xy = np.ascontiguousarray(query_xy, dtype=np.float64)
    index = index or build_cell_index(centers)
    m = query_xy.shape[0]
    triangle = np.empty((m, 3), dtype=np.int32)
    weight = np.empty((m, 3), dtype=np.float64)
    status = np.empty(m, dtype=np.int32)
    reach = np.empty(m, dtype=np.float64)
    k = min(CANDIDATES, centers.shape[0])
    for first, last in chunks(m, progress, "interpolation"):
        interpolate.locate_triangles(query_xy[first:last], k, centers, *index.kernel_args(),
                                     triangle[first:last], weight[first:last],
                                     status[first:last], reach[first:last])
    unsettled = np.flatnonzero(status != interpolate.STATUS_DELAUNAY)
    if unsettled.size:
        k = min(CANDIDATES_RETRY, centers.shape[0])
        sub_t = np.empty((unsettled.size, 3), dtype=np.int32)
        sub_w = np.empty((unsettled.size, 3), dtype=np.float64)
        sub_s = np.empty(unsettled.size, dtype=np.int32)
        sub_r = np.empty(unsettled.size, dtype=np.float64)
        interpolate.locate_triangles(np.ascontiguousarray(query_xy[unsettled]), k, centers,
                                     *index.kernel_args(), sub_t, sub_w, sub_s, sub_r)
        triangle[unsettled], weight[unsettled], status[unsettled] = sub_t, sub_w, sub_s
        reach[unsettled] = sub_r
    unsettled = np.flatnonzero(status != interpolate.STATUS_DELAUNAY)
    lost = np.flatnonzero(status == interpolate.STATUS_OUTSIDE)
    if 0 < unsettled.size <= LOCAL_PATCH_QUERIES_MAX:
        lost = _settle_in_local_delaunay(centers, query_xy, unsettled, triangle, weight, status,
                                         reach, patch_spacing)
    if lost.size and outside == "nan":
        triangle[lost] = 0
        weight[lost] = np.nan
    elif lost.size:
        raise_beyond_cloud(query_xy[lost], covered_radius(centers))
    return LinearWeights(triangle, weight, status, reach)


def raise_beyond_cloud(lost_xy: np.ndarray, covered: float, where: str = "") -> None:
    """The error for spiral points outside the tool-center cloud (``where``: " of tile N")."""
    rho = np.hypot(lost_xy[:, 0], lost_xy[:, 1])
    raise BeyondCloudError(
        f"{len(lost_xy)} spiral point(s){where} lie outside the tool-center cloud, the first at "
        f"radius {rho[0]:.6f} mm (largest {rho.max():.6f} mm); the cloud covers radius "
        f"{covered:.6f} mm")


def covered_radius(centers: np.ndarray, points_for_sectors: Optional[int] = None) -> float:
    """Largest radius such that the disc of that radius is covered in every direction.

    The points are binned in angular sectors around the spindle axis (about sqrt(N) / 2 of
    them, at most 720, so that every sector of a filled disc holds points); the smallest of
    the sectors' largest radii, less the sagitta of two sectors' chord, is a safe estimate for
    a filled disc or square. ``points_for_sectors``: the cloud's size where some centers are
    left out (the sectors follow the cloud, as tiles count them).
    """
    runtime.ensure_initialized()
    outer = np.zeros(sector_count(points_for_sectors or centers.shape[0]))
    offset.sector_reach(np.ascontiguousarray(centers, dtype=np.float64), outer)
    return radius_from_sectors(outer)


def check_r_out(r_out, covered: float, sectors: int) -> None:
    """Refuse a given r_out beyond the tool-center cloud before anything is interpolated.

    ``covered`` is :func:`covered_radius`; its sector that reaches least reaches
    covered / cos(4 pi / sectors): a spiral whose first turn starts beyond that leaves the
    cloud in that sector, and would be refused only after every spiral point was fitted.
    """
    if r_out is None:
        return
    reach = covered / np.cos(4 * np.pi / sectors)
    if r_out > reach * (1 + 1e-9):
        raise BeyondCloudError(
            f"r_out = {r_out} mm lies beyond the tool-center cloud, which covers radius "
            f"{covered:.6f} mm in every direction (its shortest sector ends at {reach:.6f} "
            f"mm); give an r_out of {covered:.4f} or less, or leave it out to take the covered "
            "radius")


def sector_count(n_points: int) -> int:
    """Angular sectors of :func:`covered_radius` for a cloud of ``n_points``."""
    return int(np.clip(np.sqrt(n_points) / 2, 8, 720))


def radius_from_sectors(outer: np.ndarray) -> float:
    """The covered radius from every sector's largest radius (tiles combine by maximum)."""
    return max(float(outer.min() * np.cos(4 * np.pi / outer.shape[0])), 0.0)


def _settle_in_local_delaunay(centers, query_xy, queries, triangle, weight, status, reach,
                              spacing=None):
    """Settle the queries the candidate search left unproven, with local Delaunay patches.

    Two cases reach here: a thin sliver whose far vertex is not among the 32 nearest points,
    and folds of the tool-center map (over a surface sloped at the spindle axis the offset
    carries points across the axis and leaves a thin, unevenly filled region). Such queries are
    few, so the tool-center points around each group of them (bins of 64 spacings, widened by
    20 spacings) are triangulated with scipy's Delaunay, as a global triangulation would be.
    Returns the queries that lie outside every patch.
    """
    from scipy.spatial import Delaunay

    if spacing is None:
        spacing = typical_spacing(centers)
    bin_size, margin = 64.0 * spacing, 20.0 * spacing
    keys = np.floor(query_xy[queries] / bin_size).astype(np.int64)
    outside = []
    for key in np.unique(keys, axis=0):
        group = queries[(keys == key).all(axis=1)]
        lo = key * bin_size - margin
        hi = (key + 1) * bin_size + margin
        near = np.flatnonzero((centers[:, 0] > lo[0]) & (centers[:, 0] < hi[0])
                              & (centers[:, 1] > lo[1]) & (centers[:, 1] < hi[1]))
        if near.size < 3:
            outside.append(group)
            continue
        patch = Delaunay(centers[near, :2])
        simplex = patch.find_simplex(query_xy[group])
        inside = simplex >= 0
        rows = group[inside]
        transform = patch.transform[simplex[inside]]
        bary = np.einsum("mij,mj->mi", transform[:, :2], query_xy[rows] - transform[:, 2])
        weight[rows] = np.column_stack([bary, 1.0 - bary.sum(axis=1)])
        triangle[rows] = near[patch.simplices[simplex[inside]]]
        status[rows] = interpolate.STATUS_CONTAINING
        reach[rows] = _patch_reach(centers[triangle[rows], :2], query_xy[rows], lo, hi)
        outside.append(group[~inside])
    return np.concatenate(outside) if outside else queries[:0]


def _patch_reach(vertices: np.ndarray, query: np.ndarray, lo: np.ndarray,
                 hi: np.ndarray) -> np.ndarray:
    """How far the answer of a patch query depends on points: the triangle is Delaunay when
    its circumcircle is empty, so the circle's far side, if the circle lies in the patch box;
    else the box's farthest corner."""
    a, b, c = vertices[:, 0], vertices[:, 1], vertices[:, 2]
    ab, ac = b - a, c - a
    d = 2.0 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (ac[:, 1] * (ab ** 2).sum(1) - ab[:, 1] * (ac ** 2).sum(1)) / d
        uy = (ab[:, 0] * (ac ** 2).sum(1) - ac[:, 0] * (ab ** 2).sum(1)) / d
    center = a + np.column_stack([ux, uy])
    radius = np.hypot(ux, uy)
    reach = np.hypot(*(query - center).T) + radius
    inside = ((center - radius[:, None] > lo) & (center + radius[:, None] < hi)).all(axis=1)
    corner = np.maximum(np.abs(query - lo), np.abs(query - hi))
    return np.where(inside & np.isfinite(reach), reach, np.hypot(corner[:, 0], corner[:, 1]))
