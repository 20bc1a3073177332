"""tpkern export: a tool path to an NC program."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from tpkern.io.nc import export_program
from tpkern.pages.paths import write_export_page
from tpkern.plugin.registry import get_registry
from tpkern.tool.tool_set import parse_tool_offset

from ._common import err_console, handle_errors
from .options import (
    CSignOpt,
    CsvRakeOpt,
    CsvToolOpt,
    DecimalsOpt,
    MachineOpt,
    Precompensation,
    PrecompOpt,
    RpmOpt,
    ToleranceOpt,
    ToolOffsetOpt,
    XSignOpt,
    ZOffsetOpt,
    ZReference,
    ZRefOpt,
    nc_options,
)
from .summary import print_execution


def export(
    toolpath: Annotated[Path, typer.Argument(help="Tool path written by `tpkern toolpath` "
                                             "(.csv or .zarr).")],
    dialect: Annotated[str, typer.Option(help="NC dialect; `tpkern plugins` lists them.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="NC program to write.")],
    decimals: DecimalsOpt = 6, x_sign: XSignOpt = 1, c_sign: CSignOpt = 1,
    z_reference: ZRefOpt = ZReference.tip, z_offset: ZOffsetOpt = 0.0,
    spindle_rpm: RpmOpt = None, precompensate: PrecompOpt = Precompensation.exact,
    tolerance: ToleranceOpt = None, machine: MachineOpt = None,
    strict: Annotated[bool, typer.Option(
        help="Make an excess of the machine profile an error: nothing written.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary.")] = False,
    tool_radius: CsvToolOpt = None, rake_angle: CsvRakeOpt = None,
    tool_offset: ToolOffsetOpt = None,
) -> None:
    """Write a tool path as an NC program for a controller, and say what it will cut.

    The summary predicts the executed error: the controller's motion between the points
    (straight lines, its B-spline, PVT cubics) against the path. With --tolerance the
    decimals follow the budget and a program over it is refused (the path's points are
    fixed here: `tpkern toolpath --tolerance` picks the step). A .zarr tool path records
    the dialect and options, so `tpkern simulate` cuts with the same motion.

    Example: tpkern export part_path.zarr --dialect power-pmac -o part.pmc --spindle-rpm 30
    """
    with handle_errors():
        options = nc_options(decimals, x_sign, c_sign, z_reference, z_offset, spindle_rpm,
                             toolpath, precompensate)
        report, path, written = export_program(
            toolpath, get_registry().dialect(dialect), out, options, tolerance=tolerance,
            machine=machine, strict=strict, tool_radius=tool_radius, rake_angle=rake_angle,
            tool_offset=parse_tool_offset(tool_offset))
        write_export_page(path, out, written, report,
                          [toolpath] + ([machine] if machine else []))  # beside the program
    if not quiet:
        print_execution(report, tolerance)
    err_console.print(f"wrote {len(path):,} points as {dialect} to {out}", highlight=False)
