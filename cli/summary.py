"""The summary lines commands print on stderr: one for every run, tiled or in memory."""
from __future__ import annotations

from typing import Optional

from rich.markup import escape

from ._common import err_console


def plain(value: float, decimals: int = 6) -> str:
    """A number to ``decimals``, never "-0.000000"."""
    return f"{round(float(value), decimals) + 0.0:.{decimals}f}"


def say(line: str) -> None:
    err_console.print(line, highlight=False)


def warn(line: str, kind: str = "warning") -> None:
    err_console.print(f"[bold yellow]{kind}:[/] {escape(line)}", highlight=False)


def print_run(result, quiet: bool = False, tolerance: Optional[float] = None) -> None:
    """What a tool-path run read, did and wrote (:class:`tpkern.pipeline.run.ToolpathResult`)."""
    for line in result.notes:
        warn(line, "note")
    for line in result.findings:
        warn(line)
    if quiet:
        return
    for line in result.info:
        say(line)
    s, spiral = result.summary.stats, result.summary.spiral
    say(f"points read {s.points_read:,}, dropped (NaN/inf) {s.points_dropped:,}; "
        f"{s.interp} from {s.normals} normals" + tiles_line(s.tiles))
    say(f"spiral {s.spiral_points:,} points, r_out {spiral.r_out:.6f} mm (cloud covers "
        f"{s.covered_radius:.6f} mm)" + (f"; Z (tool tip) {plain(result.path.Z.min())} ... "
                                         f"{plain(result.path.Z.max())} mm" if result.path else "")
        + f"; wrote {result.out}")
    seconds = {k: v for k, v in result.seconds.items() if k != "total"}
    say("seconds: " + ", ".join(f"{k} {v:.2f}" for k, v in seconds.items())
        + f"; total {result.seconds['total']:.2f}")
    if result.roughness:
        say(result.roughness)
    if result.execution:
        print_execution(result.execution, tolerance)
        for line in (result.execution.get("passes") or {}).get("lines", []):
            say(line)
        if result.execution.get("passes"):
            passes = result.execution["passes"]
            say(f"{len(passes['passes'])} passes, {passes['total_s']:.1f} s, "
                f"{passes['removed_mm3']:.4g} mm^3 removed; wrote "
                + ", ".join(passes["files"]))


def tiles_line(tiles: Optional[dict]) -> str:
    if not tiles:
        return ""
    resumed = tiles["resumed"]
    return (f"; tiles {tiles['tiles'][0]} (normals) and {tiles['tiles'][1]} (heights) on "
            f"{tiles['scheduler']}, largest tool-center shift {tiles['largest_shift_mm']:.6f} mm"
            + (f", resumed with {resumed['normals']} + {resumed['heights']} done"
               if resumed["normals"] or resumed["heights"] else ""))


def print_execution(report: dict, tolerance: Optional[float] = None) -> None:
    """The summary lines of what the machine will cut."""
    from tpkern.controller.machine import describe
    from tpkern.controller.trajectory import advice, describe_motion

    if report.get("two_axis"):
        spindle, variation = report["spindle"], report["variation"]
        css = spindle.get("cutting_speed")
        say(f"two-axis program ({report['dialect']}): X and Z only, the spindle in velocity "
            f"mode at " + (f"{css:g} m/min up to {spindle['rpm_cap']:g} rpm" if css else
                           f"{spindle['rpm_cap']:g} rpm")
            + (f" ({spindle['rpm_source']})" if spindle.get("rpm_source") else "")
            + f"; {report['program_points']:,} profile points, chord within "
            f"{report['chord_nm']:.3g} nm; cycle {report['cycle_s']:.1f} s")
        say(f"rotationally symmetric: the heights vary by at most {variation['max_nm']:.3g} nm "
            f"around a ring (largest at radius {variation['radius_mm']:.4f} mm)")
        return
    e = report["predicted_executed"]
    step = f"angle step {report['angle_step']:.4g} deg"
    if report.get("max_arc_length"):
        step += f", arc <= {report['max_arc_length'] * 1e3:.4g} um"
    say(f"executed as {report['dialect']} "
        f"({describe_motion(report['trajectory'], report['precompensate'])}): e_max "
        f"{e['e_max']:.3g} nm, e_mean {e['e_mean']:.3g} nm (predicted over the cut, "
        f"{report['decimals']} decimals"
        + (f", budget {tolerance:g} nm" if tolerance is not None else "")
        + f"); {report['program_points']:,} program points, {step}"
        + (f"; cycle {report['cycle_s']:.1f} s" if report.get("cycle_s") else ""))
    for line in describe(report["dynamics"]) if "dynamics" in report else []:
        say(line)
    for line in report["warnings"]:
        warn(line)
    for line in report.get("notes", []):
        warn(line, "note")
    for line in advice(report["trajectory"], report["precompensate"], e["e_max"], tolerance):
        warn(line, "note")
