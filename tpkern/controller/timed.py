"""Programs that play a time schedule: as fast as the machine profile allows, rest to rest.

With a machine profile that bounds the spindle (``rpm_max`` or C's velocity), a program no
longer runs the spiral at one spindle speed. Its section is the cut with a lead-in and a
lead-out, one fixed path in X, Z and C, and :func:`tpkern.controller.schedule.time_optimal`
times it from rest to rest, so the leads bring every axis up to the cut's speed and back to
rest within the same limits:

- the lead-in continues the spiral outward (X steady, C before its start); the lead-out
  carries X on inward with a rate that falls smoothly to zero over one revolution (X stops
  half a feed past the end). Z repeats the first (last) revolution of the path, made exactly
  periodic by a degree-7 correction that keeps Z, Z', Z'' and Z''' continuous at the cut's
  end, and rises by ``LEAD_LIFT_MM`` over one revolution (a degree-7 smooth step, flat to
  third order at both ends): the start and stop run in the air;
- each lead is long enough for the spindle to reach the cut's speed at C's acceleration
  (lengthened until the cut starts and ends at the speed its own limits allow).

How each controller plays the schedule (``trajectory``):

``linear``  (G93 G-code) every block with its own time, F = 1 / minutes.
``hermite`` (PVT) every move with its own time and the schedule's velocities q' ds/dt.
``bspline`` (Power PMAC spline mode) one segment time T for every move, as the controller
            runs a uniform B-spline; the angle step varies instead: the path is resampled at
            the schedule's angles at times k T (its 8-point Lagrange interpolant, the same
            reference the executed error is measured against), T the shortest of the
            schedule's segment times so no step is longer than the path's own, then
            pre-compensated as before.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np

from ..errors import ToolpathParameterError
from .schedule import (
    Schedule,
    constant_speed,
    derivatives,
    describe_schedule,
    limits_from_profile,
    ring_harmonics,
    spin_time,
    time_optimal,
)
from .trajectory import (
    LEAD_LIFT_MM,
    AxisProgram,
    check_trajectory,
    one_segment_time,
    path_between_points,
    precompensate,
    programs_velocities,
    rounded,
)

LIFT_SPAN_DEG = 360.0   # the lift rises over one revolution
SPEED_KEPT = 0.995      # a lead is long enough when the cut starts at this share of its speed
MAX_LEAD_TRIES = 6
LEAD_GAIN = 0.005       # a longer lead is kept only when it raises the cut's end speed by this
REST_REFINEMENT = 16    # points added in the step next to each rest (halving towards it)
MAX_TIGHTENING = 6      # schedules tried while the executed motion passes a limit
TIGHTENING_ROOM = 0.995  # an axis that passed its limit is scheduled this much further in
LOCAL_SPREAD_STEPS = 24  # path steps either side of an excess that its tightening covers
SMOOTH_STEPS = 12       # the speed is averaged over at least this many path steps
T_DECIMALS_MS = 4       # spline{T}: T written with this many decimals of a millisecond
SPLINE_LINES = 1.5      # a timed spline program's lines, at most, per path point ...
SPLINE_STRETCH = 2.5    # ... unless its step at the highest speed passes this many path steps


def smoothstep7(t: np.ndarray) -> np.ndarray:
    """0 to 1 on [0, 1] with zero first, second and third derivatives at both ends."""
    t = np.clip(t, 0.0, 1.0)
    return t ** 4 * (35.0 - 84.0 * t + 70.0 * t * t - 20.0 * t ** 3)


def smoothstep7_integral(t: np.ndarray) -> np.ndarray:
    """The integral of :func:`smoothstep7` from 0 to t (1/2 at t = 1; linear beyond)."""
    c = np.clip(t, 0.0, 1.0)
    inside = c ** 5 * (7.0 - 14.0 * c + 10.0 * c * c - 2.5 * c ** 3)
    return inside + np.maximum(t - 1.0, 0.0)


def local_derivatives(s: np.ndarray, z: np.ndarray, at: float, count: int = 12) -> np.ndarray:
    """z and its first three derivatives at ``at`` from the degree-7 polynomial fitted to
    the ``count`` points nearest it."""
    nearest = np.sort(np.argsort(np.abs(s - at))[:count])
    h = float(np.median(np.diff(s[nearest])))
    coefficients = np.polynomial.polynomial.polyfit((s[nearest] - at) / h, z[nearest], 7)
    return np.array([coefficients[m] * math.factorial(m) / h ** m for m in range(4)])


def periodic_before(s: np.ndarray, z: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Z at distances ``d`` > 0 before the path's start: its first revolution repeated,
    corrected by the degree-7 polynomial that makes the repetition C^3 at every joint."""
    if s[-1] - s[0] < 360.0 + 8 * (s[1] - s[0]):
        raise ToolpathParameterError("a timed program needs a path of more than one "
                                     "revolution (its leads repeat the first and last)")
    jump = local_derivatives(s, z, s[0]) - local_derivatives(s, z, s[0] + 360.0)
    # corr(t) = sum a_k t^k, k = 4..7: zero to third order at t = 0, jump at t = 1
    k = np.arange(4, 8)
    system = np.array([[math.factorial(kk) / math.factorial(kk - m) for kk in k]
                       for m in range(4)])
    a = np.linalg.solve(system, jump * 360.0 ** np.arange(4))
    psi = np.mod(-np.asarray(d, dtype=np.float64), 360.0)
    t = psi / 360.0
    return path_between_points(s, z, s[0] + psi) + sum(a[i] * t ** k[i] for i in range(4))


