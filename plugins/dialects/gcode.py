"""Generic RS-274 G-code for a lathe with a C axis.

Modal header (G90 absolute, G21 mm, G18 ZX plane), a rapid above the start and a G01 plunge,
then the cut as one ``G01 X.. Z.. C.. F..`` block per point: G93 inverse-time feed by default
(F = 1 / segment time in minutes, so every segment takes the spindle's time) or G94 (F the
spindle's speed in degrees per minute), parenthesis comments, ``M30``.
"""
from __future__ import annotations

from typing import Iterable, TextIO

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
from tpkern.plugin.dialects import (
    NCDialect,
    NCOptions,
    machine_axes,
    machine_profile_axes,
    machine_program,
)
from tpkern.types import PathSummary, ToolPath

RETRACT_MM = 1.0
APPROACH_FEED_MM_MIN = 50.0
LINES_PER_WRITE = 50_000  # lines formatted per string operation
FEED_DIGITS = 10  # significant digits of a timed block's inverse-time F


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
        for fact in two_axis_facts(summary, profile, spindle, options):
            stream.write(f"({comment_text(fact)})\n")
        stream.write("G18 G21 G90 G8 (ZX plane, mm, absolute, X is the radius)\n")
        cap, css = spindle["rpm_cap"], spindle.get("cutting_speed")
        if css:
            stream.write(f"G96 D{cap:g} S{css:g} M3 (constant surface speed, m/min)\n")
        else:
            stream.write(f"G97 S{cap:g} M3 (constant spindle speed, rpm)\n")
        stream.write(f"G00 X{x[0]:.{d}f} Z{z[0] + RETRACT_MM:.{d}f}\n")
        stream.write(f"G94 G01 Z{z[0]:.{d}f} F{APPROACH_FEED_MM_MIN:g}\n")
        stream.write(f"G95 F{profile.feed:g} (feed per revolution, mm/rev)\n")
        line = f"G01 X%.{d}f Z%.{d}f\n"
        rows = np.column_stack([x[1:], z[1:]])
        stream.write(line * rows.shape[0] % tuple(rows.ravel().tolist()))
        stream.write(f"G94 G00 Z{z[-1] + RETRACT_MM:.{d}f}\n")
        stream.write("M5\nM30\n")

    def write(self, path: ToolPath, stream: TextIO, *, options: NCOptions) -> None:
        self.write_stream(path.summary(), [path], stream, options=options)

    def write_stream(self, summary: PathSummary, blocks: Iterable[ToolPath], stream: TextIO, *,
                     options: NCOptions) -> None:
        if options.timed and self.inverse_time:
            self.write_timed(summary, blocks, stream, options)
            return
        d = options.decimals
        x0, z0, c0 = (float(v[0]) for v in machine_axes(summary.first, options))
        z1 = float(machine_axes(summary.last, options)[1][0])
        for fact in header_facts(summary, options) + motion_facts(self.trajectory):
            stream.write(f"({comment_text(fact)})\n")
        stream.write("G90 G21 G18 (absolute, mm, ZX plane)\n")
        stream.write(f"G00 X{x0:.{d}f} Z{z0 + RETRACT_MM:.{d}f} C{c0:.{d}f}\n")
        stream.write(f"G94 G01 Z{z0:.{d}f} F{APPROACH_FEED_MM_MIN:g}\n")
        minutes = segment_time_ms(summary, options) / 60_000.0
        if self.inverse_time:
            stream.write("G93 (inverse-time feed: F = 1 / minutes per block)\n")
            feed = f"{1.0 / minutes:.4f}"
        else:
            stream.write("G94 (F: spindle degrees per minute)\n")
            feed = f"{360.0 * options.spindle_rpm:.4f}"
        # G93 wants an F word on every G01 block (RS-274/NGC 3.5.19); G94 repeats it harmlessly
        line = f"G01 X%.{d}f Z%.{d}f C%.{d}f F{feed}\n"
        for part in blocks:
            x, z, c = machine_axes(part, options)
            for start in range(0, len(x), LINES_PER_WRITE):
                rows = np.column_stack([x, z, c])[start:start + LINES_PER_WRITE]
                stream.write(line * rows.shape[0] % tuple(rows.ravel().tolist()))
        stream.write(f"G94 G00 Z{z1 + RETRACT_MM:.{d}f}\n")
        stream.write("M30\n")


    def write_timed(self, summary: PathSummary, blocks: Iterable[ToolPath], stream: TextIO,
                    options: NCOptions) -> None:
        """The schedule's section (leads and cut), every block with its own inverse time."""
        d = options.decimals
        program = program_for_blocks(summary, blocks, self, options)
        (x, z, c), _ = machine_program(program, summary.tool.radius, options)
        for fact in header_facts(summary, options) + motion_facts(self.trajectory) + \
                timing_facts(program):
            stream.write(f"({comment_text(fact)})\n")
        stream.write("G90 G21 G18 (absolute, mm, ZX plane)\n")
        stream.write(f"G00 X{x[0]:.{d}f} Z{z[0] + RETRACT_MM:.{d}f} C{c[0]:.{d}f}\n")
        stream.write(f"G94 G01 Z{z[0]:.{d}f} F{APPROACH_FEED_MM_MIN:g}\n")
        stream.write("G93 (inverse-time feed: F = 1 / minutes per block)\n")
        inverse = 60.0 / program.durations
        line = f"G01 X%.{d}f Z%.{d}f C%.{d}f F%.{FEED_DIGITS}g\n"
        table = np.column_stack([x[1:], z[1:], c[1:], inverse])
        for start in range(0, table.shape[0], LINES_PER_WRITE):
            rows = table[start:start + LINES_PER_WRITE]
            stream.write(line * rows.shape[0] % tuple(rows.ravel().tolist()))
        stream.write(f"G94 G00 Z{z[-1] + RETRACT_MM:.{d}f}\n")
        stream.write("M30\n")


class GCodeG94(GCode):
    name = "gcode-g94"
    description = "Generic RS-274 G-code with G94 feed (spindle degrees per minute)"
    inverse_time = False
    supports_inverse_time = False


@hookimpl
def register_nc_dialects():
    return [GCode, GCodeG94]
