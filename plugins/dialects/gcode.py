"""Generic RS-274 G-code for a lathe with a C axis.

Modal header (G90 absolute, G21 mm, G18 ZX plane), a rapid above the start and a G01 plunge,
then the cut as one ``G01 X.. Z.. C.. F..`` block per point, a G01 retract, parenthesis
comments, ``M30``. F as RS-274/NGC defines it (LinuxCNC's reading):

- G93 inverse time (the default): F = 1 / the block's minutes, on every G01 block, so every
  segment takes the spindle's time;
- G94 units per minute: F is the speed of the block's X-Z motion in mm/min, the rotary C
  moving along to end with it (only a block where X and Z stand still reads F in deg/min),
  so each block's F is its own X-Z length over its time;
- G95 units per revolution (X-Z programs, the spindle in velocity mode): F is the feed along
  the block's X-Z line per revolution, so each block's F is the radial feed times its length
  over its X travel: X advances by the feed every revolution however Z moves along.

The plunge and the retract run under G94 at the machine profile's ``[feeds]`` (mm/min).
"""
from __future__ import annotations

from typing import Iterable, TextIO

import numpy as np

from tpkern import hookimpl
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
    machine_axes,
    machine_profile_axes,
    machine_program,
    program_feeds,
)
from tpkern.types import PathSummary, ToolPath

RETRACT_MM = 1.0
LINES_PER_WRITE = 50_000  # lines formatted per string operation
FEED_DIGITS = 10  # significant digits of a block's own F (G93, G94 and G95 alike)
# LinuxCNC's interpreter raises a G93 block's rate (its X-Z length x F) below this many
# mm/min to it (interp_inverse.cc: rate = MAX(0.1, length * F)), so such a block runs faster
LINUXCNC_INVERSE_TIME_FLOOR = 0.1
G94_NOTE = ("G94 as RS-274/NGC (LinuxCNC) reads it: F is the X-Z speed and C moves along; a "
            "controller that folds C's degrees into the feed's vector reads another speed: "
            "write the gcode dialect (G93) for it")


def comment_text(text: str) -> str:
    """Text safe inside a ( ) comment: no nested parentheses, and none of the characters
    that end a block or a program on common controllers (';' on ISO/Fanuc-style ones, '%')."""
    return (text.replace("(", "[").replace(")", "]").replace(";", ",")
            .replace("%", " percent"))


