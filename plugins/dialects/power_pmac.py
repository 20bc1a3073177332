"""Power PMAC motion programs (Delta Tau / Omron), as on many diamond-turning lathes.

Layout: ``//`` header comments, ``open prog N`` (or ``open rotary`` for programs larger than
a program buffer), ``abs``, a ``linear`` approach above the section's start S_0 and a plunge
to it, the interpolated section, a ``linear`` retract, ``close``.

Units as the controller reads them (Power PMAC User's Manual, linear, PVT and spline moves):
``F`` is a speed in axis units per ``Coord[x].FeedTime`` milliseconds and PVT velocities are
in the same unit; ``tm``, ``pvt`` and ``spline`` times are milliseconds. The programs are
written for the FeedTime of the machine profile's ``[controller] feed_time_ms`` (default
1000 ms, the controller as delivered: units per second), stated in every header. Every
linear move carries its own speed: ``F`` before the approach, the plunge and the retract
(the profile's ``[feeds]``), so none inherits a time from the section before it.

- ``power-pmac``: ``spline{T}`` (T the segment time in ms: angle step / spindle speed) and one
  ``X.. Z.. C..`` line per point S_1 ... S_n. The controller runs the uniform cubic B-spline of
  the points, so tpkern programs the pre-compensated points (``--precompensate``, default
  ``exact``: the way points equal the tool path) with a lead-in and lead-out
  (tpkern.controller.trajectory).
- ``power-pmac-pvt``: ``pvt{T}`` and ``X{x}:{vx} Z{z}:{vz} C{c}:{vc}`` per point: cubics through
  every point with the velocities of the C2 spline through them, in units per FeedTime.
- X-Z programs (a rotationally symmetric part, the spindle in velocity mode): ``linear``
  moves each with its own time ``tm`` (ms), so X advances by the feed every revolution
  whatever FeedTime is and however Z moves along (a vector F would fold Z's travel into
  the speed).
"""
from __future__ import annotations

from typing import ClassVar, Iterable, Optional, TextIO

import numpy as np

from tpkern import hookimpl
from tpkern.controller.machine import DEFAULT_FEED_TIME_MS, MoveFeeds
from tpkern.io.fixed import as_written
from tpkern.io.nc import (
    header_facts,
    motion_facts,
    program_for_blocks,
    segment_time_ms,
    timing_facts,
    two_axis_facts,
)
from tpkern.plugin.dialects import (
    NCDialect,
    NCOptions,
    machine_profile_axes,
    machine_program,
    program_feeds,
    signless_zero,
)
from tpkern.types import PathSummary, ToolPath

PROGRAM_NUMBER = 1
RETRACT_MM = 1.0           # height of the approach and retract above the section's ends, mm
TM_DECIMALS = 6            # an X-Z move's time, ms: 1 ns
LINES_PER_WRITE = 50_000    # lines formatted per string operation
# a timed PVT move's time, ms: 1 ps (at 0.2 ms moves 1 ns would put ~100 deg/s^2 of
# rounding into what a reader differentiates from the positions and times)
TIME_DECIMALS = 9


