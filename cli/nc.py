"""tpkern export: a tool path to an NC program; the NC options shared with `toolpath`."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from typing import Optional

from enum import Enum

from rich.markup import escape

from tpkern.errors import CutCheckError, ToolpathParameterError
from tpkern.io import read_toolpath
from tpkern.nc import execution_report, write_program
from tpkern.registry import get_registry
from tpkern.trajectory import PRECOMPENSATIONS

from ._common import err_console, handle_errors, nc_options_from

DecimalsOpt = Annotated[int, typer.Option(help="Decimals of X, Z (mm) and C (deg): 6 = 1 nm.")]
XSignOpt = Annotated[int, typer.Option(help="Sign of X on the machine: 1 or -1.")]
CSignOpt = Annotated[int, typer.Option(help="Sign of C on the machine: 1 or -1 (vendors "
                                       "differ; some flip C and X together).")]
ZRefOpt = Annotated[str, typer.Option(help="Z of the program: tip (center - r_T) or center.")]
ZOffsetOpt = Annotated[float, typer.Option(help="Added to every Z, mm (machine Z zero).")]
RpmOpt = Annotated[float, typer.Option(help="Spindle speed, rev/min: sets segment times.")]


class Precompensation(str, Enum):
    exact = "exact"
    three_point = "3pt"
    none = "none"


assert tuple(p.value for p in Precompensation) == PRECOMPENSATIONS


PrecompOpt = Annotated[Precompensation, typer.Option(
    help="For spline dialects (power-pmac): the controller runs a B-spline that passes inside "
         "the points (~880 nm on a 10 mm freeform at 1 deg). exact: program the points whose "
         "way points equal the path (0.3 nm there); 3pt: the local (-1, 8, -1)/6 filter; "
         "none: the path's points as they are.")]
ToleranceOpt = Annotated[Optional[float], typer.Option(
    help="Executed-error budget, nm: what the controller cuts between the points may differ "
         "from the exact path by at most this. Picks the angle step and arc limit (never "
         "coarser than --angle-step / --max-arc) and the decimals; the summary prints the "
         "predicted figures.", show_default=False)]
CsvToolOpt = Annotated[Optional[float], typer.Option(
    "--tool-radius", help="Nose radius, mm, for a CSV tool path that does not record its tool "
    "(written by another program or an older tpkern); tpkern's own files say it.",
    show_default=False)]
CsvRakeOpt = Annotated[Optional[float], typer.Option(
    "--rake-angle", help="Rake angle, degrees, with --tool-radius (default 0).",
    show_default=False)]
MachineOpt = Annotated[Optional[Path], typer.Option(
    help="Machine profile (TOML: per-axis velocity, acceleration, jerk, bandwidth; spindle "
         "rpm range): report the program's peaks against it and the highest spindle speed "
         "within it. Example with placeholder limits: tpkern/data/machine-example.toml.",
    show_default=False)]


def check_tolerance(report: dict, tolerance: Optional[float], out) -> None:
    """Refuse a program whose predicted executed error exceeds the budget."""
    e = report["predicted_executed"]["e_max"]
    if tolerance is not None and e > tolerance:
        raise ToolpathParameterError(
            f"{out}: the {report['dialect']} program would cut {e:.3g} nm off the path, over the "
            f"{tolerance:g} nm budget (nothing written); compute the path with "
            f"`tpkern toolpath ... --dialect {report['dialect']} --tolerance {tolerance:g}`, "
            "which picks the step")


def check_strict(report: dict, strict: bool) -> None:
    excess = (report.get("dynamics") or {}).get("excess") or []
    if strict and excess:
        raise CutCheckError("the program exceeds the machine profile: " + "; ".join(excess)
                            + " (--strict: nothing written)")


def print_execution(report: dict, tolerance: Optional[float] = None) -> None:
    """The summary lines of what the machine will cut."""
    from tpkern.machine import describe

    e = report["predicted_executed"]
    how = {"linear": "straight lines", "bspline": f"B-spline, pre-compensation "
           f"{report['precompensate']}", "hermite": "PVT cubics"}[report["trajectory"]]
    step = f"angle step {report['angle_step']:.4g} deg"
    if report.get("max_arc_length"):
        step += f", arc <= {report['max_arc_length'] * 1e3:.4g} um"
    err_console.print(
        f"executed as {report['dialect']} ({how}): e_max {e['e_max']:.3g} nm, e_mean "
        f"{e['e_mean']:.3g} nm (predicted over the cut, {report['decimals']} decimals"
        + (f", budget {tolerance:g} nm" if tolerance is not None else "")
        + f"); {report['program_points']:,} program points, {step}", highlight=False)
    if "dynamics" in report:
        for line in describe(report["dynamics"]):
            err_console.print(line, highlight=False)
    for line in report["warnings"]:
        err_console.print(f"[bold yellow]warning:[/] {escape(line)}", highlight=False)
    if tolerance is None and e["e_max"] > 1.0:
        err_console.print(
            f"[bold yellow]note:[/] the controller will cut up to {e['e_max']:.3g} nm off the "
            "path between the points; give --tolerance NM to pick a step that keeps within a "
            "budget" + (", or --precompensate exact" if report["precompensate"] == "none"
                        and report["trajectory"] == "bspline" else ""), highlight=False)


def load_profile(machine: Optional[Path]):
    from tpkern.machine import read_profile

    return read_profile(machine) if machine else None


def export(
    toolpath: Annotated[Path, typer.Argument(help="Tool path written by `tpkern toolpath` "
                                             "(.csv or .zarr).")],
    dialect: Annotated[str, typer.Option(help="NC dialect; `tpkern plugins` lists them.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="NC program to write.")],
    decimals: DecimalsOpt = 6, x_sign: XSignOpt = 1, c_sign: CSignOpt = 1,
    z_reference: ZRefOpt = "tip", z_offset: ZOffsetOpt = 0.0, spindle_rpm: RpmOpt = 20.0,
    precompensate: PrecompOpt = Precompensation.exact,
    tolerance: ToleranceOpt = None,
    machine: MachineOpt = None,
    strict: Annotated[bool, typer.Option(
        help="Make an excess of the machine profile an error: nothing written.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary.")] = False,
    tool_radius: CsvToolOpt = None,
    rake_angle: CsvRakeOpt = None,
) -> None:
    """Write a tool path as an NC program for a controller, and say what it will cut.

    The summary predicts the executed error: the controller's motion between the points
    (straight lines, its B-spline, PVT cubics) against the path. With --tolerance the
    decimals follow the budget and a program over it is refused (the path's points are
    fixed here: `tpkern toolpath --tolerance` picks the step). A .zarr tool path records
    the dialect and options, so `tpkern simulate` cuts with the same motion.

    Example: tpkern export part_path.zarr --dialect power-pmac -o part.pmc --spindle-rpm 30
    """
    from tpkern.tolerance import decimals_for

    with handle_errors():
        writer = get_registry().dialect(dialect)
        path = read_toolpath(toolpath, tool_radius, rake_angle)
        if tolerance is not None:
            decimals = decimals_for(tolerance, decimals)
        options = nc_options_from(decimals, x_sign, c_sign, z_reference, z_offset,
                                  spindle_rpm, str(toolpath), Precompensation(precompensate).value)
        report = execution_report(path, writer, options, load_profile(machine))
        check_tolerance(report, tolerance, out)
        check_strict(report, strict)
        write_program(path, writer, out, options)
        record_program(toolpath, out, options, report)
    if not quiet:
        print_execution(report, tolerance)
    err_console.print(f"wrote {len(path):,} points as {dialect} to {out}", highlight=False)


def record_program(toolpath: Path, out: Path, options, report: dict) -> None:
    """Note in a .zarr tool path which dialect and options wrote a program from it."""
    from tpkern.store import record_program as record

    if toolpath.suffix.lower() == ".zarr":
        record(toolpath, program_record(out, options, report))


def program_record(out: Path, options, report: dict) -> dict:
    import dataclasses

    return {"file": str(out), "dialect": report["dialect"],
            "options": dataclasses.asdict(options),
            "predicted_executed": report["predicted_executed"]}