class GCode(NCDialect):
    name = "gcode"
    description = "Generic RS-274 G-code: G93 inverse-time G01 X Z C blocks, M30"
    suffix = ".nc"
    comment_prefix = "("
    trajectory = "linear"
    supports_inverse_time = True
    supports_two_axis = True
    inverse_time = True  # subclass flag: G94 units-per-minute instead

    def write_two_axis(self, profile, summary: PathSummary, spindle: dict, stream: TextIO, *,
                       options: NCOptions) -> None:
        """X-Z: G8 (X is the radius), G96 constant surface speed under a D rpm cap (or G97
        constant rpm), G95 feed per revolution, G01 X Z through the profile."""
        d = options.decimals
        x, z = machine_profile_axes(profile, summary.tool.radius, options)
        x, z = as_written(x, d), as_written(z, d)
        feeds = program_feeds(options)
        facts = two_axis_facts(summary, profile, spindle, options) + unit_facts(feeds) + [
            f"cut: G95, each block's F the feed along its X-Z line (mm/rev), so X advances "
            f"{profile.feed:g} mm per revolution"]
        for fact in facts:
            stream.write(f"({comment_text(fact)})\n")
        stream.write("G18 G21 G90 G8 (ZX plane, mm, absolute, X is the radius)\n")
        cap, css = spindle["rpm_cap"], spindle.get("cutting_speed")
        if css:
            stream.write(f"G96 D{cap:g} S{css:g} M3 (constant surface speed, m/min)\n")
        else:
            stream.write(f"G97 S{cap:g} M3 (constant spindle speed, rpm)\n")
        stream.write(f"G00 X{x[0]:.{d}f} Z{z[0] + RETRACT_MM:.{d}f}\n")
        stream.write(feed_block(f"Z{z[0]:.{d}f}", feeds.plunge, "plunge"))
        dx, dz = np.abs(np.diff(x)), np.abs(np.diff(z))
        with np.errstate(divide="ignore", invalid="ignore"):
            per_rev = np.where(dx > 0, profile.feed * np.hypot(dx, dz) / dx, profile.feed)
        stream.write("G95 (feed per revolution, mm/rev)\n")
        line = f"G01 X%.{d}f Z%.{d}f F%.{FEED_DIGITS}g\n"
        rows = np.column_stack([x[1:], z[1:], per_rev])
        stream.write(line * rows.shape[0] % tuple(rows.ravel().tolist()))
        stream.write(feed_block(f"Z{z[-1] + RETRACT_MM:.{d}f}", feeds.retract, "retract"))
        stream.write("M5\nM30\n")

    def write(self, path: ToolPath, stream: TextIO, *, options: NCOptions) -> None:
        self.write_stream(path.summary(), [path], stream, options=options)

    def write_stream(self, summary: PathSummary, blocks: Iterable[ToolPath], stream: TextIO, *,
                     options: NCOptions) -> None:
        if options.timed:
            self.write_timed(summary, blocks, stream, options)
            return
        d = options.decimals
        x0, z0, c0 = (float(v[0]) for v in machine_axes(summary.first, options))
        z1 = float(machine_axes(summary.last, options)[1][0])
        feeds = program_feeds(options)
        facts = header_facts(summary, options) + motion_facts(self.trajectory) + unit_facts(feeds)
        if not self.inverse_time:
            facts.append(G94_NOTE)
        for fact in facts:
            stream.write(f"({comment_text(fact)})\n")
        stream.write("G90 G21 G18 (absolute, mm, ZX plane)\n")
        stream.write(f"G00 X{x0:.{d}f} Z{z0 + RETRACT_MM:.{d}f} C{c0:.{d}f}\n")
        stream.write(feed_block(f"Z{z0:.{d}f}", feeds.plunge, "plunge"))
        minutes = segment_time_ms(summary, options) / 60_000.0
        if self.inverse_time:
            # every block moves X by at least feed x its share of a turn: feed x rpm mm/min
            slowest = summary.spiral.feed * options.spindle_rpm
            if slowest < LINUXCNC_INVERSE_TIME_FLOOR:
                note = floor_note(slowest, "the blocks where Z stands still")
                stream.write(f"({comment_text(note)})\n")
            stream.write("G93 (inverse-time feed: F = 1 / minutes per block)\n")
            # G93 wants an F word on every G01 block (RS-274/NGC 3.5.19)
            line = f"G01 X%.{d}f Z%.{d}f C%.{d}f F{1.0 / minutes:.4f}\n"
        else:
            stream.write("G94 (F: mm/min of each block's X-Z motion, C moving along)\n")
            line = f"G01 X%.{d}f Z%.{d}f C%.{d}f F%.{FEED_DIGITS}g\n"
        before = (x0, z0, c0)
        for part in blocks:
            x, z, c = machine_axes(part, options)
            for start in range(0, len(x), LINES_PER_WRITE):
                rows = np.column_stack([x, z, c])[start:start + LINES_PER_WRITE]
                if not self.inverse_time:  # each block's X-Z length over its time
                    travel = block_travel(rows, before, d)
                    before = tuple(rows[-1])
                    rows = np.column_stack([rows, np.where(travel > 0, travel, 1.0) / minutes])
                stream.write(line * rows.shape[0] % tuple(rows.ravel().tolist()))
        stream.write(feed_block(f"Z{z1 + RETRACT_MM:.{d}f}", feeds.retract, "retract"))
        stream.write("M30\n")


    def write_timed(self, summary: PathSummary, blocks: Iterable[ToolPath], stream: TextIO,
                    options: NCOptions) -> None:
        """The schedule's section (leads and cut), every block with its own time: G93's
        inverse time, or under G94 its X-Z length over that time."""
        d = options.decimals
        program = program_for_blocks(summary, blocks, self, options)
        (x, z, c), _ = machine_program(program, summary.tool.radius, options)
        feeds = program_feeds(options)
        travel = block_travel(np.column_stack([x[1:], z[1:], c[1:]]), (x[0], z[0], c[0]), d)
        minutes = program.durations / 60.0
        facts = header_facts(summary, options) + motion_facts(self.trajectory) + \
            timing_facts(program) + unit_facts(feeds)
        if self.inverse_time:
            feed = 1.0 / minutes
            slow = int(np.count_nonzero(travel * feed < LINUXCNC_INVERSE_TIME_FLOOR))
            if slow:
                facts.append(floor_note(None, f"{slow} blocks"))
        else:
            feed = np.where(travel > 0, travel, 1.0) / minutes
            facts.append(G94_NOTE)
        for fact in facts:
            stream.write(f"({comment_text(fact)})\n")
        stream.write("G90 G21 G18 (absolute, mm, ZX plane)\n")
        stream.write(f"G00 X{x[0]:.{d}f} Z{z[0] + RETRACT_MM:.{d}f} C{c[0]:.{d}f}\n")
        stream.write(feed_block(f"Z{z[0]:.{d}f}", feeds.plunge, "plunge"))
        stream.write("G93 (inverse-time feed: F = 1 / minutes per block)\n" if self.inverse_time
                     else "G94 (F: mm/min of each block's X-Z motion, C moving along)\n")
        line = f"G01 X%.{d}f Z%.{d}f C%.{d}f F%.{FEED_DIGITS}g\n"
        table = np.column_stack([x[1:], z[1:], c[1:], feed])
        for start in range(0, table.shape[0], LINES_PER_WRITE):
            rows = table[start:start + LINES_PER_WRITE]
            stream.write(line * rows.shape[0] % tuple(rows.ravel().tolist()))
        stream.write(feed_block(f"Z{z[-1] + RETRACT_MM:.{d}f}", feeds.retract, "retract"))
        stream.write("M30\n")