def lead_points(s: np.ndarray, X: np.ndarray, Z: np.ndarray, length_in: float,
                length_out: float) -> dict:
    """The section's s, X and Z: lead-in (s < 0), the cut, lead-out (s > the cut's end)."""
    h_in, h_out = s[1] - s[0], s[-1] - s[-2]
    # the last step before each rest is split at halves, quarters, ...: the schedule's
    # grid resolves the constant-jerk start (a fraction of a degree) there
    fine = 2.0 ** -np.arange(1, REST_REFINEMENT + 1)
    n_in, n_out = math.ceil(length_in / h_in), math.ceil(length_out / h_out)
    d_in = np.sort(np.concatenate([h_in * np.arange(1, n_in + 1),
                                   h_in * (n_in - fine)]))[::-1]
    d_out = np.sort(np.concatenate([h_out * np.arange(1, n_out + 1), h_out * (n_out - fine)]))
    slope_in = (X[1] - X[0]) / h_in
    slope_out = (X[-1] - X[-2]) / h_out
    lift_in = LEAD_LIFT_MM * smoothstep7(d_in / LIFT_SPAN_DEG)
    lift_out = LEAD_LIFT_MM * smoothstep7(d_out / LIFT_SPAN_DEG)
    end = s[-1]
    z_out = periodic_before(end - s[::-1], Z[::-1], d_out)
    x_out = X[-1] + slope_out * LIFT_SPAN_DEG * (
        d_out / LIFT_SPAN_DEG - smoothstep7_integral(d_out / LIFT_SPAN_DEG))
    return {"s": np.concatenate([s[0] - d_in, s, end + d_out]),
            "X": np.concatenate([X[0] - slope_in * d_in, X, x_out]),
            "Z": np.concatenate([periodic_before(s, Z, d_in) + lift_in, Z, z_out + lift_out]),
            "cut": (d_in.shape[0], d_in.shape[0] + s.shape[0] - 1)}


