"""Steady-X spiral in XY (method step 5)."""
from __future__ import annotations

import dataclasses

import numpy as np

from .. import runtime
from ..errors import ToolpathParameterError
from ..kernels import spiral as spiral_kernels
from ..types import Spiral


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
    phi = swept_angles(spiral)
    return angles_to_points(spiral, phi)


def with_r_out(spiral: Spiral, covered: float) -> Spiral:
    """The spiral with r_out resolved: as given, or the radius the tool-center cloud covers."""
    if spiral.r_out is not None:
        return spiral
    if not covered > spiral.r_in:
        raise ToolpathParameterError(
            f"the tool-center cloud covers only radius {covered:.6f} mm, not more than "
            f"r_in = {spiral.r_in} mm")
    return dataclasses.replace(spiral, r_out=covered)


def _sweep_args(spiral: Spiral) -> tuple:
    phi_total = (spiral.outer - spiral.r_in) * 360.0 / spiral.feed
    return (float(spiral.outer), float(spiral.feed), float(spiral.angle_step),
            float(spiral.max_arc_length or 0.0), float(phi_total))


def swept_angles(spiral: Spiral, state: np.ndarray | None = None,
                 count: int = 2_000_000_000) -> np.ndarray:
    """The swept angles phi (degrees) of the spiral's points, up to ``count`` of them going on
    from ``state`` (see :func:`spiral_checkpoints`; ``None``: from the start). ``state`` is
    advanced in place."""
    runtime.ensure_initialized()
    args = _sweep_args(spiral)
    state = np.zeros(4) if state is None else state
    probe = state.copy()
    n = spiral_kernels.sweep_angles(*args, 0, count, probe, np.empty(1))
    phi = np.empty(n, dtype=np.float64)
    spiral_kernels.sweep_angles(*args, 1, n, state, phi)
    return phi


def spiral_checkpoints(spiral: Spiral, every: int) -> np.ndarray:
    """Sweep states at points 0, every, 2 every, ... (rows: index, phi, phi_base, m,
    finished); the last row is the end (index = the number of points). Any stretch of the
    path can be regenerated from its checkpoint, bit for bit, without the whole path."""
    runtime.ensure_initialized()
    args = _sweep_args(spiral)
    state = np.zeros(4)
    rows = [np.concatenate([[0], state])]
    index = 0
    while state[3] == 0.0:
        index += spiral_kernels.sweep_angles(*args, 0, every, state, np.empty(1))
        rows.append(np.concatenate([[index], state]))
    return np.array(rows)


def angles_to_points(spiral: Spiral, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Spindle angles C and tool-center XY at the swept angles ``phi``."""
    runtime.ensure_initialized()
    phi = np.ascontiguousarray(phi, dtype=np.float64)
    count = phi.shape[0]
    c = np.empty(count, dtype=np.float64)
    xy = np.empty((count, 2), dtype=np.float64)
    spiral_kernels.spiral_points(phi, float(spiral.outer), float(spiral.feed),
                                 float(spiral.start_angle), float(spiral.direction), c, xy)
    return c, xy
