"""tpkern fts-table: a cloud in, a fast tool servo's table and its base program out."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from tpkern.fts.run import FtsJob, make_fts_table, servo_line
from tpkern.method import Interpolation, resolve_method
from tpkern.pages.paths import write_fts_page
from tpkern.types import Spiral

from ._common import handle_errors, start_backend
from .options import (
    AngleStepOpt,
    ArchOpt,
    CloudArg,
    CSignOpt,
    DecimalsOpt,
    FeedOpt,
    IncludedAngleOpt,
    InterpOpt,
    MachineOpt,
    Precompensation,
    QuietOpt,
    RakeOpt,
    ReverseOpt,
    ROutOpt,
    RpmOpt,
    ToolEdgeOpt,
    ToolRadiusOpt,
    XSignOpt,
    ZOffsetOpt,
    ZReference,
    ZRefOpt,
    nc_options,
    tool_and_edge,
)
from .summary import print_execution, say, warn

FolderOpt = Annotated[Path, typer.Option("-o", "--out", help=(
    "Folder to write: base program, fts_table.csv, fts_table.zarr, fts.json, "
    "fts_table.png."))]
NThetaOpt = Annotated[int, typer.Option(help="Table columns a revolution (even). 720: 0.07 nm "
                                        "of interpolation error on z1 b = 1 at r = 10 mm.")]
RadialStepOpt = Annotated[Optional[float], typer.Option(
    help="Radius between the table's rings, mm. Default: the feed.", show_default=False)]
BaseDialectOpt = Annotated[str, typer.Option(help="Dialect of the base X-Z program; "
                                             "`tpkern plugins` lists them.")]
FtsStrictOpt = Annotated[bool, typer.Option(help="Make a stroke or band beyond the --machine "
                                            "profile's fts stroke and bandwidth an error: "
                                            "no output.")]


def fts_table(
    cloud: CloudArg, out: FolderOpt, tool_radius: ToolRadiusOpt = 1.0,
    rake_angle: RakeOpt = 0.0, r_out: ROutOpt = None, feed: FeedOpt = 0.01,
    angle_step: AngleStepOpt = 1.0, reverse_spindle: ReverseOpt = False,
    n_theta: NThetaOpt = 720, radial_step: RadialStepOpt = None,
    dialect: BaseDialectOpt = "power-pmac", interp: InterpOpt = Interpolation.high_order,
    decimals: DecimalsOpt = 6, x_sign: XSignOpt = 1, c_sign: CSignOpt = 1,
    z_reference: ZRefOpt = ZReference.tip, z_offset: ZOffsetOpt = 0.0,
    spindle_rpm: RpmOpt = 20.0, machine: MachineOpt = None, strict: FtsStrictOpt = False,
    tool_edge: ToolEdgeOpt = None, included_angle: IncludedAngleOpt = None,
    arch: ArchOpt = None, quiet: QuietOpt = False,
) -> None:
    """Write the surface as a fast tool servo cuts it: a rotationally symmetric base program
    for the CNC and the Z offsets the servo adds, on a polar grid.

    The base is the tool-center height averaged over each ring; the table holds the rest,
    dz(r_i, theta_j), rings at --radial-step from the axis, --n-theta angles a revolution
    (theta from the workpiece's +x axis, counter-clockwise; the point at theta is under the
    tool at C = -theta). Between nodes the table is a 4-point cubic in r and theta; fts.json
    documents it and says how closely base + table give the tool path's heights. The report
    gives the stroke and the highest harmonic above 1 nm, k, which the servo plays at
    k * rpm / 60 Hz; --machine compares both with the profile's fts stroke and bandwidth.

    Example: tpkern fts-table lenslets.npy -o fts --tool-radius 0.5 --spindle-rpm 60
    """
    with handle_errors():
        start_backend(arch)
        tool, edge = tool_and_edge(tool_radius, rake_angle, tool_edge, included_angle)
        report = make_fts_table(FtsJob(
            cloud=cloud, out=out, tool=tool, tool_edge=edge,
            spiral=Spiral(r_out=r_out, feed=feed, angle_step=angle_step,
                          direction=-1 if reverse_spindle else 1),
            method=resolve_method(interp), n_theta=n_theta, radial_step=radial_step,
            dialect=dialect, nc=nc_options(decimals, x_sign, c_sign, z_reference, z_offset,
                                           spindle_rpm, cloud, Precompensation.exact),
            machine=machine, strict=strict))
        write_fts_page(report, cloud, machine)  # report.html in the folder
    servo, rebuilt = report["servo"], report["reconstruction"]
    for name, key in (("stroke", "stroke_ok"), ("band", "band_ok")):
        if servo.get(key) is False:
            warn(f"the table's {name} exceeds the servo's in {machine}")
    if quiet:
        return
    say("base program:")
    print_execution(report["base_execution"])
    say(f"table {report['rings']:,} rings x {report['n_theta']} (every "
        f"{report['radial_step_mm']:g} mm, {report['theta_step_deg']:g} deg); {servo_line(servo)}")
    say(f"base + table give the path's heights within {rebuilt['max_abs_nm']:.3g} nm at its "
        f"{rebuilt['spiral_points']:,} points, {rebuilt['between_columns_max_abs_nm']:.3g} nm "
        "half a column away")
    say(f"wrote {out}/ ({report['base_program']}, fts_table.csv, fts_table.zarr, fts.json, "
        "fts_table.png)")