def timed_section(X: np.ndarray, Z: np.ndarray, C: np.ndarray, profile,
                  limits=None) -> tuple:
    """The section (leads and cut) and its schedule from rest to rest within ``limits``
    (default: the profile's at its margin); the schedule's facts."""
    limits = limits_from_profile(profile) if limits is None else limits
    C = np.asarray(C, dtype=np.float64)
    sense = 1.0 if C[-1] >= C[0] else -1.0
    s = sense * (C - C[0])
    X, Z = np.asarray(X, dtype=np.float64), np.asarray(Z, dtype=np.float64)
    harmonics = ring_harmonics(s, Z)
    smooth = smoothing_window(s)
    cut_only = time_optimal(s, {"X": X, "Z": Z, "C": s}, np.abs(X), limits.on(s),
                            start_speed=None, end_speed=None, harmonics=harmonics,
                            smooth_deg=smooth, jerk_window=jerk_window(limits))
    a_c = limits.acceleration.get("C")
    lengths = [LIFT_SPAN_DEG + (0.0 if not a_c else 1.5 * v * v / (2.0 * a_c))
               for v in (cut_only.speed[0], cut_only.speed[-1])]

    def attempt(lengths):
        section = lead_points(s, X, Z, *lengths)
        k0, k1 = section["cut"]
        # the leads repeat the cut's end revolutions (their lift is slow and smooth)
        section["harmonics"] = np.concatenate([np.full(k0, harmonics[0]), harmonics,
                                               np.full(section["s"].shape[0] - k1 - 1,
                                                       harmonics[-1])])
        schedule = time_optimal(section["s"] - section["s"][0],
                                {"X": section["X"], "Z": section["Z"], "C": section["s"]},
                                np.abs(section["X"]), limits.on(section["s"]),
                                harmonics=section["harmonics"],
                                smooth_deg=smooth, rest_jerk=rest_jerk(limits, smooth),
                                jerk_window=jerk_window(limits))
        return section, schedule, (schedule.speed[k0], schedule.speed[k1])

    # each lead grows while the cut's end next to it is slower than the cut alone allows
    # and growing still helps (the lift's own accelerations, smoothed into the cut's first
    # degrees, can keep it a little below)
    section, schedule, speeds = attempt(lengths)
    wanted = (cut_only.speed[0], cut_only.speed[-1])
    for _ in range(MAX_LEAD_TRIES):
        short = [speed < SPEED_KEPT * v for speed, v in zip(speeds, wanted)]
        if not any(short):
            break
        longer = [length * (2.0 if late else 1.0) for length, late in zip(lengths, short)]
        trial = attempt(longer)
        if all(new <= old * (1.0 + LEAD_GAIN) for new, old in zip(trial[2], speeds)):
            break  # longer leads no longer help
        lengths, (section, schedule, speeds) = longer, trial
    k0, k1 = section["cut"]
    section["C"] = C[0] + sense * section["s"]
    section["sense"] = sense
    steady = constant_speed(s, {"X": X, "Z": Z, "C": s}, np.abs(X), limits, harmonics)
    cut_s = float(schedule.durations[k0:k1].sum())
    timing = {
        "cut_s": cut_s, "section_s": schedule.cycle_s,
        "lead_s": schedule.cycle_s - cut_s,
        "constant_rpm": steady / 6.0,
        "constant_cut_s": float(s[-1] / steady),
        "constant_s": float(s[-1] / steady + 2.0 * spin_time(steady, limits)),
        "rpm_range": (float(schedule.rpm[k0:k1 + 1].min()),
                      float(schedule.rpm[k0:k1 + 1].max())),
        "summary": describe_schedule(schedule, slice(k0, k1 + 1)),
        "profile": profile.source or profile.name, "margin": limits.margin,
        "lead_turns": (round(float(section["s"][k0] - section["s"][0]) / 360.0, 3),
                       round(float(section["s"][-1] - section["s"][k1]) / 360.0, 3)),
    }
    if limits.cutting_speed_min is not None:
        # the window's lower end cannot be kept near the axis (v_c = 2 pi r n): say where
        cutting = 2.0 * math.pi * np.abs(X) * schedule.rpm[k0:k1 + 1] / 1000.0  # m/min
        slow = np.flatnonzero(cutting < limits.cutting_speed_min)
        timing["below_cutting_speed_mm"] = float(np.abs(X)[slow].max()) if slow.size else 0.0
    return section, schedule, timing


def smoothing_window(s: np.ndarray) -> float:
    """The least spindle angle (deg) the squared speed is averaged over: SMOOTH_STEPS steps
    (C's jerk limit widens it with the speed: :func:`jerk_window`)."""
    return SMOOTH_STEPS * float(np.median(np.diff(s)))


def jerk_window(limits):
    """(a, j) of C where the profile gives both: the window 2 a v / j at speed v."""
    a, j = limits.acceleration.get("C"), limits.jerk.get("C")
    return (a, j) if a and j else None


def rest_jerk(limits, smooth: float) -> float:
    """C's jerk leaving and reaching rest: the profile's, else what the smoothing implies."""
    j = limits.jerk.get("C")
    if j:
        return j
    a = limits.acceleration.get("C") or 1e4
    v = limits.velocity.get("C") or 6.0 * (limits.rpm_max or 1000.0)
    return 2.0 * a * v / smooth


def tightened(limits: dict, scale: dict) -> dict:
    """Each axis's limit times its scale (1 where the axis kept its limit)."""
    return {axis: value * scale.get(axis, 1.0) for axis, value in limits.items()}


