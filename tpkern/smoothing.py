"""Smoothing a measured cloud's height noise before the tool path (local quadratic regression).

A measurement's height noise (interferometers: sigma of 1-5 nm) goes into the tool path about
1:1, while a normal's error only slides the tool center along the tool-center surface and enters
the path at second order (r_T d^2 / 2). Smoothing the heights therefore pays where the normals
need nothing. Each height becomes the value of a biweight-weighted quadratic fitted to the
points within ``radius`` (:mod:`tpkern.kernels.smooth`).

Bias: a quadratic fit is exact for quadratics; its bias is of the order of the fourth
derivatives times R^4 (for the biweight and a uniform cloud, -R^4/48 (f_xxxx + 2 f_xxyy +
f_yyyy) to leading order, independent of the spacing). On z1 b = 1 (f'''' up to
(pi/8)^4 = 0.024 mm^-3) with R = 0.1 mm that is about 0.1 nm; the noise falls as sigma
sqrt(c / n), n the points in the disc.
"""
from __future__ import annotations

import numpy as np

from . import runtime
from .errors import CloudGeometryError
from .kernels import smooth
from .neighbours import build_cell_index


def smooth_heights(points: np.ndarray, radius: float) -> np.ndarray:
    """The cloud with every height replaced by its local quadratic regression over ``radius``.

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
    z = np.empty(points.shape[0])
    count = np.empty(points.shape[0], dtype=np.int32)
    smooth.smooth_heights(points, float(radius), *index.kernel_args(), z, count)
    thin = np.flatnonzero(count < 12)
    if thin.size > 0.01 * points.shape[0]:
        x, y, _ = points[thin[0]]
        raise CloudGeometryError(
            f"smoothing radius {radius} mm holds fewer than 12 points around {thin.size} "
            f"point(s) (first at x = {x:.6f}, y = {y:.6f} mm); use a larger radius")
    out = points.copy()
    out[:, 2] = z
    return out
