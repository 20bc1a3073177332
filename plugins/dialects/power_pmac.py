"""Power PMAC motion programs (Delta Tau / Omron), as on many diamond-turning lathes.

Layout: ``//`` header comments, ``open prog N`` (or ``open rotary`` for programs larger than
a program buffer), ``abs``, a ``linear`` approach above the start and a plunge at a feed, the
cutting section in ``spline{t}`` mode with t the segment time in ms (angle step / spindle
speed), one ``X.. Z.. C..`` line per point, a ``linear`` retract, ``close``.
"""
from __future__ import annotations

from typing import Iterable, TextIO

import numpy as np

from tpkern import hookimpl
from tpkern.dialects import NCDialect, NCOptions, machine_axes
from tpkern.nc import header_facts, segment_time_ms
from tpkern.types import PathSummary, ToolPath

PROGRAM_NUMBER = 1
RETRACT_MM = 1.0           # height of the approach and retract above the path, mm
APPROACH_FEED_MM_MIN = 50.0
LINES_PER_WRITE = 50_000    # lines formatted per string operation


class PowerPMAC(NCDialect):
    name = "power-pmac"
    description = "Power PMAC motion program: spline{t} cutting section, X Z C per line"
    suffix = ".pmc"
    comment_prefix = "//"
    supports_spline = True
    supports_streaming = True  # the rotary-buffer form
    rotary = False             # subclass flag: write `open rotary` instead of a program

    def write(self, path: ToolPath, stream: TextIO, *, options: NCOptions) -> None:
        self.write_stream(path.summary(), [path], stream, options=options)

    def write_stream(self, summary: PathSummary, blocks: Iterable[ToolPath], stream: TextIO, *,
                     options: NCOptions) -> None:
        d = options.decimals
        line = f"X%.{d}f Z%.{d}f C%.{d}f\n"
        x0, z0, c0 = (float(v[0]) for v in machine_axes(summary.first, options))
        x1, z1, c1 = (float(v[0]) for v in machine_axes(summary.last, options))
        for fact in header_facts(summary, options):
            stream.write(f"// {fact}\n")
        stream.write("open rotary\n" if self.rotary else f"open prog {PROGRAM_NUMBER}\n")
        stream.write("abs\nlinear\n")
        stream.write(f"F{APPROACH_FEED_MM_MIN:g}\n")
        stream.write((line % (x0, z0 + RETRACT_MM, c0)).replace("\n", "  // approach\n"))
        stream.write((line % (x0, z0, c0)).replace("\n", "  // plunge\n"))
        stream.write(f"spline{segment_time_ms(summary, options):.4f}\n")
        for part in blocks:
            x, z, c = machine_axes(part, options)
            for start in range(0, len(x), LINES_PER_WRITE):
                rows = np.column_stack([x, z, c])[start:start + LINES_PER_WRITE]
                stream.write(line * rows.shape[0] % tuple(rows.ravel().tolist()))
        stream.write("linear\n")
        stream.write((line % (x1, z1 + RETRACT_MM, c1)).replace("\n", "  // retract\n"))
        stream.write("close\n")


class PowerPMACRotary(PowerPMAC):
    name = "power-pmac-rotary"
    description = "Power PMAC rotary-buffer program (open rotary), for paths beyond a buffer"
    rotary = True


@hookimpl
def register_nc_dialects():
    return [PowerPMAC, PowerPMACRotary]
