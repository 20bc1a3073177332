"""Clouds that are lattices: every point a node o + i a + j b of one regular grid (an
interferometer's map, an X3P file, x y z rows of either, turned or not), found from the
points alone, and interpolated on the grid itself.

A regular lattice is degenerate for Delaunay: the four corners of every cell are
co-circular, so a triangle search proves few triangles and falls to local triangulations
nearly everywhere (a 1.25E5-point measurement took minutes a registration). On the lattice a
query's cell is known by index: bilinear interpolation in the cell (the symmetric choice of
the two diagonals' linear interpolants, equal to either along the cell's edges) costs a few
operations a point.

:func:`detect_lattice` recognises a lattice within ``LATTICE_TOLERANCE_MM`` of every node
(a coordinate written with 6 decimals is within 5e-7 mm of its node); anything else is not
one, and keeps the general Delaunay path. :func:`interpolation_weights` interpolates a cloud
at query points: on its lattice where it is one (queries whose cell lacks a node, next to a
dropout or the edge, go to the general path), else the general linear interpolation.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

LATTICE_TOLERANCE_MM = 1e-6   # every point within this of its node
MIN_NODES = 16
SAMPLE = 4096                 # points whose neighbours give the lattice's directions


@dataclass(frozen=True)
class Lattice:
    """Nodes ``origin + i a + j b``; ``i``, ``j`` the points' indices from 0, ``shape``
    (rows j, columns i)."""

    origin: np.ndarray
    a: np.ndarray
    b: np.ndarray
    i: np.ndarray
    j: np.ndarray
    shape: tuple
    deviation_mm: float  # the largest distance of a point from its node

    @property
    def spacing(self) -> tuple:
        return float(np.hypot(*self.a)), float(np.hypot(*self.b))

    @property
    def angle_deg(self) -> float:
        """How far the lattice's rows are turned against +x, degrees in (-45, 45]."""
        angle = float(np.degrees(np.arctan2(self.a[1], self.a[0])))
        return -((-angle + 45.0) % 90.0 - 45.0)

    def image(self, values: np.ndarray) -> np.ndarray:
        """Per-point values on the grid (rows j, columns i), NaN at nodes with no point."""
        out = np.full(self.shape, np.nan)
        out[self.j, self.i] = values
        return out

    def point_index(self) -> np.ndarray:
        """The point at every node (rows j, columns i), -1 where there is none."""
        out = np.full(self.shape, -1, dtype=np.int64)
        out[self.j, self.i] = np.arange(self.i.shape[0])
        return out

    def fractional(self, xy: np.ndarray) -> tuple:
        """(u, v): ``xy`` = origin + u a + v b."""
        basis = np.column_stack([self.a, self.b])
        uv = np.linalg.solve(basis, (np.asarray(xy, float) - self.origin).T)
        return uv[0], uv[1]

    def describe(self) -> str:
        ha, hb = self.spacing
        step = f"{ha * 1e3:.6g} um" if abs(ha - hb) <= 1e-9 * ha else \
            f"{ha * 1e3:.6g} x {hb * 1e3:.6g} um"
        return (f"a lattice of {step}, {self.shape[1]} x {self.shape[0]} nodes, turned "
                f"{self.angle_deg:.4g} deg (every point within {self.deviation_mm * 1e6:.2g} "
                "nm of its node)")