def timed_program(X: np.ndarray, Z: np.ndarray, C: np.ndarray, trajectory: str, profile,
                  precompensation: str = "exact",
                  decimals: Optional[int] = None) -> AxisProgram:
    """The section a dialect of ``trajectory`` writes to play the fastest schedule that
    ``profile`` allows (see the module's docstring); its limits are checked on the program
    as written with ``decimals`` (the rounding's noise counts too, most in the accelerations
    of short segments)."""
    from .machine import peak_dynamics
    from .readback import difference_peaks

    check_trajectory(trajectory)
    key = _inputs_key(X, Z, C, trajectory, profile, precompensation, decimals)
    if _LAST.get("key") == key:  # the summary's report, then the writer: one schedule
        # (a pass started whole turns later is the same schedule, its C shifted)
        shift = float(C[0]) - _LAST["c0"]
        cached = _LAST["program"]
        return cached if shift == 0 else dataclasses.replace(cached, C=cached.C + shift)
    limits = limits_from_profile(profile)
    for rounds in range(MAX_TIGHTENING):  # noqa: B007  (the count is reported)
        program = _play(X, Z, C, trajectory, profile, limits, precompensation)
        # what the controller executes between the points must keep the profile too: where
        # an axis's peak passes its limit, schedule that axis tighter by the excess
        written = program if decimals is None else rounded(program, decimals)
        peaks = peak_dynamics(written, (0.0, float(program.knots - 1)))
        differences = difference_peaks(written)
        scale: dict[str, float] = {}
        for axis, axis_limits in profile.axes.items():
            limit = axis_limits.velocity
            peak = max(peaks[axis]["velocity"], differences[axis]["velocity"])
            if limit is not None and peak > limit:
                scale[axis] = limit / peak * TIGHTENING_ROOM
        # G01's model steps the velocity at every block: its "acceleration" over a 10 us
        # block is the rounding's; the reader's stretches judge it (acceleration_by_knot)
        local = _tightened_locally(written, profile, limits, C)
        if not scale and local is None:
            break
        limits = dataclasses.replace(limits, velocity=tightened(limits.velocity, scale),
                                     local=local if local is not None else limits.local)
    assert program.timing is not None  # a played program carries its timing
    program.timing["rounds"] = rounds + 1
    _LAST.update(key=key, program=program, c0=float(C[0]))
    program.timing["tightened"] = {"velocity": dict(limits.velocity),
                                   "acceleration": dict(limits.acceleration)}
    if limits.local is not None:  # the least share of each axis's limit any stretch keeps
        program.timing["tightened"]["acceleration_locally"] = {
            axis: float(scale.min()) for axis, scale in limits.local[1].items()}
    return program


def _tightened_locally(program, profile, limits, C: np.ndarray) -> Optional[tuple]:
    """Where the executed motion passes an axis's acceleration limit: the limits' local
    scales (tpkern.controller.schedule.ScheduleLimits.local) lowered there by the excess,
    spread over LOCAL_SPREAD_STEPS either side (the schedule's smoothing reaches that far);
    None where every acceleration is kept."""
    from .readback import acceleration_by_knot
    from .schedule import range_minimum
    from .trajectory import executed

    found = acceleration_by_knot(program)
    sense = 1.0 if C[-1] >= C[0] else -1.0
    at = sense * (executed(program, np.arange(program.knots, dtype=np.float64), "C") - C[0])
    old_at, old = limits.local if limits.local is not None else (at, {})
    scales, passed = {}, False
    for axis, axis_limits in profile.axes.items():
        before = np.interp(at, old_at, old[axis]) if axis in old else np.ones(at.shape[0])
        limit = axis_limits.acceleration
        if limit is None or axis not in found:
            continue
        ratio = found[axis] / limit
        if (ratio > 1.0).any():
            passed = True
            factor = TIGHTENING_ROOM / np.maximum(ratio, 1.0)  # 1 where it kept the limit
            before = before * range_minimum(factor, np.full(at.shape[0], LOCAL_SPREAD_STEPS))
        scales[axis] = before
    return (at, scales) if passed else None

_LAST: dict = {}  # the last timed program and what it was made of (treat it as read-only)


def keep_schedule(program: AxisProgram, X, Z, C, trajectory: str, profile,
                  precompensation: str, decimals: Optional[int]) -> None:
    """Let :func:`timed_program` answer with ``program`` for these inputs (the same schedule
    written with more decimals: tpkern.io.nc.decimals_for_jerk)."""
    _LAST.update(key=_inputs_key(X, Z, C, trajectory, profile, precompensation, decimals),
                 program=program, c0=float(np.asarray(C)[0]))


