"""tpkern loop init / add / next / status: a corrective loop kept in one folder."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from tpkern.tool.tool_set import parse_tool_offset

from ._common import handle_errors, progress_bar
from .options import ToolOffsetOpt
from .summary import say, signed

loop_app = typer.Typer(
    help="A corrective loop in one folder: every pass's program, measurements, registration, "
         "gains by band and report; the correction always against the original nominal.",
    no_args_is_help=True)


@loop_app.command("init")
def init(
    nominal: Annotated[Path, typer.Argument(help="The nominal cloud, a height map (gridded).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="The loop folder to create.")],
    dialect: Annotated[str, typer.Option(help="NC dialect of every pass's program.")] = "gcode",
    tool_radius: Annotated[float, typer.Option(help="Nose radius, mm.")] = 1.0,
    rake_angle: Annotated[float, typer.Option(help="Rake angle, degrees.")] = 0.0,
    r_out: Annotated[Optional[float], typer.Option(
        help="Outer radius of the spiral, mm (default: what the cloud covers).")] = None,
    feed: Annotated[float, typer.Option(help="Radial feed per turn, mm.")] = 0.01,
    angle_step: Annotated[float, typer.Option(help="Spindle angle per point, degrees.")] = 1.0,
    decimals: Annotated[int, typer.Option(help="Decimals of X and Z in the programs.")] = 6,
    cutoff: Annotated[float, typer.Option(help="Filter cut-off wavelength lc, mm.")] = 0.8,
    filter: Annotated[str, typer.Option(help="robust, gaussian or none.")] = "robust",
    gain: Annotated[float, typer.Option(help="The largest gain any band may take.")] = 1.0,
    repeatability: Annotated[Optional[float], typer.Option(
        help="The machine's repeatability, nm RMS (parts cut with one program differ by "
             "sqrt 2 of it): what a pass of one measurement needs before the loop has "
             "measured its own.")] = None,
    machine: Annotated[Optional[Path], typer.Option(
        help="Machine profile (TOML): every pass's program timed within it, its cycle time "
             "in the pass's report (copied into the loop folder).")] = None,
    tolerance: Annotated[Optional[float], typer.Option(
        help="Executed-error budget between the points, nm: picks the angle step and the "
             "decimals, as `tpkern toolpath --tolerance` does.")] = None,
    axes: Annotated[str, typer.Option(
        help="xzc (three axes), xz (X-Z, the spindle in velocity mode) or auto (X-Z where "
             "the part is rotationally symmetric), as `tpkern toolpath --axes`.")] = "auto",
    tool_offset: ToolOffsetOpt = None,
) -> None:
    """Start a loop: the nominal kept, and pass 0's program cut from it.

    Example: tpkern loop init part.zarr -o part-loop --dialect power-pmac --tool-radius 0.5
    """
    with handle_errors():
        from tpkern.correction.loop_folder import init_loop

        options = {"dialect": dialect, "tool_radius": tool_radius, "rake_angle": rake_angle,
                   "r_out": r_out, "feed": feed, "angle_step": angle_step, "decimals": decimals,
                   "cutoff": cutoff, "filter": filter, "order": 2, "gain": gain,
                   "repeatability_nm": repeatability, "tolerance": tolerance, "axes": axes}
        offset = parse_tool_offset(tool_offset)
        if offset is not None:
            options["tool_offset"] = [offset.check(tool_radius).dx, offset.dh]
        init_loop(nominal, out, options, machine)
        say(f"{out}: loop started; cut pass-00's program, then `tpkern loop add {out} "
            "MEASURED...`")


@loop_app.command("add")
def add(
    loop: Annotated[Path, typer.Argument(help="The loop folder.")],
    measured: Annotated[list[Path], typer.Argument(
        help="Measurements of the last pass's parts (cut with its program).")],
) -> None:
    """Add the last pass's measurements (copied into the folder as they are)."""
    with handle_errors():
        from tpkern.correction.loop_folder import add_measurements, pass_name

        manifest = add_measurements(loop, [Path(m) for m in measured])
        last = manifest["passes"][-1]
        say(f"{loop / pass_name(last['number'])}: {len(last['measured'])} measurement(s); "
            f"`tpkern loop next {loop}` makes the next program")


@loop_app.command("next")
def next_(loop: Annotated[Path, typer.Argument(help="The loop folder.")],
          tool_offset: ToolOffsetOpt = None) -> None:
    """The next pass: gains by band from what repeats, the correction, the program, a report
    (with the tool set the parts show: `tpkern toolset`). --tool-offset: this pass's program
    and the next ones' for a tool known to be off (kept in the loop)."""
    with handle_errors():
        from tpkern.correction.loop_folder import next_pass, pass_name, set_tool_offset
        from tpkern.pages.errors import loop_page

        if tool_offset is not None:
            set_tool_offset(loop, parse_tool_offset(tool_offset))
        from tpkern.pages.loop import loop_overview

        with progress_bar() as progress:  # LOOP/report.html: every pass in one page
            report = next_pass(loop, page=loop_page, progress=progress, overview=loop_overview)
        gains = report["gains"]
        say(f"{loop / pass_name(report['number'])}: measured "
            f"{report['measured_rms_nm']:.2f} nm RMS in band, floor "
            f"{gains['floor_rms_nm']:.2f} nm, gains "
            + ", ".join(f"{b['gain']:.2f}" for b in gains["bands"])
            + f"; program {report['program']['file']}"
            + (" (X-Z)" if report["program"].get("axes") == "xz" else "")
            + (f", cycle {report['program']['cycle_s']:.1f} s"
               if report["program"].get("cycle_s") is not None else "")
            + ("; FLAGGED: worse than predicted, next gain lowered" if report["flagged"] else ""))
        tool_set = report.get("tool_set") or {}
        if tool_set.get("dx_um") is not None:
            say(f"tool set: dx {signed(tool_set['dx_um'])} +/- {tool_set['dx_sigma_um']:.3f} um"
                + (f", dh {signed(tool_set['dh_um'])} +/- {tool_set['dh_sigma_um']:.3f} um"
                   if tool_set.get("dh_um") is not None else "")
                + " (`tpkern toolset` for the correction)")


@loop_app.command("status")
def status(loop: Annotated[Path, typer.Argument(help="The loop folder.")],
           html: Annotated[bool, typer.Option(
               "--html", help="Write LOOP/report.html: every pass in one page (the trend, "
                              "the gains by band, registration and tool set pass by pass, "
                              "links to each pass's page). `loop next` keeps it up to "
                              "date.")] = False) -> None:
    """The passes so far, every file checked against the loop's record."""
    with handle_errors():
        from tpkern.correction.loop_folder import read_loop

        manifest = read_loop(loop)
        if html:
            from tpkern.pages.loop import loop_overview

            say(f"wrote {loop_overview(loop)}")
        for row in manifest.get("trend", []):
            say(f"pass {row['pass']}: measured {row['measured_rms_nm']:.2f} nm, floor "
                f"{row['floor_rms_nm']:.2f} nm, next predicted "
                f"{row['predicted_next_rms_nm']:.2f} nm")
        last = manifest["passes"][-1]
        say(f"pass {last['number']}: {len(last['measured'])} measurement(s); all files as written")
