"""Power PMAC motion programs (Delta Tau / Omron), as on many diamond-turning lathes.

Layout: ``//`` header comments, ``open prog N`` (or ``open rotary`` for programs larger than
a program buffer), ``abs``, a ``linear`` approach above the section's start S_0 and a plunge
to it at a feed, the interpolated section, a ``linear`` retract, ``close``.

- ``power-pmac``: ``spline{T}`` (T the segment time in ms: angle step / spindle speed) and one
  ``X.. Z.. C..`` line per point S_1 ... S_n. The controller runs the uniform cubic B-spline of
  the points, so tpkern programs the pre-compensated points (``--precompensate``, default
  ``exact``: the way points equal the tool path) with a lead-in and lead-out
  (tpkern.controller.trajectory).
- ``power-pmac-pvt``: ``pvt{T}`` and ``X{x}:{vx} Z{z}:{vz} C{c}:{vc}`` per point: cubics through
  every point with the velocities of the C2 spline through them, in units per second
  (``Coord[x].FeedTime`` = 1000 ms, the default).
"""
from __future__ import annotations

from typing import ClassVar, Iterable, Optional, TextIO

import numpy as np

from tpkern import hookimpl
from tpkern.io.nc import (
    header_facts,
    motion_facts,
    program_for_blocks,
    segment_time_ms,
    timing_facts,
    two_axis_facts,
)
from tpkern.plugin.dialects import NCDialect, NCOptions, machine_profile_axes, machine_program
from tpkern.types import PathSummary, ToolPath

PROGRAM_NUMBER = 1
RETRACT_MM = 1.0           # height of the approach and retract above the section's ends, mm
APPROACH_FEED_MM_MIN = 50.0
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
        """X-Z in ``linear`` mode at F = feed x rpm (mm/min); the spindle's velocity mode is
        the machine's own command, named in the header, not written."""
        d = options.decimals
        x, z = machine_profile_axes(profile, summary.tool.radius, options)
        facts = two_axis_facts(summary, profile, dict(spindle, cutting_speed=None), options)
        facts.append(f"spindle: run it in velocity mode at {spindle['rpm_cap']:g} rpm with this "
                     "machine's own spindle command before the program starts (Power PMAC "
                     "has no standard one: it is set up per machine); X and Z only, no C")
        for fact in facts:
            stream.write(f"// {fact}\n")
        point = f"X%.{d}f Z%.{d}f"
        stream.write("open rotary\n" if self.rotary else f"open prog {PROGRAM_NUMBER}\n")
        stream.write("abs\nlinear\n")
        stream.write(f"F{APPROACH_FEED_MM_MIN:g}\n")
        stream.write(point % (x[0], z[0] + RETRACT_MM) + "  // approach\n")
        stream.write(point % (x[0], z[0]) + "  // plunge\n")
        stream.write(f"F{profile.feed * spindle['rpm_cap']:.6g}  // feed x rpm, mm/min\n")
        rows = np.column_stack([x[1:], z[1:]])
        stream.write((point + "\n") * rows.shape[0] % tuple(rows.ravel().tolist()))
        stream.write(point % (x[-1], z[-1] + RETRACT_MM) + "  // retract\n")
        stream.write("close\n")

    def move_mode(self, segment_ms: float) -> str:
        return f"spline{segment_ms:.4f}"

    def move_format(self, decimals: int) -> str:
        return f"X%.{decimals}f Z%.{decimals}f C%.{decimals}f\n"

    def write(self, path: ToolPath, stream: TextIO, *, options: NCOptions) -> None:
        self.write_stream(path.summary(), [path], stream, options=options)

    def write_stream(self, summary: PathSummary, blocks: Iterable[ToolPath], stream: TextIO, *,
                     options: NCOptions) -> None:
        d = options.decimals
        program = program_for_blocks(summary, blocks, self, options)
        positions, velocities = machine_program(program, summary.tool.radius, options)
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
        for fact in header_facts(summary, options) + motion_facts(
                program.trajectory, program.precompensate,
                0 if timed else program.lead_points) + timing_facts(program):
            stream.write(f"// {fact}\n")
        stream.write("open rotary\n" if self.rotary else f"open prog {PROGRAM_NUMBER}\n")
        stream.write("abs\nlinear\n")
        stream.write(f"F{APPROACH_FEED_MM_MIN:g}\n")
        stream.write(point % (x0, z0 + RETRACT_MM, c0) + "  // approach\n")
        stream.write(point % (x0, z0, c0) + "  // plunge\n")
        segment_ms = program.segment_s * 1e3 if timed else segment_time_ms(summary, options)
        if program.durations is None:
            stream.write(self.move_mode(segment_ms) + "\n")
        for start in range(1, table.shape[0], LINES_PER_WRITE):
            rows = table[start:start + LINES_PER_WRITE]
            stream.write(line * rows.shape[0] % tuple(rows.ravel().tolist()))
        stream.write("linear\n")
        stream.write(point % (x1, z1 + RETRACT_MM, c1) + "  // retract\n")
        stream.write("close\n")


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
        return f"pvt{segment_ms:.4f}"

    def move_format(self, decimals: int) -> str:
        return (f"X%.{decimals}f:%.{decimals}f Z%.{decimals}f:%.{decimals}f "
                f"C%.{decimals}f:%.{decimals}f\n")


@hookimpl
def register_nc_dialects():
    return [PowerPMAC, PowerPMACRotary, PowerPMACPVT]
