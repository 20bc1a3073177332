"""Machine profiles and the dynamics a program asks of the axes.

A profile is a TOML file of the machine's limits (see ``tpkern/data/machine-example.toml``,
whose numbers are placeholders, not any vendor's):

    name = "my lathe"
    [axes.Z]                 # also [axes.X] and [axes.C] (deg/s, deg/s^2, deg/s^3)
    velocity = 20.0          # mm/s
    acceleration = 500.0     # mm/s^2
    jerk = 50000.0           # mm/s^3
    bandwidth = 70.0         # Hz: the servo's bandwidth
    [spindle]
    rpm_min = 1.0
    rpm_max = 1000.0
    [fts]                    # a fast tool servo, for `tpkern fts-table`
    stroke = 0.1             # mm: its travel, max - min of the table's offsets
    bandwidth = 500.0        # Hz
    [feeds]                  # the moves around the cut, mm/s (defaults: MoveFeeds)
    approach = 5.0           # to the point above the start
    plunge = 0.5             # down onto the start
    retract = 5.0            # up from the end
    [controller]
    feed_time_ms = 1000.0    # Power PMAC Coord[x].FeedTime: F and PVT velocities per this

From the executed trajectory (tpkern.controller.trajectory) the peak velocity, acceleration and
jerk of every axis are measured over the cut, where the limits are checked, and apart over the
lead-in and lead-out, which start from and stop at rest in the air (reported, not checked:
the controller's own limits shape a start). At spindle speed n the times scale as 1/n, so
velocity grows as n, acceleration as n^2 and jerk as n^3: the highest speed within every
limit follows in closed form. The band a program needs is the frequency below which 99.9 % of
Z's motion energy lies (Z sampled at the knots over the cut, its mean and linear trend
removed).
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import CloudFormatError
from .trajectory import AxisProgram, executed

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

AXES = ("X", "Z", "C")
LIMITS = ("velocity", "acceleration", "jerk")
EXAMPLE_PROFILE = Path(__file__).parent.parent / "data" / "machine-example.toml"
BAND_ENERGY = 0.999
SPINDLE_FIELDS = ("rpm_min", "rpm_max", "cutting_speed_min", "cutting_speed_max")
FEED_FIELDS = ("approach", "plunge", "retract")
CONTROLLER_FIELDS = ("feed_time_ms",)
# Power PMAC as delivered: Coord[x].FeedTime = 1000 ms, F and PVT velocities per second
DEFAULT_FEED_TIME_MS = 1000.0


@dataclass(frozen=True)
class MoveFeeds:
    """Speeds of the moves around the cut, mm/s: to the point above the start, down onto it
    (of the order of the cutting feed, far from a rapid: the tool meets the part at this
    speed if the work is set higher than the program expects) and up from the end."""

    approach: float = 5.0
    plunge: float = 0.5
    retract: float = 5.0


@dataclass(frozen=True)
class AxisLimits:
    velocity: Optional[float] = None      # mm/s (C: deg/s)
    acceleration: Optional[float] = None  # mm/s^2
    jerk: Optional[float] = None          # mm/s^3
    bandwidth: Optional[float] = None     # Hz


@dataclass(frozen=True)
class MachineProfile:
    name: str = ""
    axes: dict = field(default_factory=dict)   # "X" | "Z" | "C" -> AxisLimits
    rpm_min: Optional[float] = None
    rpm_max: Optional[float] = None
    source: str = ""
    fts: dict = field(default_factory=dict)  # "stroke" (mm), "bandwidth" (Hz)
    # "cutting_speed_min" / "cutting_speed_max" (m/min): the tool's cutting-speed window
    spindle: dict = field(default_factory=dict)
    # "margin" (the share of each limit a schedule uses), "band_fraction" (Z's highest
    # significant harmonic below this share of its bandwidth)
    schedule: dict = field(default_factory=dict)
    # "approach", "plunge", "retract" (mm/s): the moves around the cut
    feeds: dict = field(default_factory=dict)
    # "feed_time_ms": the Power PMAC's Coord[x].FeedTime the programs are written for
    controller: dict = field(default_factory=dict)

    @property
    def feed_time_ms(self) -> float:
        """The time unit, ms, of a Power PMAC's F and PVT velocities on this machine."""
        return float(self.controller.get("feed_time_ms", DEFAULT_FEED_TIME_MS))

    @property
    def schedules(self) -> bool:
        """Whether the profile bounds the spindle's speed, so a program can be timed."""
        c = self.axes.get("C")
        return self.rpm_max is not None or (c is not None and c.velocity is not None)


