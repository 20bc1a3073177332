"""Steady-X spiral in XY (method step 5)."""
from __future__ import annotations

import numpy as np

from . import runtime
from .errors import ToolpathParameterError
from .kernels import spiral as spiral_kernels
from .types import Spiral


def spiral_points(spiral: Spiral) -> tuple[np.ndarray, np.ndarray]:
    """Spindle angles and tool-center XY of a steady-X spiral.

    Parameters
    ----------
    spiral : Spiral
        With ``r_out`` set.

    Returns
    -------
    c : ndarray (M,)
        Spindle angle C, degrees, continuous.
    xy : ndarray (M, 2)
        Tool-center x, y in the workpiece frame, mm; the point sits at polar angle -C.

    Examples
    --------
    >>> import tpkern
    >>> c, xy = tpkern.spiral_points(tpkern.Spiral(r_out=1.0, feed=0.5, angle_step=90.0))
    >>> c.tolist()
    [0.0, 90.0, 180.0, 270.0, 360.0, 450.0, 540.0, 630.0, 720.0]
    >>> bool(abs(xy[-1]).max() < 1e-15)
    True
    """
    if spiral.r_out is None:
        raise ToolpathParameterError("spiral.r_out must be set (mm)")
    runtime.ensure_initialized()
    phi_total = (spiral.r_out - spiral.r_in) * 360.0 / spiral.feed
    if phi_total / spiral.angle_step > 2e9:
        raise ToolpathParameterError(
            f"the spiral would have {phi_total / spiral.angle_step:.3g} points; raise the feed "
            "or the angle step")
    max_arc = float(spiral.max_arc_length or 0.0)
    args = (float(spiral.r_out), float(spiral.feed), float(spiral.angle_step), max_arc,
            float(phi_total))
    count = spiral_kernels.sweep_angles(*args, 0, np.empty(1))
    phi = np.empty(count, dtype=np.float64)
    spiral_kernels.sweep_angles(*args, 1, phi)
    c = np.empty(count, dtype=np.float64)
    xy = np.empty((count, 2), dtype=np.float64)
    spiral_kernels.spiral_points(phi, float(spiral.r_out), float(spiral.feed),
                                 float(spiral.start_angle), float(spiral.direction), c, xy)
    return c, xy