def _inputs_key(X, Z, C, *options) -> tuple:
    """What a timed program is made of: a digest of the path's axes and the options; C from
    its start (to 1e-9 deg), since where the spindle starts does not change the schedule."""
    import hashlib

    digest = hashlib.blake2b(digest_size=16)
    C = np.asarray(C, dtype=np.float64)
    for values in (X, Z, np.round(C - C[0], 9)):
        digest.update(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return digest.hexdigest(), repr(options)


def _play(X, Z, C, trajectory: str, profile, limits, precompensation: str) -> AxisProgram:
    """The program of one schedule within ``limits``."""
    section, schedule, timing = timed_section(X, Z, C, profile, limits)
    k0, k1 = section["cut"]
    if one_segment_time(trajectory):
        return _uniform_spline(section, schedule, timing, precompensation)
    columns = {axis: section[axis] for axis in ("X", "Z", "C")}
    # the times as a PVT program writes them (ms to 9 decimals)
    durations = np.round(schedule.durations * 1e3, 9) / 1e3
    common = dict(segment_s=float(np.median(durations)), trajectory=trajectory,
                  cut=(k0, k1), durations=durations, timing=timing)
    if not programs_velocities(trajectory):  # G01: positions and times
        return AxisProgram(**columns, **common)
    s = section["s"]
    velocities = {"VX": derivatives(s, section["X"], 1)[0] * schedule.speed,
                  "VZ": derivatives(s, section["Z"], 1)[0] * schedule.speed,
                  "VC": section["sense"] * schedule.speed}
    return AxisProgram(**columns, **velocities, **common)


def angles_at_times(schedule: Schedule, times: np.ndarray) -> np.ndarray:
    """s at ``times`` (s): each segment at its constant acceleration."""
    start = schedule.times
    ds = np.diff(schedule.s)
    i = np.clip(np.searchsorted(start, times, side="right") - 1, 0, ds.shape[0] - 1)
    tau = np.clip(times - start[i], 0.0, schedule.durations[i])
    v0, v1 = schedule.speed[i], schedule.speed[i + 1]
    accel = (v1 * v1 - v0 * v0) / (2.0 * ds[i])
    return np.minimum(schedule.s[i] + v0 * tau + 0.5 * accel * tau * tau, schedule.s[i + 1])


def _uniform_spline(section: dict, schedule: Schedule, timing: dict,
                    precompensation: str) -> AxisProgram:
    """Power PMAC spline mode: one segment time, the angles of the schedule at its times."""
    # one segment time for the whole section: at most SPLINE_LINES times the path's points
    # (a shorter time only multiplies lines where the spindle is slow), and no step at the
    # highest speed longer than SPLINE_STRETCH path steps (the B-spline's chord error grows
    # with the step's square: the executed error is checked on the program as written)
    step = float(np.median(np.diff(schedule.s)))
    shortest = step / schedule.speed.max()
    k0, k1 = section["cut"]
    lines = schedule.cycle_s / (SPLINE_LINES * (k1 - k0 + 1))
    quantum = 10.0 ** -(T_DECIMALS_MS + 3)
    segment = math.floor(min(max(shortest, lines), SPLINE_STRETCH * shortest) / quantum) * quantum
    if segment <= 0:
        raise ToolpathParameterError("the schedule's segments are shorter than the spline "
                                     "time's resolution")
    count = math.ceil(schedule.cycle_s / segment)
    s_abs = section["s"] - section["s"][0]
    at = angles_at_times(schedule, np.arange(count + 1) * segment)
    at[-1] = s_abs[-1]
    target = {"X": path_between_points(s_abs, section["X"], at),
              "Z": path_between_points(s_abs, section["Z"], at),
              "C": section["C"][0] + section["sense"] * at}
    k0, k1 = section["cut"]
    first = int(np.searchsorted(at, s_abs[k0], side="left"))
    last = int(np.searchsorted(at, s_abs[k1], side="right")) - 1
    timing = dict(timing, section_s=count * segment, segment_ms=segment * 1e3)
    # knot k of the executed B-spline is way point k - 1 (knot 0: at rest)
    return AxisProgram(**{a: precompensate(target[a], precompensation) for a in target},
                       segment_s=segment, trajectory="bspline", cut=(first + 1, last + 1),
                       precompensate=precompensation, timing=timing)