def feed_block(target: str, mm_per_s: float, move: str) -> str:
    """A G01 move to ``target`` under G94 at ``mm_per_s`` (F in mm/min)."""
    return f"G94 G01 {target} F{mm_per_s * 60.0:.6g} ({move} at {mm_per_s:g} mm/s)\n"


def floor_note(slowest, which: str) -> str:
    """Where LinuxCNC would run a G93 block faster than its F asks."""
    speed = f" (X-Z speed down to {slowest:.3g} mm/min)" if slowest is not None else ""
    return (f"LinuxCNC raises an inverse-time rate below {LINUXCNC_INVERSE_TIME_FLOOR:g} "
            f"mm/min to {LINUXCNC_INVERSE_TIME_FLOOR:g}{speed}: on LinuxCNC {which} run "
            "faster than their F asks; write the gcode-g94 dialect for it")


def unit_facts(feeds) -> list:
    """Header lines that say how the controller reads the program's F words."""
    return [f"feeds: plunge {feeds.plunge:g} mm/s, retract {feeds.retract:g} mm/s, both G94 "
            "(F in mm/min; the machine profile's [feeds]); the approach is a rapid (G00)"]


def block_travel(rows: np.ndarray, before: tuple, decimals: int) -> np.ndarray:
    """What each block's F is a rate of, as RS-274 reads it: its X-Z length, or its C travel
    where X and Z stand still (from the positions as the program's decimals write them;
    ``before`` is where the first block starts)."""
    points = np.vstack([np.asarray(before, float)[None, :], rows[:, :3]])
    written = np.column_stack([as_written(points[:, k], decimals) for k in range(3)])
    step = np.diff(written, axis=0)
    length = np.hypot(step[:, 0], step[:, 1])
    return np.where(length > 0, length, np.abs(step[:, 2]))


class GCodeG94(GCode):
    name = "gcode-g94"
    description = ("Generic RS-274 G-code with G94 feed (each block's F its X-Z speed in "
                   "mm/min)")
    inverse_time = False
    supports_inverse_time = False


@hookimpl
def register_nc_dialects():
    return [GCode, GCodeG94]
