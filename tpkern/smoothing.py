"""Smoothing a measured cloud's height noise before the tool path (local quadratic regression).

A measurement's height noise (interferometers: sigma of 1-5 nm) goes into the tool path about
1:1, while a normal's error only slides the tool center along the tool-center surface and enters
the path at second order (r_T d^2 / 2). Smoothing the heights therefore pays where the normals
need nothing. Each height becomes a Richardson combination of two biweight quadratic fits
(:func:`smooth_heights`, kernel :mod:`tpkern.kernels.smooth`).

Bias: one quadratic fit is exact for quadratics and biased by about -R^4/48 times
(f_xxxx + 2 f_xxyy + f_yyyy) (biweight, uniform cloud): 3.2 nm on z1 b = 1 at R = 0.2 mm.
The Richardson pair cancels that term; what is left is O(R^6) inside and, at an edge, the
O(R^3) bias of the shrunken one-sided fit (bench/noise_study.py measures it with sigma = 0).
The noise falls as sigma sqrt(c / n), n the points in the disc.
"""
from __future__ import annotations

import numpy as np

from . import runtime
from .errors import CloudGeometryError
from .kernels import smooth
from .neighbours import build_cell_index, typical_spacing

EDGE_OFFSET = 0.02      # weighted centroid this far off (in R): the disc is cut by an edge
EDGE_MIN_SPACINGS = 5.0  # smallest edge radius: its narrow half disc still holds ~12 points


def smooth_heights(points: np.ndarray, radius: float) -> np.ndarray:
    """The cloud with every height replaced by its local regression over ``radius``.

    Two biweight quadratic fits, over R and R / sqrt(2), combined as (4 S(R/sqrt 2) - S(R)) / 3
    (Richardson): their leading bias, proportional to R^4, cancels and what is left is of
    order R^6. Where a point's neighbourhood is one-sided (the cloud's edge, a dropout) the
    bias of a one-sided fit grows like R^3, so there the radius is halved until the
    neighbourhood is balanced again (its weighted centroid within EDGE_OFFSET R of the point)
    or down to EDGE_MIN_SPACINGS point spacings.

    Parameters
    ----------
    points : ndarray (N, 3)
        Finite surface points, mm.
    radius : float
        Fit radius R, mm; a few times the point spacing at least (12+ points a disc).

    Returns
    -------
    ndarray (N, 3)
        Same XY, smoothed Z.
    """
    runtime.ensure_initialized()
    if not radius > 0:
        raise CloudGeometryError(f"the smoothing radius must be > 0 mm, got {radius}")
    points = np.ascontiguousarray(points, dtype=np.float64)
    index = build_cell_index(points)
    spacing = typical_spacing(points)
    z, offset, count = _richardson(points, index, radius)
    pending = np.flatnonzero(offset > EDGE_OFFSET)
    level = radius
    while pending.size and level > EDGE_MIN_SPACINGS * spacing:
        # near an edge: halve the radius until the neighbourhood is balanced again
        level = max(level / 2.0, EDGE_MIN_SPACINGS * spacing)
        small, small_offset, small_count = _richardson(points, index, level)
        z[pending], count[pending] = small[pending], small_count[pending]
        pending = pending[small_offset[pending] > EDGE_OFFSET]
    thin = np.flatnonzero(count < 12)
    if thin.size > 0.01 * points.shape[0]:
        x, y, _ = points[thin[0]]
        raise CloudGeometryError(
            f"smoothing radius {radius:.4g} mm holds fewer than 12 points around {thin.size} "
            f"point(s) (first at x = {x:.6f}, y = {y:.6f} mm); use a larger radius")
    out = points.copy()
    out[:, 2] = z
    return out


def quadratic_regression(points: np.ndarray, index, radius: float):
    """One biweight quadratic fit over ``radius`` at every point: heights, centroid offsets
    and the points each fit used (a point with fewer than 12 keeps its height)."""
    n = points.shape[0]
    z, count, offset = np.empty(n), np.empty(n, dtype=np.int32), np.empty(n)
    smooth.smooth_heights(points, float(radius), *index.kernel_args(), z, count, offset)
    return z, offset, count


def _richardson(points, index, radius):
    wide, offset, _ = quadratic_regression(points, index, radius)
    narrow, _, count = quadratic_regression(points, index, radius / np.sqrt(2.0))
    return (4.0 * narrow - wide) / 3.0, offset, count
