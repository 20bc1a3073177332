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
    """Peak |velocity| and |acceleration| of :func:`numeric_series`."""
    _, v, _, a = numeric_series(times, values, spline, velocity, servo_period)
    return float(np.abs(v).max(initial=0.0)), float(np.abs(a).max(initial=0.0))


def numeric_series(times, values, spline=None, velocity=None, servo_period=SERVO_PERIOD_S):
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
        at = (np.arange(v.shape[0]) - 1.0) * spline  # control point i sits near knot i - 1
        return at, v, at, a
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
        return t[1:], v, t[1:-1], a
    grid = np.arange(times[0], times[-1], servo_period)
    chosen = np.unique(np.concatenate([np.searchsorted(times, grid), [times.shape[0] - 1]]))
    t, q = times[chosen], np.asarray(values)[chosen]
    tv = 0.5 * (t[1:] + t[:-1])
    v = np.diff(q) / np.diff(t)
    a = np.diff(v) / np.diff(tv)
    return tv, v, 0.5 * (tv[1:] + tv[:-1]), a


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


def acceleration_by_knot(program, subsamples: int = 8) -> dict:
    """Each axis's peak |acceleration| around every knot (the segments either side): the
    executed motion's (tpkern.controller.trajectory.executed; none for G01, whose blocks
    step the velocity) and a reader's (:func:`numeric_series`), the larger. Where a timed
    program passes a limit, this says where, so that only there is it scheduled slower."""
    from .trajectory import executed

    n = program.knots
    t = program.knot_times()
    spline = program.segment_s if one_segment_time(program.trajectory) else None
    out = {}
    for axis in ("X", "Z", "C"):
        segment = np.zeros(max(n - 1, 1))
        if not program.stepped and n > 1:
            knots = np.arange((n - 1) * subsamples + 1) / subsamples
            a = np.abs(executed(program, knots, axis, 2))
            segment = np.maximum(segment, np.maximum.reduceat(a[:-1], np.arange(
                0, (n - 1) * subsamples, subsamples)))
        carried = program.velocities(axis) if program.VX is not None else None
        _, _, at, a = numeric_series(t, program.positions(axis), spline, carried)
        index = np.clip(np.searchsorted(t, at, side="right") - 1, 0, segment.shape[0] - 1)
        np.maximum.at(segment, index, np.abs(a))
        padded = np.concatenate([segment[:1], segment, segment[-1:]])
        out[axis] = np.maximum(padded[:-1], padded[1:])[:n]
    return out

