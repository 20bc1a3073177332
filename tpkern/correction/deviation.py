"""Where a measurement meets the nominal: its heights interpolated at given points
(:func:`measured_at`), and its deviation from the nominal at the nominal points
(:func:`deviation_at`), taken where it was measured and carried over smooth.

Both interpolate linearly: in the cells of the cloud's own lattice where it is one (an
interferometer's map, x y z rows of one, turned or not: tpkern.method.lattice), else on its
Delaunay triangles."""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..method.lattice import Lattice, interpolation_weights


def measured_at(measured: np.ndarray, xy: np.ndarray,
                lattice: Optional[Lattice] = None) -> np.ndarray:
    """The measured heights interpolated linearly at ``xy``; NaN outside the measurement.
    ``lattice``: the measurement's (tpkern.method.lattice.detect_lattice), where known."""
    return interpolation_weights(measured, xy, lattice).apply(measured[:, 2])


def deviation_at(measured: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """measured - nominal (mm) at the nominal points; NaN outside the measurement.

    The deviation is taken at the measured points (the nominal there from its local cubic
    fit, :mod:`tpkern.method.cubic`) and that is interpolated linearly onto the nominal
    points, not the measured heights: a straight line between two points of a curved surface
    sags by L^2 / 8R (2 nm between points 25 um apart on R 40 mm, and 0.8 um across the
    long edges the hull draws over a lattice's stepped rim), while the deviation is smooth.
    """
    from ..method.cubic import cubic_weights

    finite = np.isfinite(nominal).all(axis=1)
    known = nominal[finite]
    inside = np.isfinite(interpolation_weights(known, measured[:, :2]).weight).all(
        axis=1)  # measured points within the nominal: the fit interpolates there
    there = measured[inside]
    if there.shape[0] < 3:
        return np.full(len(nominal), np.nan)
    height = cubic_weights(known, there[:, :2]).apply(known[:, 2])
    error = np.full(len(nominal), np.nan)
    error[finite] = measured_at(np.column_stack([there[:, :2], there[:, 2] - height]),
                                known[:, :2])
    return error
