"""tpkern toolset: the tool set (δx, δh) read from a measured part."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from ._common import handle_errors
from .summary import say, signed


def toolset(
    nominal: Annotated[Path, typer.Argument(help="Nominal cloud (what the program was for).")],
    measured: Annotated[list[Path], typer.Argument(
        help="Measured map(s) of the part in its own frame (the spindle axis at x = y = 0): "
             "a map of the whole part for dx, a fine map of the centre (a white-light "
             "interferometer's or a microscope's) for the pip and |dh|.")],
    report_file: Annotated[Optional[Path], typer.Option(
        "--json", help="Keep the full record in this JSON file.")] = None,
    source: Annotated[Optional[str], typer.Option(
        help="Grid source to read the measurements with (default: by the file).")] = None,
    no_centre: Annotated[bool, typer.Option(
        "--no-centre", help="Accept maps that miss the spindle axis: dx only (no pip, no "
                            "|dh|).")] = False,
) -> None:
    """Where the tool's tip really is: dx (it passes the axis at X + dx) and dh (above or
    below centre height), each with its standard uncertainty, from the measured form.

    dx shows as a cone over the whole part (for a sphere -rho dx / R); dh as the pip, the
    uncut cylinder of radius |dh| at the centre, and on a freeform as features turned by
    dh / rho (its sign). Each parameter a map cannot show gets one line saying why.

    Then either reset the tool as the correction says, or cut the next part with the tool
    as it is: `tpkern toolpath ... --tool-offset DX,DH` (mm).

    Example: tpkern toolset nominal.zarr part.xyz centre.x3p --json toolset.json
    """
    with handle_errors():
        from tpkern.correction.toolset import fit_tool_set
        from tpkern.errors import ToolpathParameterError
        from tpkern.io.atomic import atomic_path
        from tpkern.io.files import open_cloud

        nominal_points = open_cloud(nominal).points
        maps = [(str(path), open_cloud(path, source).points) for path in measured]
        fit = fit_tool_set(nominal_points, maps)
        if not no_centre and not fit.covers_axis():
            raise ToolpathParameterError(
                f"{', '.join(name for name, _ in maps)}: no map covers the spindle axis (the "
                f"nearest point lies {fit.nearest_axis_mm():.4g} mm from it), so there is no "
                "pip and no |dh|: add a map of the centre, or give --no-centre for dx alone")
        report = fit.as_report()
        if report_file is not None:
            with atomic_path(report_file) as tmp:
                tmp.write_text(json.dumps(report, indent=2))
    say_tool_set(fit)


def say_tool_set(fit) -> None:
    """The fit in a few lines: the offsets, the centre, what no map shows, what to do."""
    if fit.dx is not None:
        say(f"dx {signed(1e3 * fit.dx, 4)} +/- {1e3 * fit.dx_sigma:.4f} um (whole map)")
    if fit.dh is not None and fit.dh_signed:
        how = "turned features" if fit.dh_tangential is not None else "whole map"
        say(f"dh {signed(1e3 * fit.dh, 4)} +/- {1e3 * fit.dh_sigma:.4f} um ({how})")
    elif fit.dh is not None:
        say(f"|dh| {1e3 * abs(fit.dh):.4f} +/- {1e3 * fit.dh_sigma:.4f} um (pip)")
    if fit.pip is not None:
        say(f"centre: a pip {fit.pip['height_um']:.3f} um tall, radius "
            f"{fit.pip['radius_um']:.3f} um ({fit.pip['map']})")
    for line in fit.refused:
        say(f"not shown: {line}")
    for line in fit.correction():
        say(line)
    option = fit.tool_offset_option()
    if option is not None:
        say(f"or keep the tool and cut the next part with --tool-offset {option}")