def read_profile(path) -> MachineProfile:
    """Read a machine profile; errors name the file and the field."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise CloudFormatError(f"{path}: no such machine profile") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CloudFormatError(f"{path}: cannot read it as a TOML file ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise CloudFormatError(f"{path}: not a TOML file ({exc})") from None
    known = {"name", "axes", "spindle", "fts", "schedule", "feeds", "controller"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise CloudFormatError(f"{path}: unknown field(s) {', '.join(unknown)}; a profile has "
                               f"{', '.join(sorted(known))}")
    axes = {}
    if not isinstance(data.get("axes", {}), dict):
        raise CloudFormatError(f"{path}: axes must be a table of [axes.X], [axes.Z], [axes.C]")
    for axis, limits in dict(data.get("axes", {})).items():
        if axis not in AXES:
            raise CloudFormatError(f"{path}: axes.{axis}: unknown axis (X, Z or C)")
        if not isinstance(limits, dict):
            raise CloudFormatError(f"{path}: axes.{axis} must be a table of limits")
        bad = sorted(set(limits) - set(LIMITS) - {"bandwidth"})
        if bad:
            raise CloudFormatError(f"{path}: axes.{axis}.{bad[0]}: unknown limit (velocity, "
                                   "acceleration, jerk, bandwidth)")
        for key, value in limits.items():
            if not is_positive(value):
                raise CloudFormatError(f"{path}: axes.{axis}.{key} must be a number > 0, "
                                       f"got {value!r}")
        axes[axis] = AxisLimits(**{k: float(v) for k, v in limits.items()})
    spindle = _positive_fields(path, data, "spindle", SPINDLE_FIELDS)
    schedule = _positive_fields(path, data, "schedule", ("margin", "band_fraction"))
    for key in ("margin", "band_fraction"):
        if schedule.get(key, 0.5) > 1:
            raise CloudFormatError(f"{path}: schedule.{key} must lie in (0, 1], got "
                                   f"{schedule[key]!r}")
    for low, high in (("rpm_min", "rpm_max"), ("cutting_speed_min", "cutting_speed_max")):
        if low in spindle and high in spindle and spindle[low] > spindle[high]:
            raise CloudFormatError(f"{path}: spindle.{low} {spindle[low]:g} > spindle.{high} "
                                   f"{spindle[high]:g}")
    return MachineProfile(name=str(data.get("name", path.stem)), axes=axes,
                          rpm_min=spindle.get("rpm_min"), rpm_max=spindle.get("rpm_max"),
                          source=str(path), fts=_positive_fields(path, data, "fts",
                                                                 ("stroke", "bandwidth")),
                          spindle=spindle, schedule=schedule,
                          feeds=_positive_fields(path, data, "feeds", FEED_FIELDS),
                          controller=_positive_fields(path, data, "controller",
                                                      CONTROLLER_FIELDS))


def move_feeds(profile: Optional[MachineProfile]) -> MoveFeeds:
    """The approach, plunge and retract speeds (mm/s): the profile's ``[feeds]`` or the
    defaults, none above the X and Z slides' velocity limits at the schedule's margin."""
    feeds = MoveFeeds(**(profile.feeds if profile is not None else {}))
    if profile is None:
        return feeds
    slides = [profile.axes[a].velocity for a in ("X", "Z")
              if a in profile.axes and profile.axes[a].velocity]
    if not slides:
        return feeds
    from .schedule import MARGIN

    ceiling = float(profile.schedule.get("margin", MARGIN)) * min(slides)
    return MoveFeeds(**{name: min(getattr(feeds, name), ceiling) for name in FEED_FIELDS})


def is_positive(value) -> bool:
    """A finite number > 0 (a TOML true is no number here)."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value) and value > 0)


