"""Smoothing a measured cloud's height noise before the tool path (local polynomial regression).

A measurement's height noise (interferometers: sigma of 1-5 nm) goes into the tool path about
1:1, while a normal's error only slides the tool center along the tool-center surface and enters
the path at second order (r_T d^2 / 2). Smoothing the heights therefore pays where the normals
need nothing. Each height becomes the value at its XY of a biweight local polynomial fit
(:func:`smooth_heights`, kernel :mod:`tpkern.kernels.smooth`):

- inside, degree 4 over radius R. It is exact for quartics and, the disc being symmetric, for
  the odd quintic terms too, so its bias is O(R^6): <= 0.012 nm on z1 b = 1 at R = 0.4 mm.
  Its noise falls as sigma sqrt(c / n), n the points in the disc (sigma = 2 nm, 1E6 points in
  the 12 mm disc, R = 0.4 mm: 0.22 nm rms).
- where the disc is cut by an edge (the rim, a dropout), a one-sided fit keeps less of the
  noise only if it reaches further, so there the fit is of degree 6 over 3 R: its bias is
  O((3R)^7), <= 0.036 nm on z1 b = 1 at R = 0.4 mm, and its noise at the very rim is
  0.33 nm rms where a degree-4 fit over R would keep 0.60 nm.
bench/noise_study.py measures both with sigma = 0 and sigma > 0.
"""
from __future__ import annotations

import numpy as np

from .. import runtime
from ..errors import CloudGeometryError
from ..kernels import smooth
from .neighbours import build_cell_index

INNER_DEGREE = 4
EDGE_DEGREE = 6
EDGE_REACH = 3.0     # edge fits reach this many R
EDGE_OFFSET = 0.02   # weighted centroid this far off (in R): the disc is cut by an edge,
                     # about 2/3 R from the point
MIN_POINTS_PER_TERM = 2
BATCH = 1 << 16      # query points per kernel launch (moments: BATCH x 91 doubles at most)


def smooth_heights(points: np.ndarray, radius: float) -> np.ndarray:
    """The cloud with every height replaced by its local regression over ``radius``.

    A biweight degree-4 fit over R at every point; where the point's disc is cut by an edge
    (its weighted centroid more than EDGE_OFFSET R away), a degree-6 fit over 3 R instead
    (see the module docstring for both biases and noise gains).

    Parameters
    ----------
    points : ndarray (N, 3)
        Finite surface points, mm.
    radius : float
        Fit radius R, mm: 15-20 point spacings (a disc of 700+ points) takes most of the
        noise out; the bias grows as R^6 inside and (3R)^7 at an edge.

    Returns
    -------
    ndarray (N, 3)
        Same XY, smoothed Z.

    Raises
    ------
    CloudGeometryError
        When more than 1% of the points have too few neighbours for their fit.
    """
    runtime.ensure_initialized()
    if not radius > 0:
        raise CloudGeometryError(f"the smoothing radius must be > 0 mm, got {radius}")
    points = np.ascontiguousarray(points, dtype=np.float64)
    index = build_cell_index(points)
    z, offset, enough = polynomial_regression(points, index, radius, INNER_DEGREE)
    edge = np.flatnonzero(offset > EDGE_OFFSET)
    if edge.size:
        z_edge, _, enough_edge = polynomial_regression(points, index, EDGE_REACH * radius,
                                                       EDGE_DEGREE, edge)
        z[edge], enough[edge] = z_edge, enough_edge
    thin = np.flatnonzero(~enough)
    if thin.size > 0.01 * points.shape[0]:
        x, y, _ = points[thin[0]]
        raise CloudGeometryError(
            f"smoothing radius {radius:.4g} mm holds too few points around {thin.size} "
            f"point(s) (first at x = {x:.6f}, y = {y:.6f} mm); use a larger radius")
    out = points.copy()
    out[:, 2] = z
    return out


def polynomial_regression(points: np.ndarray, index, radius: float, degree: int,
                          query: np.ndarray | None = None):
    """One biweight polynomial fit of ``degree`` over ``radius`` at each query point.

    Returns the fitted heights, the weighted centroid offsets (in units of R) and whether each
    fit had enough points (MIN_POINTS_PER_TERM per coefficient; a point without keeps its
    height).
    """
    if query is None:
        query = np.arange(points.shape[0])
    query = np.ascontiguousarray(query, dtype=np.int32)
    kernel = smooth.moments_kernel(degree)
    fit_terms = smooth.exponents(degree)
    moment_of = {ab: t for t, ab in enumerate(smooth.exponents(2 * degree))}
    # normal matrix entry (s, t) is the moment of u^(a_s + a_t) v^(b_s + b_t)
    table = np.array([[moment_of[(a + c, b + d)] for c, d in fit_terms] for a, b in fit_terms])
    n_terms = len(fit_terms)
    z = points[query, 2].copy()
    offset = np.empty(query.size)
    enough = np.empty(query.size, dtype=bool)
    for start in range(0, query.size, BATCH):
        part = query[start:start + BATCH]
        moments = np.empty((part.size, len(moment_of)))
        rhs = np.empty((part.size, n_terms))
        count = np.empty(part.size, dtype=np.int32)
        kernel(points, part, float(radius), *index.kernel_args(), moments, rhs, count,
               offset[start:start + BATCH])
        ok = count >= MIN_POINTS_PER_TERM * n_terms
        if ok.any():
            solved = np.linalg.solve(moments[ok][:, table], rhs[ok][:, :, None])[:, 0, 0]
            z[start:start + BATCH][ok] += solved
        enough[start:start + BATCH] = ok
    return z, offset, enough
