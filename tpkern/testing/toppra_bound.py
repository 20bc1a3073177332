"""TOPP-RA (Pham and Pham 2018, ``toppra`` on PyPI) on a tpkern schedule's problem: the
independent bound its cycle time is judged against, on the same grid and limits.

TOPP-RA takes the axes' velocity and acceleration limits as joint constraints; the limits
that are not an axis's (the spindle's rpm, the cutting speed, the Z band, the cruise part of
the jerk) enter as a varying velocity limit on C, whose q' is 1. The path parameter is
given to TOPP-RA in revolutions: in degrees its u reaches ~1e7 and its LP solver ("seidel")
returns NaN on some stages.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..controller.schedule import ScheduleLimits, derivatives, ring_harmonics, velocity_ceiling


class _SampledPath:
    """A geometric path for TOPP-RA from the same not-a-knot splines the schedule uses."""

    def __init__(self, s_rev: np.ndarray, columns: list):
        from scipy.interpolate import CubicSpline

        self.s = s_rev
        self.splines = [CubicSpline(s_rev, q) for q in columns]

    def __call__(self, ss, order=0):
        return np.column_stack([spline(ss, order) for spline in self.splines])

    @property
    def dof(self):
        return len(self.splines)

    @property
    def path_interval(self):
        return np.array([self.s[0], self.s[-1]])


def toppra_cycle(s: np.ndarray, positions: dict, radius: np.ndarray,
                 limits: ScheduleLimits, start_speed: float = 0.0,
                 end_speed: float = 0.0, harmonics=None) -> float:
    """TOPP-RA's cycle time (s) along ``positions`` at ``limits`` on the grid ``s`` (deg);
    ``harmonics`` each point's for the Z band (default: :func:`ring_harmonics`)."""
    import toppra
    import toppra.algorithm as algorithm
    import toppra.constraint as constraint

    toppra.setup_logging("WARNING")
    axes = list(positions)
    base = type("Base", (_SampledPath, toppra.interpolator.AbstractGeometricPath), {})
    s_rev = np.asarray(s, dtype=np.float64) / 360.0
    path = base(s_rev, [np.asarray(positions[a], dtype=np.float64) for a in axes])
    # the ceilings that are not an axis's own velocity or acceleration, as C's speed limit
    others = dataclasses.replace(limits, velocity={}, acceleration={})
    deriv = {a: derivatives(np.asarray(s, float), np.asarray(positions[a], float)) for a in axes}
    if harmonics is None:
        harmonics = ring_harmonics(np.asarray(s, float), np.asarray(positions["Z"], float))
    ceiling, _ = velocity_ceiling(np.asarray(s, float), deriv, radius, others, harmonics)
    c_speed = np.sqrt(ceiling)  # deg/s
    big = 1e12
    vmax = np.array([limits.velocity.get(a, big) for a in axes], dtype=np.float64)
    amax = np.array([limits.acceleration.get(a, big) for a in axes], dtype=np.float64)
    c_index = axes.index("C")

    def velocity_limits(at):
        top = vmax.copy()
        top[c_index] = min(top[c_index], float(np.interp(at, s_rev, c_speed)))
        return np.column_stack([-top, top])

    constraints = [constraint.JointVelocityConstraintVarying(velocity_limits),
                   constraint.JointAccelerationConstraint(np.column_stack([-amax, amax]))]
    problem = algorithm.TOPPRA(constraints, path, gridpoints=s_rev, solver_wrapper="seidel")
    _, sd, _, _ = problem.compute_parameterization(start_speed / 360.0, end_speed / 360.0,
                                                   return_data=True)
    if sd is None:
        raise RuntimeError("TOPP-RA found no feasible parameterization")
    sd = np.asarray(sd, dtype=np.float64)
    return float(np.sum(2.0 * np.diff(s_rev) / (sd[:-1] + sd[1:])))
