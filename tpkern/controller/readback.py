"""How a reader of a program finds its axes' peaks: positions and times, differentiated.

Timed programs (tpkern.controller.timed) are checked with this as written, and the tests and
``bench/cycle_time.py`` judge the written programs with it (tpkern.testing.programs parses
them).
"""
from __future__ import annotations

import numpy as np

from .trajectory import one_segment_time

SERVO_PERIOD_S = 0.5e-3  # a servo loop samples the motion this often (2 kHz)


def numeric_peaks(times, values, spline=None, velocity=None, servo_period=SERVO_PERIOD_S):
    """Peak |velocity| and |acceleration| of one axis from its positions and times.

    A uniform B-spline of segment time T: its knots' documented values (P(k+1) - P(k-1)) / 2T
    and (P(k+1) - 2 P(k) + P(k-1)) / T^2, the ends at rest. PVT (``velocity`` given): its
    cubic Hermite moves (scipy's) as a servo loop of ``servo_period`` samples them,
    differenced. Straight lines (G01): the velocity of each stretch of blocks at least a
    servo period long and its change from one stretch to the next over their mid-times (the
    acceleration the blocks ask; blocks of 10 us would otherwise turn the last decimal's
    rounding into accelerations no axis makes)."""
    if spline is not None:
        p = np.concatenate([values[:1], values[:1], values, values[-1:], values[-1:]])
        v = (p[2:] - p[:-2]) / (2.0 * spline)
        a = (p[2:] - 2.0 * p[1:-1] + p[:-2]) / spline ** 2
        return float(np.abs(v).max()), float(np.abs(a).max())
    times = np.asarray(times, dtype=np.float64)
    if velocity is not None:
        from scipy.interpolate import CubicHermiteSpline

        keep = np.concatenate([[True], np.diff(times) > 0])
        motion = CubicHermiteSpline(times[keep], np.asarray(values)[keep],
                                    np.asarray(velocity)[keep])
        t = np.arange(times[0], times[-1], servo_period)
        q = motion(t)
        v = np.diff(q) / servo_period
        a = np.diff(v) / servo_period
        return float(np.abs(v).max()), float(np.abs(a).max())
    grid = np.arange(times[0], times[-1], servo_period)
    chosen = np.unique(np.concatenate([np.searchsorted(times, grid), [times.shape[0] - 1]]))
    t, q = times[chosen], np.asarray(values)[chosen]
    v = np.diff(q) / np.diff(t)
    a = np.diff(v) / np.diff(0.5 * (t[1:] + t[:-1]))
    return float(np.abs(v).max()), float(np.abs(a).max())


def difference_peaks(program) -> dict:
    """Each axis's peak |velocity| and |acceleration| as a reader of the program finds them
    (tpkern.testing.programs.numeric_peaks: a B-spline's knot values, or the positions as a
    2 kHz servo loop samples them, differenced)."""
    t = program.knot_times()
    spline = program.segment_s if one_segment_time(program.trajectory) else None
    out = {}
    for axis in ("X", "Z", "C"):
        carried = program.velocities(axis) if program.VX is not None else None
        v, a = numeric_peaks(t, program.positions(axis), spline, carried)
        out[axis] = {"velocity": v, "acceleration": a}
    return out
