"""tpkern export: a tool path to an NC program; the NC options shared with `toolpath`."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from tpkern.io import read_toolpath
from tpkern.nc import write_program
from tpkern.registry import get_registry

from ._common import err_console, handle_errors, nc_options_from

DecimalsOpt = Annotated[int, typer.Option(help="Decimals of X, Z (mm) and C (deg): 6 = 1 nm.")]
XSignOpt = Annotated[int, typer.Option(help="Sign of X on the machine: 1 or -1.")]
CSignOpt = Annotated[int, typer.Option(help="Sign of C on the machine: 1 or -1 (vendors "
                                       "differ; some flip C and X together).")]
ZRefOpt = Annotated[str, typer.Option(help="Z of the program: tip (center - r_T) or center.")]
ZOffsetOpt = Annotated[float, typer.Option(help="Added to every Z, mm (machine Z zero).")]
RpmOpt = Annotated[float, typer.Option(help="Spindle speed, rev/min: sets segment times.")]


def export(
    toolpath: Annotated[Path, typer.Argument(help="Tool path written by `tpkern toolpath` "
                                             "(.csv or .zarr).")],
    dialect: Annotated[str, typer.Option(help="NC dialect; `tpkern plugins` lists them.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="NC program to write.")],
    decimals: DecimalsOpt = 6, x_sign: XSignOpt = 1, c_sign: CSignOpt = 1,
    z_reference: ZRefOpt = "tip", z_offset: ZOffsetOpt = 0.0, spindle_rpm: RpmOpt = 20.0,
) -> None:
    """Write a tool path as an NC program for a controller.

    Example: tpkern export part_path.zarr --dialect power-pmac -o part.pmc --spindle-rpm 30
    """
    with handle_errors():
        writer = get_registry().dialect(dialect)
        path = read_toolpath(toolpath)
        options = nc_options_from(decimals, x_sign, c_sign, z_reference, z_offset,
                                  spindle_rpm, str(toolpath))
        write_program(path, writer, out, options)
    err_console.print(f"wrote {len(path):,} points as {dialect} to {out}", highlight=False)
