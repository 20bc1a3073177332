"""The fastest time along a fixed path that a machine's limits allow.

The geometry X(s), Z(s), C(s) of a program is the part's: only the timing s(t) is free. With
s the spindle angle swept (degrees) and u = (ds/dt)^2, every axis's velocity |q'| sqrt(u) and
acceleration |q' s'' + q'' u| must stay within the machine profile, and so must the spindle's
rpm, the cutting speed 2 pi r n, the Z servo's band (Z's highest significant harmonic on a
ring, k n / 60 Hz, below ``band_fraction`` of the bandwidth) and the cruise part of each axis's
jerk |q'''| (ds/dt)^3. The classic phase-plane solution (Bobrow 1985; Shin and McKay 1985):
the largest u each point allows alone (the velocity ceiling), lowered backward to what can
still stop in time, then accelerated forward as hard as the limits allow under it
(:mod:`tpkern.kernels.schedule`, O(n)). It starts and ends at the given speeds (rest for a
program with its leads). Every limit is taken at ``margin`` (0.98) of the profile's figure,
so the controller's motion between the points stays inside. The jerk where the active limit
switches (a step of s'') is not bounded by the passes: the executed motion's jerk is
measured and reported (:func:`tpkern.controller.machine.dynamics_report`).

TOPP-RA (Pham and Pham 2018) solves the same problem by reachability; ``bench/cycle_time.py``
and the tests compare the two on one grid.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..errors import ToolpathParameterError

MARGIN = 0.98           # every limit is scheduled at this fraction of the profile's figure
BAND_FRACTION = 0.5     # Z's highest significant harmonic below this fraction of its bandwidth
BAND_ENERGY = 0.999     # a ring's harmonics up to the one holding this share of its energy
MAX_LOWERING = 40       # rounds of lowering the ceiling where the averaged speed passes it
LOWERING_ROOM = 0.999   # ... each to this share below what the average needs
NEGLIGIBLE_SLOPE = 1e-12  # |q'| below this times its largest: the axis does not bound s''


@dataclass(frozen=True)
class ScheduleLimits:
    """The limits a schedule keeps, already scaled by the margin. Lengths mm, angles deg."""

    velocity: dict            # axis -> mm/s or deg/s (missing: no limit)
    acceleration: dict        # axis -> mm/s^2 or deg/s^2
    jerk: dict                # axis -> mm/s^3 or deg/s^3 (its cruise part only)
    rpm_min: Optional[float] = None
    rpm_max: Optional[float] = None
    cutting_speed_max: Optional[float] = None   # m/min
    cutting_speed_min: Optional[float] = None   # m/min (reported where it cannot be kept)
    z_bandwidth: Optional[float] = None         # Hz
    band_fraction: float = BAND_FRACTION
    margin: float = MARGIN
    # where the executed motion passed an acceleration limit: (s, {axis: scale}), the scale
    # applied around those spindle angles only (tpkern.controller.timed tightens locally)
    local: Optional[tuple] = None

    def on(self, s: np.ndarray) -> "ScheduleLimits":
        """These limits at the spindle angles ``s``: the accelerations, where tightened
        locally, as arrays over the points."""
        if self.local is None:
            return self
        at, scales = self.local
        acceleration = {axis: (value * np.interp(s, at, scales[axis]) if axis in scales
                               else value) for axis, value in self.acceleration.items()}
        return dataclasses.replace(self, acceleration=acceleration, local=None)


def limits_from_profile(profile, margin: Optional[float] = None) -> ScheduleLimits:
    """The schedule's limits from a :class:`tpkern.controller.machine.MachineProfile`."""
    margin = profile.schedule.get("margin", MARGIN) if margin is None else margin
    def scaled(name):
        return {axis: getattr(limits, name) * margin for axis, limits in profile.axes.items()
                if getattr(limits, name) is not None}

    z = profile.axes.get("Z")
    spindle = profile.spindle or {}
    return ScheduleLimits(
        velocity=scaled("velocity"), acceleration=scaled("acceleration"), jerk=scaled("jerk"),
        rpm_min=profile.rpm_min, rpm_max=None if profile.rpm_max is None
        else profile.rpm_max * margin,
        cutting_speed_max=None if "cutting_speed_max" not in spindle
        else spindle["cutting_speed_max"] * margin,
        cutting_speed_min=spindle.get("cutting_speed_min"),
        z_bandwidth=None if z is None or z.bandwidth is None else z.bandwidth,
        band_fraction=profile.schedule.get("band_fraction", BAND_FRACTION), margin=margin)