class PowerPMAC(NCDialect):
    name = "power-pmac"
    description = ("Power PMAC motion program: spline{t} cutting section (pre-compensated "
                   "B-spline), X Z C per line")
    suffix = ".pmc"
    comment_prefix = "//"
    trajectory = "bspline"
    supports_spline = True
    supports_streaming = True  # the rotary-buffer form
    # a program buffer holds about this many lines (it depends on the controller's memory
    # setup); beyond it the rotary buffer streams the same moves
    program_buffer_lines: ClassVar[Optional[int]] = 1_000_000
    streaming_form: ClassVar[Optional[str]] = "power-pmac-rotary"
    rotary = False             # subclass flag: write `open rotary` instead of a program
    supports_two_axis = True

    def write_two_axis(self, profile, summary: PathSummary, spindle: dict, stream: TextIO, *,
                       options: NCOptions) -> None:
        """X-Z in ``linear`` mode, every move timed (``tm``) so that X advances by the feed
        per revolution at the spindle's speed; the spindle's velocity mode is the machine's
        own command, named in the header, not written."""
        d = options.decimals
        x, z = machine_profile_axes(profile, summary.tool.radius, options)
        x, z = as_written(x, d), as_written(z, d)
        feeds = program_feeds(options)
        rpm = float(spindle["rpm_cap"])
        x_rate = profile.feed * rpm / 60.0  # mm/s of X
        times = np.abs(np.diff(x)) / x_rate * 1e3
        steep = times <= 0.0  # a pure Z step (none on a profile that advances in X)
        times[steep] = np.abs(np.diff(z))[steep] / feeds.plunge * 1e3
        facts = two_axis_facts(summary, profile, dict(spindle, cutting_speed=None), options)
        facts += unit_facts(options, feeds)
        facts.append(f"cut: linear moves, each with its own time tm (ms): X advances "
                     f"{profile.feed:g} mm per revolution at {rpm:g} rpm ({x_rate:.6g} mm/s) "
                     f"under any FeedTime; the shortest move takes {times.min():.4g} ms (keep "
                     "Coord[x].Ta and Ts below it, or the controller stretches the move)")
        facts.append(f"spindle: run it in velocity mode at {rpm:g} rpm with this "
                     "machine's own spindle command before the program starts (Power PMAC "
                     "has no standard one: it is set up per machine); X and Z only, no C")
        for fact in facts:
            stream.write(f"// {fact}\n")
        point = f"X%.{d}f Z%.{d}f"
        stream.write("open rotary\n" if self.rotary else f"open prog {PROGRAM_NUMBER}\n")
        stream.write("abs\nlinear\n")
        stream.write(speed_line(feeds.approach, "approach", options))
        stream.write(point % (x[0], z[0] + RETRACT_MM) + "  // approach\n")
        stream.write(speed_line(feeds.plunge, "plunge", options))
        stream.write(point % (x[0], z[0]) + "  // plunge\n")
        rows = np.column_stack([times, x[1:], z[1:]])
        line = f"tm%.{TM_DECIMALS}f " + point + "\n"
        stream.write(line * rows.shape[0] % tuple(rows.ravel().tolist()))
        stream.write(speed_line(feeds.retract, "retract", options))
        stream.write(point % (x[-1], z[-1] + RETRACT_MM) + "  // retract\n")
        stream.write("close\n")

    def move_mode(self, segment_ms: float) -> str:
        # to 1 ps, as a timed move's: the spindle's rate is the angle step over this time
        return f"spline{segment_ms:.{TIME_DECIMALS}f}"

    def move_format(self, decimals: int) -> str:
        return f"X%.{decimals}f Z%.{decimals}f C%.{decimals}f\n"

    def write(self, path: ToolPath, stream: TextIO, *, options: NCOptions) -> None:
        self.write_stream(path.summary(), [path], stream, options=options)

    def write_stream(self, summary: PathSummary, blocks: Iterable[ToolPath], stream: TextIO, *,
                     options: NCOptions) -> None:
        d = options.decimals
        program = program_for_blocks(summary, blocks, self, options)
        positions, velocities = machine_program(program, summary.tool.radius, options)
        if velocities is not None:  # units per FeedTime, as the controller reads them
            per_feed_time = feed_time_ms(options) / 1000.0
            velocities = tuple(signless_zero(v * per_feed_time, d) for v in velocities)
        columns = list(positions) if velocities is None else [
            v for pair in zip(positions, velocities) for v in pair]
        line = self.move_format(d)
        if program.durations is not None:  # a timed PVT program: each move its own time
            durations = np.concatenate([[0.0], np.round(program.durations * 1e3, TIME_DECIMALS)])
            columns = [durations] + columns
            line = f"pvt%.{TIME_DECIMALS}f " + line
        table = np.column_stack(columns)
        point = f"X%.{d}f Z%.{d}f C%.{d}f"
        x0, z0, c0 = (float(v[0]) for v in positions)
        x1, z1, c1 = (float(v[-1]) for v in positions)
        timed = program.timing is not None
        feeds = program_feeds(options)
        for fact in header_facts(summary, options) + motion_facts(
                program.trajectory, program.precompensate,
                0 if timed else program.lead_points) + timing_facts(program) + unit_facts(
                    options, feeds):
            stream.write(f"// {fact}\n")
        stream.write("open rotary\n" if self.rotary else f"open prog {PROGRAM_NUMBER}\n")
        stream.write("abs\nlinear\n")
        stream.write(speed_line(feeds.approach, "approach", options))
        stream.write(point % (x0, z0 + RETRACT_MM, c0) + "  // approach\n")
        stream.write(speed_line(feeds.plunge, "plunge", options))
        stream.write(point % (x0, z0, c0) + "  // plunge\n")
        segment_ms = program.segment_s * 1e3 if timed else segment_time_ms(summary, options)
        if program.durations is None:
            stream.write(self.move_mode(segment_ms) + "\n")
        for start in range(1, table.shape[0], LINES_PER_WRITE):
            rows = table[start:start + LINES_PER_WRITE]
            stream.write(line * rows.shape[0] % tuple(rows.ravel().tolist()))
        stream.write("linear\n")
        stream.write(speed_line(feeds.retract, "retract", options))
        stream.write(point % (x1, z1 + RETRACT_MM, c1) + "  // retract\n")
        stream.write("close\n")


