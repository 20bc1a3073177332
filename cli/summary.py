"""The summary lines commands print on stderr: one for every run, tiled or in memory."""
from __future__ import annotations

from typing import Optional

from rich.markup import escape

from ._common import err_console


def plain(value: float, decimals: int = 6) -> str:
    """A number to ``decimals``, never "-0.000000"."""
    return f"{round(float(value), decimals) + 0.0:.{decimals}f}"


def signed(value: float, decimals: int = 3) -> str:
    """A number with its sign, to ``decimals``, never "-0.000"."""
    return f"{round(float(value), decimals) + 0.0:+.{decimals}f}"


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
    """The summary lines of what the machine will cut (the pages show the same lines:
    tpkern.io.nc.execution_lines)."""
    from tpkern.io.nc import execution_lines

    for kind, line in execution_lines(report, tolerance):
        if kind == "fact":
            say(line)
        else:
            warn(line, kind)