@dataclass(frozen=True)
class Schedule:
    """A timing of a path: the spindle-angle speed at every point and the segments' times.

    Attributes
    ----------
    s : ndarray (n + 1,)
        Spindle angle swept at the points, degrees (0 at the first, growing).
    speed : ndarray (n + 1,)
        ds/dt at the points, deg/s.
    durations : ndarray (n,)
        Seconds of every segment: 2 ds / (speed_i + speed_i+1).
    binding : ndarray (n + 1,) of str
        The limit that sets each point's ceiling (what a faster machine would need).
    """

    s: np.ndarray
    speed: np.ndarray
    durations: np.ndarray
    binding: np.ndarray

    @property
    def cycle_s(self) -> float:
        return float(self.durations.sum())

    @property
    def times(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(self.durations)])

    @property
    def rpm(self) -> np.ndarray:
        return self.speed / 6.0


THIRD_SPAN_DEG = 0.5    # the third derivative from q'' averaged over this much spindle angle


def derivatives(s: np.ndarray, values: np.ndarray, orders: int = 3) -> list:
    """q', q'' and the third derivative of a path axis sampled at s: the not-a-knot cubic
    spline's first two, the third from its second's differences, that second first averaged
    over THIRD_SPAN_DEG (the spline's own third is piecewise constant, and at steps of a few
    hundredths of a degree the path's 0.01 nm of noise would rule the differences)."""
    from scipy.interpolate import CubicSpline
    from scipy.ndimage import uniform_filter1d

    spline = CubicSpline(s, values)
    first, second = spline(s, 1), spline(s, 2)
    if s.shape[0] <= 2:
        return [first, second, np.zeros_like(s)][:orders]
    span = int(round(THIRD_SPAN_DEG / float(np.median(np.diff(s)))))
    averaged = uniform_filter1d(second, span, mode="nearest") if span > 1 else second
    return [first, second, np.gradient(averaged, s)][:orders]


def ring_harmonics(s: np.ndarray, z: np.ndarray, energy: float = BAND_ENERGY) -> np.ndarray:
    """At every point, the highest harmonic of its revolution's Z (per revolution) below
    which ``energy`` of that revolution's motion lies (its mean and linear trend removed);
    0 on a ring that does not vary. A revolution is each whole 360 degrees of s."""
    out = np.zeros(s.shape[0])
    turn = np.floor((s - s[0]) / 360.0).astype(np.int64)
    starts = np.flatnonzero(np.diff(turn, prepend=-1))
    ends = np.append(starts[1:], s.shape[0])
    for first, last in zip(starts, ends):
        m = last - first
        if m < 8:
            continue
        # resample the revolution uniformly (an arc cap makes its steps vary)
        angle = s[first:last] - s[first]
        grid = np.linspace(0.0, angle[-1], m)
        ring = np.interp(grid, angle, z[first:last])
        ring = ring - np.polyval(np.polyfit(grid, ring, 1), grid)
        power = np.abs(np.fft.rfft(ring)) ** 2
        power[0] = 0.0
        total = power.sum()
        if total <= 1e-30 * m:
            continue
        harmonic = int(np.searchsorted(np.cumsum(power) / total, energy))
        out[first:last] = harmonic * 360.0 / max(angle[-1] * m / (m - 1), 1e-12)
    return out