def detect_lattice(xy: np.ndarray,
                   tolerance: float = LATTICE_TOLERANCE_MM) -> Optional[Lattice]:
    """The lattice the points lie on, or None where they lie on none (see the module)."""
    from scipy.spatial import cKDTree

    xy = np.asarray(xy, dtype=np.float64)
    n = xy.shape[0]
    if n < MIN_NODES or xy.ndim != 2 or not np.isfinite(xy).all():
        return None
    sample = xy[np.linspace(0, n - 1, min(n, SAMPLE)).astype(np.int64)]
    distance, neighbour = cKDTree(xy).query(sample, k=min(9, n))
    nearest = float(np.median(distance[:, 1]))
    if not nearest > 0:
        return None
    vectors = (xy[neighbour[:, 1:]] - sample[:, None, :]).reshape(-1, 2)
    length = np.hypot(vectors[:, 0], vectors[:, 1])
    # the first direction: the nearest neighbours' angle modulo 90 deg (4 theta folds a
    # square's four directions into one, and a rectangle's two)
    close = np.abs(distance[:, 1:].ravel() - nearest) <= 0.01 * nearest
    angle = np.arctan2(vectors[close, 1], vectors[close, 0])
    theta = 0.25 * np.angle(np.mean(np.exp(4j * angle)))
    a = nearest * np.array([np.cos(theta), np.sin(theta)])
    # the second: the shortest neighbour vector off the first direction
    along = np.abs(vectors @ a) / (length * nearest + 1e-300)
    off = (along < 0.9) & (length > 0.5 * nearest)
    if not off.any():
        return None
    hb = float(np.median(np.sort(length[off])[:max(1, off.sum() // 4)]))
    b = hb * np.array([-np.sin(theta), np.cos(theta)])
    lattice = _fit(xy, a, b, xy[0])
    if lattice is None:
        return None
    lattice = _fit(xy, lattice.a, lattice.b, lattice.origin)  # refined on every point
    if lattice is None or lattice.deviation_mm > tolerance:
        return None
    return lattice


def _fit(xy: np.ndarray, a: np.ndarray, b: np.ndarray, origin: np.ndarray) -> Optional[Lattice]:
    """Indices of every point on the lattice (a, b, origin), then origin, a and b by least
    squares from them; None where two points share a node or one is far from any."""
    basis = np.column_stack([a, b])
    uv = np.linalg.solve(basis, (xy - origin).T).T
    index = np.rint(uv)
    if np.abs(uv - index).max() > 0.25:
        return None
    design = np.column_stack([np.ones(len(xy)), index])
    solution, *_ = np.linalg.lstsq(design, xy, rcond=None)
    origin, a, b = solution[0], solution[1], solution[2]
    deviation = float(np.hypot(*(design @ solution - xy).T).max())
    i = index[:, 0].astype(np.int64)
    j = index[:, 1].astype(np.int64)
    i0, j0 = int(i.min()), int(j.min())
    shape = (int(j.max()) - j0 + 1, int(i.max()) - i0 + 1)
    if shape[0] * shape[1] > 64 * len(xy):  # a sparse scatter, not a lattice
        return None
    i, j = i - i0, j - j0
    flat = j * shape[1] + i
    if np.unique(flat).size != flat.size:
        return None
    origin = origin + i0 * a + j0 * b
    return Lattice(origin, a, b, i, j, shape, deviation)


@dataclass(frozen=True)
class GridWeights:
    """Nodes and weights of query points (M, 4): a lattice cell's four corners, or three of
    them (the fourth weight 0), or a Delaunay triangle's three; NaN weights outside."""

    index: np.ndarray
    weight: np.ndarray

    def apply(self, values: np.ndarray) -> np.ndarray:
        from .linear import weighted_sum

        return weighted_sum(values, self.index, self.weight)


def interpolation_weights(points: np.ndarray, query_xy: np.ndarray,
                          lattice: Optional[Lattice] = None) -> GridWeights:
    """Linear interpolation of the cloud ``points`` (N, 2+) at ``query_xy``; NaN outside.

    Where the cloud is a lattice (``lattice``, or detected here): bilinear in a cell whose
    four nodes are there, linear in the triangle of the three a cell keeps beside a missing
    node (a dropout, the aperture's stepped edge); the rest of such a cell, and any cell
    with fewer nodes, is outside the measurement (a hull's straight edges across the steps
    of a lattice's rim sag by the surface's curvature). Else the Delaunay triangles of the
    points (:func:`tpkern.method.linear.linear_weights`), as before."""
    from .linear import linear_weights

    xy = np.ascontiguousarray(points[:, :2], dtype=np.float64)
    query_xy = np.ascontiguousarray(query_xy, dtype=np.float64)
    if lattice is None:
        lattice = detect_lattice(xy)
    if lattice is None:
        general = linear_weights(xy, query_xy, outside="nan")
        index = np.zeros((query_xy.shape[0], 4), dtype=np.int32)
        weight = np.zeros((query_xy.shape[0], 4))
        index[:, :3], weight[:, :3] = general.triangle, general.weight
        weight[~np.isfinite(general.weight).all(axis=1)] = np.nan
        return GridWeights(index, weight)
    return _lattice_weights(lattice, query_xy)


def _lattice_weights(lattice: Lattice, query_xy: np.ndarray) -> GridWeights:
    """Bilinear in full cells, linear in a cell's three-node half (see above)."""
    nodes = lattice.point_index()
    u, v = lattice.fractional(query_xy)
    rows, cols = lattice.shape
    # a query on the last row or column sits in the cell before it
    i0 = np.minimum(np.floor(u).astype(np.int64), cols - 2)
    j0 = np.minimum(np.floor(v).astype(np.int64), rows - 2)
    fu, fv = u - i0, v - j0
    inside = (i0 >= 0) & (j0 >= 0) & (fu <= 1 + 1e-12) & (fv <= 1 + 1e-12)
    ii, jj = np.clip(i0, 0, max(cols - 2, 0)), np.clip(j0, 0, max(rows - 2, 0))
    # corners 0 (i, j), 1 (i+1, j), 2 (i, j+1), 3 (i+1, j+1)
    corners = np.stack([nodes[jj, ii], nodes[jj, ii + 1], nodes[jj + 1, ii],
                        nodes[jj + 1, ii + 1]], axis=1)
    present = (corners >= 0) & inside[:, None]
    fu, fv = np.clip(fu, 0.0, 1.0), np.clip(fv, 0.0, 1.0)
    weight = np.stack([(1 - fu) * (1 - fv), fu * (1 - fv), (1 - fu) * fv, fu * fv], axis=1)
    full = present.all(axis=1)
    weight[~full] = np.nan
    # three corners: the triangle opposite the missing one, if the query lies in it
    for missing, (a, b, c) in enumerate(((1, 2, 3), (0, 3, 2), (0, 3, 1), (0, 1, 2))):
        rows_here = np.flatnonzero(~present[:, missing] & present[:, [a, b, c]].all(axis=1))
        # barycentric weights in the unit cell: corner k at (k % 2, k // 2)
        p = np.array([[k % 2, k // 2] for k in (a, b, c)], dtype=np.float64)
        q = np.column_stack([fu[rows_here], fv[rows_here]])
        t = np.array([[p[0, 0] - p[2, 0], p[1, 0] - p[2, 0]],
                      [p[0, 1] - p[2, 1], p[1, 1] - p[2, 1]]])
        l01 = np.linalg.solve(t, (q - p[2]).T).T
        bary = np.column_stack([l01, 1.0 - l01.sum(axis=1)])
        within = (bary >= -1e-12).all(axis=1)
        rows_in = rows_here[within]
        weight[rows_in] = 0.0
        weight[rows_in[:, None], np.array([a, b, c])[None, :]] = bary[within]
    corners = np.where(corners >= 0, corners, 0).astype(np.int32)
    return GridWeights(corners, weight)