def feed_time_ms(options: NCOptions) -> float:
    """The Coord[x].FeedTime (ms) the program is written for: the machine profile's, else
    the controller's as delivered."""
    machine = options.machine
    return machine.feed_time_ms if machine is not None else DEFAULT_FEED_TIME_MS


def speed_line(mm_per_s: float, move: str, options: NCOptions) -> str:
    """``F`` for a linear move at ``mm_per_s``, in units per FeedTime."""
    value = mm_per_s * feed_time_ms(options) / 1000.0
    return f"F{value:.6g}  // {move} at {mm_per_s:g} mm/s\n"


def unit_facts(options: NCOptions, feeds: MoveFeeds) -> list[str]:
    """Header lines that say in which units the controller must read the program."""
    feed_time = feed_time_ms(options)
    per = "second" if feed_time == 1000.0 else f"{feed_time:g} ms"
    return [f"controller units: F and PVT velocities in mm (deg) per Coord[x].FeedTime = "
            f"{feed_time:g} ms, i.e. per {per}; tm, pvt and spline times in ms. Check "
            "Coord[x].FeedTime on this controller before running: under another FeedTime "
            "every F and velocity means another speed (set [controller] feed_time_ms in "
            "the machine profile)",
            f"feeds: approach {feeds.approach:g} mm/s, plunge {feeds.plunge:g} mm/s, retract "
            f"{feeds.retract:g} mm/s (the machine profile's [feeds])"]


class PowerPMACRotary(PowerPMAC):
    name = "power-pmac-rotary"
    description = "Power PMAC rotary-buffer program (open rotary), for paths beyond a buffer"
    rotary = True
    program_buffer_lines = None  # it streams
    streaming_form = None


class PowerPMACPVT(PowerPMAC):
    name = "power-pmac-pvt"
    description = ("Power PMAC PVT program: pvt{t}, X{x}:{v} Z{z}:{v} C{c}:{v} per line "
                   "(C2 path through every point)")
    trajectory = "hermite"
    supports_spline = False
    streaming_form = None  # no PVT form of the rotary buffer here

    def move_mode(self, segment_ms: float) -> str:
        return f"pvt{segment_ms:.{TIME_DECIMALS}f}"

    def move_format(self, decimals: int) -> str:
        return (f"X%.{decimals}f:%.{decimals}f Z%.{decimals}f:%.{decimals}f "
                f"C%.{decimals}f:%.{decimals}f\n")


@hookimpl
def register_nc_dialects():
    return [PowerPMAC, PowerPMACRotary, PowerPMACPVT]