def _positive_fields(path: Path, data: dict, table: str, names: tuple) -> dict:
    """A profile's table of positive numbers, each checked by name."""
    values = data.get(table, {})
    if not isinstance(values, dict):
        raise CloudFormatError(f"{path}: {table} must be a table, got {values!r}")
    for key, value in values.items():
        if key not in names:
            raise CloudFormatError(f"{path}: {table}.{key}: unknown field ({', '.join(names)})")
        if not is_positive(value):
            raise CloudFormatError(f"{path}: {table}.{key} must be a number > 0, got {value!r}")
    return {key: float(value) for key, value in values.items()}


def peak_dynamics(program: AxisProgram, span: tuple[float, float], subsamples: int = 8) -> dict:
    """Peak |velocity|, |acceleration| and |jerk| of every axis over the knots ``span``.

    For straight-line moves (G01) the velocity steps at every point: acceleration and jerk
    are then those of spreading each step over one segment time (the controller's own
    acceleration limits decide what really happens), reported with ``"stepped": True``.
    """
    first, last = span
    out = {}
    for axis in AXES:
        if program.stepped:
            s = program.positions(axis)[int(first):int(last) + 1]
            t = program.knot_times()[int(first):int(last) + 1]
            v, tv = np.diff(s) / np.diff(t), 0.5 * (t[1:] + t[:-1])
            a = np.diff(v) / np.diff(tv) if v.size > 1 else np.zeros(1)
            ta = 0.5 * (tv[1:] + tv[:-1])
            j = np.diff(a) / np.diff(ta) if a.size > 1 else np.zeros(1)
            out[axis] = {"velocity": float(np.abs(v).max(initial=0.0)),
                         "acceleration": float(np.abs(a).max(initial=0.0)),
                         "jerk": float(np.abs(j).max(initial=0.0)), "stepped": True}
            continue
        knots = first + np.arange(int(round((last - first) * subsamples)) + 1) / subsamples
        mids = np.arange(first, last) + 0.5  # jerk is constant per segment (knots sit on jumps)
        out[axis] = {name: float(np.abs(executed(program, knots if order < 3 else mids, axis,
                                                 order)).max(initial=0.0))
                     for name, order in zip(LIMITS, (1, 2, 3))}
    return out


def lead_dynamics(program: AxisProgram) -> Optional[dict]:
    """Peaks over the lead-in and lead-out (their start and stop from rest), or None."""
    k0, k1 = program.cut
    if program.stepped or k0 == 0:
        return None
    before = peak_dynamics(program, (0.0, float(k0)))
    after = peak_dynamics(program, (float(k1), float(program.knots - 1)))
    return {axis: {name: max(before[axis][name], after[axis][name]) for name in LIMITS}
            for axis in AXES}


def z_band(program: AxisProgram) -> float:
    """Frequency (Hz) below which BAND_ENERGY of Z's motion over the cut lies."""
    k0, k1 = program.cut
    z = executed(program, np.arange(k0, k1 + 1, dtype=np.float64), "Z")
    if z.size < 8:
        return 0.0
    step = program.segment_s
    if program.durations is not None:  # a timed program: Z on a uniform time grid
        times = program.knot_times()[k0:k1 + 1]
        step = float(np.median(program.durations[k0:k1]))
        z = np.interp(np.arange(times[0], times[-1], step), times, z)
    t = np.arange(z.size)
    z = z - np.polyval(np.polyfit(t, z, 1), t)
    power = np.abs(np.fft.rfft(z)) ** 2
    power[0] = 0.0
    total = power.sum()
    if total <= 0:
        return 0.0
    cumulative = np.cumsum(power) / total
    index = int(np.searchsorted(cumulative, BAND_ENERGY))
    return float(np.fft.rfftfreq(z.size, d=step)[index])