def velocity_ceiling(s: np.ndarray, axes: dict, radius: np.ndarray, limits: ScheduleLimits,
                     harmonics: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
    """The largest u = (ds/dt)^2 every point allows alone, and the limit that sets it.

    ``axes`` maps "X", "Z", "C" to (q', q'', q''') at the points (per degree of s)."""
    n = s.shape[0]
    candidates, names = [], []

    def add(values, name):
        candidates.append(np.broadcast_to(np.asarray(values, dtype=np.float64), (n,)))
        names.append(name)

    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for axis, (d1, _, d3) in axes.items():
            v = limits.velocity.get(axis)
            if v is not None:
                add(np.where(np.abs(d1) > 0, (v / np.abs(d1)) ** 2, np.inf), f"{axis} velocity")
            j = limits.jerk.get(axis)
            if j is not None:
                add(np.where(np.abs(d3) > 0, (j / np.abs(d3)) ** (2.0 / 3.0), np.inf),
                    f"{axis} jerk")
        if limits.rpm_max is not None:
            add((6.0 * limits.rpm_max) ** 2, "spindle rpm")
        if limits.cutting_speed_max is not None:
            rpm = 1000.0 * limits.cutting_speed_max / (2.0 * math.pi * np.maximum(radius, 1e-9))
            add((6.0 * rpm) ** 2, "cutting speed")
        if limits.z_bandwidth is not None and harmonics is not None:
            speed = 360.0 * limits.band_fraction * limits.z_bandwidth / harmonics
            add(np.where(harmonics > 0, speed ** 2, np.inf), "Z band")
        # the accelerations alone: some s'' must satisfy every axis at once at this u
        slope, reach = acceleration_rows(axes, limits)
        for axis, (_, d2, _) in axes.items():
            a = limits.acceleration.get(axis)
            if a is not None:  # an axis with q' ~ 0 bounds u by itself: |q''| u <= a
                flat = ~np.isfinite(reach[:, list(axes).index(axis)])
                add(np.where(flat & (np.abs(d2) > 0), a / np.abs(d2), np.inf),
                    f"{axis} acceleration")
        m = slope.shape[1]
        for j in range(m):
            for k in range(m):
                d = slope[:, j] - slope[:, k]
                room = reach[:, j] + reach[:, k]
                add(np.where((d > 0) & np.isfinite(room), room / d, np.inf),
                    f"{list(axes)[j]}/{list(axes)[k]} acceleration")
    stack = np.vstack(candidates)
    which = np.argmin(stack, axis=0)
    ceiling = stack[which, np.arange(n)]
    if not np.all(np.isfinite(ceiling)):
        raise ToolpathParameterError("the machine profile bounds no speed along the path: give "
                                     "the spindle's rpm_max or the C axis's velocity")
    return ceiling, np.asarray(names, dtype=object)[which]


def acceleration_rows(axes: dict, limits: ScheduleLimits) -> tuple[np.ndarray, np.ndarray]:
    """Per point and axis, b/a and c/|a| of |a x + b u| <= c (a = q', b = q'', c the limit):
    x lies in [-c/|a| - (b/a) u, c/|a| - (b/a) u]. inf reach where an axis has no limit or
    q' ~ 0 (it bounds u alone, in the ceiling)."""
    columns_slope, columns_reach = [], []
    for axis, (d1, d2, _) in axes.items():
        a = limits.acceleration.get(axis)
        big = np.abs(d1) > NEGLIGIBLE_SLOPE * max(float(np.abs(d1).max(initial=0.0)), 1e-300)
        if a is None:
            big = np.zeros_like(big)
        with np.errstate(divide="ignore", invalid="ignore"):
            columns_slope.append(np.where(big, d2 / np.where(big, d1, 1.0), 0.0))
            columns_reach.append(np.where(big, (0.0 if a is None else a)
                                          / np.abs(np.where(big, d1, 1.0)), np.inf))
    return np.column_stack(columns_slope), np.column_stack(columns_reach)


def passes_numpy(ds, slope, reach, ceiling, u0: float) -> np.ndarray:
    """The backward and forward passes in plain Python: the kernels' reference."""
    ceiling = ceiling.copy()
    n, m = slope.shape
    for i in range(n - 2, -1, -1):
        bound = ceiling[i]
        for j in range(m):
            coefficient = 1.0 - 2.0 * ds[i] * slope[i, j]
            if coefficient > 0 and np.isfinite(reach[i, j]):
                bound = min(bound, (ceiling[i + 1] + 2.0 * ds[i] * reach[i, j]) / coefficient)
        ceiling[i] = max(bound, 0.0)
    u = np.empty(n)
    u[0] = min(u0, ceiling[0])
    for i in range(n - 1):
        top = min([reach[i, j] - slope[i, j] * u[i] for j in range(m)
                   if np.isfinite(reach[i, j])], default=np.inf)
        u[i + 1] = max(min(ceiling[i + 1], u[i] + 2.0 * ds[i] * top), 0.0)
    return u


def time_optimal(s: np.ndarray, positions: dict, radius: np.ndarray, limits: ScheduleLimits,
                 start_speed: Optional[float] = 0.0, end_speed: Optional[float] = 0.0,
                 harmonics: Optional[np.ndarray] = None, smooth_deg: float = 0.0,
                 rest_jerk: Optional[float] = None,
                 jerk_window: Optional[tuple] = None) -> Schedule:
    """The fastest schedule along the path ``positions`` (axis -> values at the spindle
    angles ``s``, degrees, growing) within ``limits``; ``radius`` (mm) at the points for the
    cutting speed. ``start_speed`` / ``end_speed`` in deg/s (None: free). ``harmonics``: each
    point's highest significant harmonic per revolution for the Z band (default: its own
    revolution's, :func:`ring_harmonics`).

    Smoothing: the squared speed is averaged over a window of at least ``smooth_deg`` of
    spindle angle and, with ``jerk_window`` = (a, j), of 2 a v / j at the speed v the
    unsmoothed schedule has there (the width over which a step of 2 a in s'' keeps the jerk
    j at that speed). The window shrinks to nothing towards a rest. s'' then changes
    continuously. Where the average would pass the ceiling, the ceiling is lowered around
    that point and the passes rerun (:func:`_smoothed_within`), so the average keeps every
    velocity limit and the speed elsewhere keeps the bound; the accelerations are averages
    of admissible ones
    (exactly admissible for C and X, to the variation of Z's q' and q'' over the window for
    Z, which the margin and the programs' check cover). With ``rest_jerk`` (deg/s^3) a start
    or stop at rest follows the constant-jerk curve v = (j / 2) (6 d / j)^(2/3), d the angle
    from the rest, until the accelerations bind: no step of s'' at a rest.
    """
    from .. import runtime

    s = np.ascontiguousarray(s, dtype=np.float64)
    if s.shape[0] < 2 or not np.all(np.diff(s) > 0):
        raise ToolpathParameterError("a schedule needs at least 2 points in growing order")
    axes = {axis: derivatives(s, np.asarray(values, dtype=np.float64))
            for axis, values in positions.items()}
    if harmonics is None and "Z" in positions:
        harmonics = ring_harmonics(s, positions["Z"])
    ceiling, binding = velocity_ceiling(s, axes, radius, limits, harmonics)

    def at_the_ends(top: np.ndarray) -> np.ndarray:
        """The rests' jerk curves and the end speed on a ceiling."""
        top = top.copy()
        if rest_jerk:
            for rest, distance in ((start_speed, s - s[0]), (end_speed, s[-1] - s)):
                if rest == 0:
                    curve = (0.5 * rest_jerk * (6.0 * distance / rest_jerk) ** (2 / 3)) ** 2
                    top = np.minimum(top, curve)
        if end_speed is not None:
            top[-1] = min(top[-1], end_speed ** 2)
        return top

    slope, reach = acceleration_rows(axes, limits)
    slope, reach = np.ascontiguousarray(slope), np.ascontiguousarray(reach)
    runtime.ensure_initialized()
    u = _passes(s, slope, reach, at_the_ends(ceiling), start_speed)
    if smooth_deg > 0 or jerk_window:
        width = np.full(s.shape[0], float(smooth_deg))
        if jerk_window:
            a, j = jerk_window
            width = np.maximum(width, 2.0 * a * np.sqrt(u) / j)
        typical = float(np.median(np.diff(s)))
        spread = np.ceil(width / typical).astype(np.int64)
        u = _smoothed_within(s, slope, reach, ceiling, at_the_ends, start_speed, width, spread)
    speed = np.sqrt(u)
    with np.errstate(divide="ignore"):
        durations = 2.0 * np.diff(s) / (speed[:-1] + speed[1:])
    if not np.all(np.isfinite(durations)):
        stuck = int(np.flatnonzero(~np.isfinite(durations))[0])
        raise ToolpathParameterError(
            f"the machine profile stops the path at {s[stuck]:.6g} deg swept "
            f"({binding[stuck]}): no speed keeps every limit there")
    return Schedule(s=s, speed=speed, durations=durations, binding=binding)


def _smoothed_within(s, slope, reach, ceiling, at_the_ends, start_speed, width,
                     spread) -> np.ndarray:
    """The passes' u averaged over ``width``, its ceiling lowered only where the average
    would pass it: around each such point, to the passes' own u there times the excess
    (so the average there falls below the ceiling, and nowhere rises); repeated until none
    is left. Where the ceiling varies slowly nothing is lowered: the speed keeps the bound."""
    lowered = ceiling
    for _ in range(MAX_LOWERING):
        u0 = _passes(s, slope, reach, at_the_ends(lowered), start_speed)
        u = window_mean(s, u0, width)
        with np.errstate(divide="ignore", invalid="ignore"):
            excess = np.where(ceiling > 0, u / ceiling, np.inf)
        over = excess > 1.0 + 1e-12
        if not over.any():
            return u
        with np.errstate(divide="ignore"):
            factor = range_minimum(np.where(over, LOWERING_ROOM / excess, 1.0), spread)
        lowered = np.minimum(lowered, np.where(factor < 1.0, u0 * factor, np.inf))
    return np.minimum(u, ceiling)  # not reached on the paths tried: MAX_LOWERING is slack


def _passes(s, slope, reach, ceiling, start_speed) -> np.ndarray:
    """u of the backward and forward passes (tpkern.kernels.schedule) under ``ceiling``."""
    from ..kernels.schedule import backward_pass, forward_pass

    work = np.ascontiguousarray(ceiling, dtype=np.float64).copy()
    u = np.empty_like(work)
    u[0] = work[0] if start_speed is None else min(work[0], start_speed ** 2)
    ds = np.diff(s)
    backward_pass(ds, slope, reach, work)
    u[0] = min(u[0], work[0])
    forward_pass(ds, slope, reach, work, u)
    return u


def range_minimum(values: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """min(values[i - radius[i] : i + radius[i] + 1]) for every i (a sparse table: two
    overlapping power-of-two blocks a query)."""
    n = values.shape[0]
    radius = np.clip(radius, 0, n)
    levels = [np.asarray(values, dtype=np.float64)]
    while (1 << len(levels)) <= 2 * int(radius.max(initial=0)) + 1:
        prev, width = levels[-1], 1 << (len(levels) - 1)
        levels.append(np.minimum(prev, np.concatenate([prev[width:], prev[-1:].repeat(width)])))
    low = np.clip(np.arange(n) - radius, 0, n - 1)
    high = np.clip(np.arange(n) + radius, 0, n - 1)
    length = high - low + 1
    k = np.floor(np.log2(length)).astype(np.int64)
    table = np.stack(levels)
    return np.minimum(table[k, low], table[k, high - (1 << k) + 1])


def window_mean(s: np.ndarray, u: np.ndarray, width) -> np.ndarray:
    """u averaged over [s - h, s + h], h = min(width / 2, the distance to either end): a rest
    stays one and the rest curve near it keeps its shape (the window shrinks with the
    distance, self-similarly). Where a window is so small that the difference of the running
    integral would lose u's digits, u is left as it is."""
    from scipy.integrate import cumulative_trapezoid

    total = cumulative_trapezoid(u, s, initial=0.0)
    half = np.minimum(0.5 * width, np.minimum(s - s[0], s[-1] - s))
    out = u.copy()
    # the running integral carries ~1e-16 of its total: keep 1e-9 of u's own integral
    inside = (half > 0) & (2.0 * half * np.maximum(u, 1e-300) > 1e-7 * total[-1])
    low, high = s[inside] - half[inside], s[inside] + half[inside]
    out[inside] = (np.interp(high, s, total) - np.interp(low, s, total)) / (2.0 * half[inside])
    return np.maximum(out, 0.0)


def constant_speed(s: np.ndarray, positions: dict, radius: np.ndarray,
                   limits: ScheduleLimits, harmonics: Optional[np.ndarray] = None) -> float:
    """The highest single spindle speed (deg/s) that keeps every limit over the whole path:
    with s'' = 0 each axis needs |q'| v <= v_max, |q''| v^2 <= a_max, the ceilings above.
    ``harmonics`` as for :func:`time_optimal`."""
    axes = {axis: derivatives(s, np.asarray(values, dtype=np.float64))
            for axis, values in positions.items()}
    if harmonics is None and "Z" in positions:
        harmonics = ring_harmonics(s, positions["Z"])
    ceiling, _ = velocity_ceiling(s, axes, radius, limits, harmonics)
    u = float(ceiling.min())
    for axis, (_, d2, _) in axes.items():
        a = limits.acceleration.get(axis)
        if a is not None and np.abs(d2).max() > 0:
            u = min(u, a / float(np.abs(d2).max()))
    return math.sqrt(u)


def spin_time(speed: float, limits: ScheduleLimits) -> float:
    """Seconds to bring the spindle from rest to ``speed`` (deg/s) at C's acceleration."""
    a = limits.acceleration.get("C")
    return 0.0 if not a else speed / a


def describe_schedule(schedule: Schedule, cut: slice) -> str:
    """One line: the cut's time, its rpm range and what limits it most."""
    rpm = schedule.rpm[cut]
    names, counts = np.unique(schedule.binding[cut], return_counts=True)
    top = ", ".join(f"{n} {c / counts.sum():.0%}" for n, c in
                    sorted(zip(names, counts), key=lambda p: -p[1])[:3])
    return (f"{rpm.min():.4g} ... {rpm.max():.4g} rpm over the cut; ceilings set by {top}")
