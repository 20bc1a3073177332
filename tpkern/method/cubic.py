"""Cubic interpolation of the tool-center cloud by local cubic least squares, edge included.

At each spiral point q the tool-center height is the value at q of the cubic polynomial
(10 coefficients) fitted by weighted least squares to the ``CUBIC_NEIGHBOURS`` nearest
tool-center points, in coordinates centred on q and scaled by the farthest neighbour's distance
d_k, with weights exp(-d^2 / d_k^2) (they favour the near side of a one-sided neighbourhood
at the edge: z1 b = 3, 1E6, whole spiral: e_max 10.53 nm against 10.80 unweighted). The
value is a fixed linear combination of the neighbours' heights, sum_i a_i z_i, with
a = W^1/2 Q R^-T e_0 from the QR factors of the design matrix (kernel
:mod:`tpkern.kernels.cubicfit`); the contact points use the same
weights on the surface points. Scipy's Clough-Tocher (and the seed's cubic) lose accuracy
near the convex hull, where their triangles are long and thin; a local fit needs no hull and
stays cubic-accurate up to the cloud's edge (its neighbourhood there is one-sided, which the
least-squares fit tolerates). Error ~ h^4 |f''''| instead of the linear mode's k h^2 / 4.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..errors import BeyondCloudError
from ..kernels import cubicfit
from ..types import Tool
from .linear import weighted_difference, weighted_sum
from .neighbours import CellIndex, build_cell_index, nearest_neighbours, z_order

CUBIC_NEIGHBOURS = 20  # twice the 10 coefficients of a bivariate cubic (16, 24, 32 tried)
WEIGHT_DECAY = 1.0     # weights exp(-WEIGHT_DECAY d^2 / d_k^2); 0, 2 and 4 did worse
CHUNK = 50_000


@dataclass(frozen=True)
class CubicWeights:
    """Neighbour indices and least-squares weights of every query point."""

    index: np.ndarray   # (M, k) int32
    weight: np.ndarray  # (M, k) float64, each row sums to 1
    reach: np.ndarray   # (M,) float64: the farthest neighbour's distance, mm

    def apply(self, values: np.ndarray) -> np.ndarray:
        """Evaluate per-point values (N,) or (N, d) at the query points."""
        return weighted_sum(values, self.index, self.weight)


def cubic_weights(centers: np.ndarray, query_xy: np.ndarray, *,
                  index: Optional[CellIndex] = None, covered: Optional[float] = None,
                  k: int = CUBIC_NEIGHBOURS) -> CubicWeights:
    """Weights of the local cubic fit at every query point (see the module docs).

    ``covered`` (mm, the radius the cloud covers in every direction): a query beyond it must
    lie inside the convex hull of its own k neighbours, else BeyondCloudError (an
    extrapolated fit is not an interpolation). The test is local, so a tile with its halo
    decides as the whole cloud does.
    """
    centers = np.ascontiguousarray(centers, dtype=np.float64)
    query_xy = np.ascontiguousarray(query_xy, dtype=np.float64)
    index = index or build_cell_index(centers)
    m = query_xy.shape[0]
    out_index = np.empty((m, k), dtype=np.int32)
    out_weight = np.empty((m, k))
    out_reach = np.empty(m)
    order = z_order(query_xy)  # neighbouring queries one after another share their cells
    for start in range(0, m, CHUNK):
        rows = order[start:start + CHUNK]
        q = np.ascontiguousarray(query_xy[rows])
        idx, dist = nearest_neighbours(centers, k, query=q, index=index)
        weight = np.empty((len(q), k))
        cubicfit.cubic_fit_weights(centers, q, idx, dist, WEIGHT_DECAY, weight)
        out_index[rows] = idx
        out_weight[rows] = weight
        out_reach[rows] = dist[:, -1]
    if covered is not None:
        _raise_if_extrapolated(centers, query_xy, out_index, covered)
    return CubicWeights(out_index, out_weight, out_reach)


def _raise_if_extrapolated(centers, query_xy, neighbour, covered: float) -> None:
    """BeyondCloudError for queries beyond ``covered`` outside their neighbours' hull.

    A point lies outside the convex hull of a set exactly when the set's directions seen from
    it leave a gap wider than half a turn.
    """
    rho = np.hypot(query_xy[:, 0], query_xy[:, 1])
    beyond = np.flatnonzero(rho > covered * (1 + 1e-12))
    if not beyond.size:
        return
    d = centers[neighbour[beyond], :2] - query_xy[beyond, None, :]
    angle = np.sort(np.arctan2(d[..., 1], d[..., 0]), axis=1)
    gaps = np.diff(np.concatenate([angle, angle[:, :1] + 2 * np.pi], axis=1), axis=1)
    outside = beyond[gaps.max(axis=1) > np.pi * (1 + 1e-9)]
    if outside.size:
        raise BeyondCloudError(
            f"{outside.size} spiral point(s) lie outside the tool-center cloud, the first at "
            f"radius {rho[outside[0]]:.6f} mm; the cloud covers radius {covered:.6f} mm in "
            "every direction")


def fitted_heights(weights: CubicWeights, centers: np.ndarray, points: np.ndarray,
                   xy: np.ndarray, tool: Tool) -> tuple[np.ndarray, np.ndarray]:
    """Tool-center heights (M,) and contact points (M, 3) of the fitted spiral points.

    The contact lies r_T from the center, against the interpolated offset direction (the
    surface points' own positions would be a linear interpolation again).
    """
    # whole rows, and the difference only where the weights read it: a tile's window holds
    # millions of centers for a few thousand spiral points (0.6 s a 6E6-point window)
    z = weights.apply(centers)[:, 2]
    offset = weighted_difference(centers, points, weights.index, weights.weight)
    offset *= tool.radius / np.linalg.norm(offset, axis=1)[:, None]
    return z, np.column_stack([xy, z]) - offset