def dynamics_report(program: AxisProgram, spindle_rpm: float,
                    profile: Optional[MachineProfile] = None) -> dict:
    """Peaks per axis, Z's band, and with a profile the limits exceeded and the highest
    spindle speed within all of them."""
    peaks = peak_dynamics(program, (float(program.cut[0]), float(program.cut[1])))
    report = {"spindle_rpm": spindle_rpm, "peaks": peaks, "z_band_hz": z_band(program),
              "lead_peaks": lead_dynamics(program)}
    if profile is None:
        return report
    excess, ceilings = [], []
    for axis, limits in profile.axes.items():
        for name, power in zip(LIMITS, (1, 2, 3)):
            limit, peak = getattr(limits, name), peaks[axis][name]
            if limit is None or peak <= 0:
                continue
            if peaks[axis].get("stepped") and name != "velocity":
                continue  # G01: the controller's acceleration limits govern the steps
            ceilings.append(spindle_rpm * (limit / peak) ** (1.0 / power))
            if peak > limit:
                excess.append(f"{axis} {name} {peak:.4g} > {limit:.4g} "
                              f"{unit(axis, power)}")
        if axis == "Z" and limits.bandwidth is not None and report["z_band_hz"] > limits.bandwidth:
            excess.append(f"Z motion reaches {report['z_band_hz']:.4g} Hz > the servo's "
                          f"{limits.bandwidth:.4g} Hz bandwidth")
            ceilings.append(spindle_rpm * limits.bandwidth / report["z_band_hz"])
    if profile.rpm_max is not None:
        ceilings.append(profile.rpm_max)
        if spindle_rpm > profile.rpm_max:
            excess.append(f"spindle {spindle_rpm:g} rpm > the profile's {profile.rpm_max:g}")
    if profile.rpm_min is not None and spindle_rpm < profile.rpm_min:
        excess.append(f"spindle {spindle_rpm:g} rpm < the profile's {profile.rpm_min:g}")
    report["profile"] = profile.source or profile.name
    report["excess"] = excess
    report["max_spindle_rpm"] = float(min(ceilings)) if ceilings else None
    return report


def timed_report(program: AxisProgram, profile: MachineProfile) -> dict:
    """A timed program's facts (tpkern.controller.timed): its schedule, and the peaks of
    every axis over the whole section, leads included, against the profile. Velocity and
    acceleration are the schedule's limits (an excess is one); the jerk against the profile's
    figure, the schedule's (cruise ceiling and smoothing) and the decimals' (rounding:
    tpkern.io.nc.decimals_for_jerk) together."""
    from .readback import difference_peaks

    peaks = peak_dynamics(program, (0.0, float(program.knots - 1)))
    if program.stepped:  # G01: the accelerations the blocks ask, over stretches of 0.5 ms
        read = difference_peaks(program)
        for axis in AXES:
            peaks[axis]["acceleration"] = read[axis]["acceleration"]
    excess: list[str] = []
    jerk_over: list[str] = []
    for axis, limits in profile.axes.items():
        for name, power in zip(LIMITS, (1, 2, 3)):
            limit, peak = getattr(limits, name), peaks[axis][name]
            if limit is None or peak <= limit * (1 + 1e-9):
                continue
            text = f"{axis} {name} {peak:.4g} > {limit:.4g} {unit(axis, power)}"
            (jerk_over if name == "jerk" else excess).append(text)
    return {"timed": True, "timing": program.timing, "peaks": peaks,
            "z_band_hz": z_band(program), "profile": profile.source or profile.name,
            "excess": excess, "jerk_over": jerk_over}


def describe_timed(report: dict) -> list[str]:
    """Summary lines of :func:`timed_report`."""
    timing = report["timing"]
    low, high = timing["rpm_range"]
    lines = [f"schedule ({report['profile']}, {timing['margin']:.0%} of every limit): cycle "
             f"{timing['section_s']:.2f} s (cut {timing['cut_s']:.2f} s, leads "
             f"{timing['lead_s']:.2f} s), spindle {low:.4g} ... {high:.4g} rpm; one constant "
             f"speed within the same limits ({timing['constant_rpm']:.4g} rpm) takes "
             f"{timing['constant_s']:.2f} s, {timing['constant_s'] / timing['section_s']:.2f}x",
             f"schedule: {timing['summary']}"]
    z, c = report["peaks"]["Z"], report["peaks"]["C"]
    lines.append(f"peaks over the whole program, leads included: Z {z['velocity']:.4g} mm/s, "
                 f"{z['acceleration']:.4g} mm/s^2; C {c['velocity']:.4g} deg/s, "
                 f"{c['acceleration']:.4g} deg/s^2; Z band {report['z_band_hz']:.3g} Hz; "
                 + ("exceeded: " + "; ".join(report["excess"]) if report["excess"]
                    else "all velocity and acceleration limits kept"))
    if timing.get("below_cutting_speed_mm"):
        lines.append(f"cutting speed below the profile's window inside radius "
                     f"{timing['below_cutting_speed_mm']:.3f} mm (2 pi r n falls to 0 at the "
                     "axis; the spindle's rpm cap keeps it there)")
    if report["jerk_over"]:
        lines.append("jerk above the profile's figure, as written: " + "; ".join(
            report["jerk_over"]) + " (not kept: the schedule bounds the path's smooth jerk "
            "and the decimals are raised for it, up to 9; what is left is the rounding's or "
            "the path's own between its points)")
    return lines


def unit(axis: str, power: int) -> str:
    base = "deg" if axis == "C" else "mm"
    return f"{base}/s" + ("" if power == 1 else f"^{power}")


def describe(report: dict) -> list[str]:
    """Summary lines of a dynamics report."""
    if report.get("timed"):
        return describe_timed(report)
    z = report["peaks"]["Z"]
    lines = [f"Z peaks over the cut at {report['spindle_rpm']:g} rpm: velocity "
             f"{z['velocity']:.4g} mm/s, "
             f"acceleration {z['acceleration']:.4g} mm/s^2"
             + ("" if z.get("stepped") else f", jerk {z['jerk']:.4g} mm/s^3")
             + f"; Z motion band {report['z_band_hz']:.3g} Hz"
             + (" (G01: velocity steps at every point)" if z.get("stepped") else "")]
    lead = report.get("lead_peaks")
    if lead:
        lines.append(f"lead-in/out (start and stop from rest, in the air): Z acceleration up to "
                     f"{lead['Z']['acceleration']:.4g} mm/s^2, C up to "
                     f"{lead['C']['acceleration']:.4g} deg/s^2")
    if "excess" in report:
        top = report["max_spindle_rpm"]
        lines.append(f"machine profile {report['profile']}: "
                     + (f"highest spindle speed within it {top:.4g} rpm" if top else
                        "no limit applies")
                     + (f"; exceeded: {'; '.join(report['excess'])}" if report["excess"]
                        else "; all limits kept"))
    return lines


def closed_form_sine(amplitude: float, harmonic_hz: float) -> dict:
    """Peaks of z = A sin(2 pi f t): A w, A w^2, A w^3 (w = 2 pi f), for tests and docs."""
    w = 2.0 * math.pi * harmonic_hz
    return {"velocity": amplitude * w, "acceleration": amplitude * w * w,
            "jerk": amplitude * w ** 3}
