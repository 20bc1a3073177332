"""tpkern toolpath: a cloud in, a steady-X tool path out."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from tpkern.io.placement import Placement
from tpkern.method import Interpolation, resolve_method
from tpkern.pages.paths import write_toolpath_page
from tpkern.pipeline.run import ToolpathJob, make_toolpath
from tpkern.tool.tool_set import parse_tool_offset
from tpkern.types import Spiral

from ._common import handle_errors, parse_bytes, progress_bar, start_backend
from .options import (
    AngleStepOpt,
    ApertureOpt,
    ArchOpt,
    Axes,
    AxesOpt,
    CenterOpt,
    CloudArg,
    CSignOpt,
    DecimalsOpt,
    DialectOpt,
    FeedOpt,
    FlipZOpt,
    GridSpacingOpt,
    IncludedAngleOpt,
    InterpOpt,
    MachineOpt,
    MaxArcOpt,
    NeighboursOpt,
    NormalsOpt,
    Precompensation,
    PrecompOpt,
    QuietOpt,
    RakeOpt,
    ReverseOpt,
    RInOpt,
    ROutOpt,
    RpmOpt,
    SourceOpt,
    StartAngleOpt,
    ToleranceOpt,
    ToolEdgeOpt,
    ToolOffsetOpt,
    ToolRadiusOpt,
    UnitsOpt,
    XSignOpt,
    ZOffsetOpt,
    ZReference,
    ZRefOpt,
    finishing_feed,
    nc_options,
    pass_options,
    tool_and_edge,
)
from .summary import print_run

OutOpt = Annotated[Path, typer.Option("-o", "--out", help=(
    "Tool path to write: .csv (columns c,x,y,z,X,Z,cx,cy,cz) or .zarr; with --dialect, the "
    "NC program."))]
CheckOpt = Annotated[bool, typer.Option(help="Look for gouging: concave stretches with a "
                                        "radius of curvature below the nose radius.")]
ClearanceOpt = Annotated[Optional[float], typer.Option(
    help="The tool's clearance angle, degrees: report slopes beyond it (implies --check).",
    show_default=False)]
StrictOpt = Annotated[bool, typer.Option(
    help="Make any gouging or clearance finding, or an excess of the --machine profile, an "
         "error (implies --check): no output.")]
SmoothOpt = Annotated[Optional[float], typer.Option(
    help="Smooth measured height noise first: each height becomes a blend of biweight local "
         "polynomial fits over this radius, mm (fits on a lattice of step R/3). 15-20 point "
         "spacings, e.g. 0.4 at 21 um spacing: sigma = 2 nm noise leaves 0.85 nm in the path, "
         "bias 0.03 nm (z1 b = 1); about 1.6 s at 1E6 points.",
    show_default=False)]
StockOpt = Annotated[Optional[str], typer.Option(
    help="Plan roughing passes from a blank before the finishing pass: the stock as a Z "
         "height (mm), a cloud file, or a surface NAME:KEY=VALUE,... (as `tpkern surface` "
         "takes them). One program with every pass; needs --dialect.", show_default=False)]
DepthOfCutOpt = Annotated[float, typer.Option(
    help="With --stock: the most a roughing pass cuts, mm.")]
FinishDepthOpt = Annotated[float, typer.Option(
    help="With --stock: the stock the finishing pass takes off, mm (roughing stops this far "
         "above the surface).")]
RoughFeedOpt = Annotated[Optional[float], typer.Option(
    help="With --stock: the roughing passes' feed per revolution, mm/rev (default: 5x the "
         "finishing feed).", show_default=False)]
FinishFeedOpt = Annotated[Optional[float], typer.Option(
    help="The finishing pass's feed per revolution, mm/rev (instead of --feed).",
    show_default=False)]
PerPassOpt = Annotated[bool, typer.Option(
    help="With --stock: one program a pass (OUT_pass01.nc, ...) instead of one with all.")]
RoughnessOpt = Annotated[Optional[float], typer.Option(
    help="Choose the finishing feed for this peak-to-valley of the feed marks, nm: "
         "f = sqrt(8 r_T Rt).", show_default=False)]
TiledOpt = Annotated[Optional[bool], typer.Option(
    "--tiled/--in-memory", help="Process a chunked store (tpkern ingest --chunked) tile by "
    "tile in bounded memory. Default: tiled when the cloud would not fit --memory-limit or "
    "--scheduler is given.", show_default=False)]
MemoryOpt = Annotated[str, typer.Option(help="Memory the tiled run may use, all workers "
                                        "together (e.g. 2GB, 800MB); sets the tile size.")]
SchedulerOpt = Annotated[Optional[str], typer.Option(
    help="Where tiles run: processes (Dask's local process scheduler) or a Dask scheduler "
         "address (tcp://host:8786). Default: one after the other, here.", show_default=False)]
HaloOpt = Annotated[Optional[float], typer.Option(
    help="Tile halo, mm (default: 8 point spacings for the normals, 12 beyond the largest "
         "tool-center shift for the heights). Too small is an error, never a seam.",
    show_default=False)]
TileChunksOpt = Annotated[Optional[int], typer.Option(
    help="Tiles of this many store chunks a side, instead of what --memory-limit picks.",
    show_default=False)]


def toolpath(
    cloud: CloudArg, out: OutOpt, tool_radius: ToolRadiusOpt = 1.0, rake_angle: RakeOpt = 0.0,
    r_out: ROutOpt = None, r_in: RInOpt = 0.0, feed: FeedOpt = 0.01, angle_step: AngleStepOpt = 1.0,
    max_arc: MaxArcOpt = None, start_angle: StartAngleOpt = 0.0,
    reverse_spindle: ReverseOpt = False, interp: InterpOpt = Interpolation.high_order,
    normals: NormalsOpt = None, neighbours: NeighboursOpt = None, arch: ArchOpt = None,
    quiet: QuietOpt = False, dialect: DialectOpt = None, source: SourceOpt = None,
    spacing: GridSpacingOpt = None, decimals: DecimalsOpt = 6, x_sign: XSignOpt = 1,
    c_sign: CSignOpt = 1, z_reference: ZRefOpt = ZReference.tip, z_offset: ZOffsetOpt = 0.0,
    spindle_rpm: RpmOpt = None, precompensate: PrecompOpt = Precompensation.exact,
    tolerance: ToleranceOpt = None, machine: MachineOpt = None, check: CheckOpt = False,
    clearance_angle: ClearanceOpt = None, strict: StrictOpt = False, smooth: SmoothOpt = None,
    tiled: TiledOpt = None, memory_limit: MemoryOpt = "2GB", scheduler: SchedulerOpt = None,
    halo: HaloOpt = None, center: CenterOpt = None, aperture: ApertureOpt = None,
    flip_z: FlipZOpt = False, units: UnitsOpt = None, tile_chunks: TileChunksOpt = None,
    tool_edge: ToolEdgeOpt = None, included_angle: IncludedAngleOpt = None,
    axes: AxesOpt = Axes.auto, stock: StockOpt = None, depth_of_cut: DepthOfCutOpt = 0.05,
    finish_depth: FinishDepthOpt = 0.01, rough_feed: RoughFeedOpt = None,
    finish_feed: FinishFeedOpt = None, program_per_pass: PerPassOpt = False,
    roughness: RoughnessOpt = None, tool_offset: ToolOffsetOpt = None,
) -> None:
    """Compute the tool path that cuts the surface sampled by CLOUD.

    Quadratic-fit normals, each tool center offset by the nose radius in its rake plane, the
    height at every point of a steady-X spiral a local cubic fit of the tool centers (near
    the axis an exact contact solve): --interp high-order, the default; --interp linear is
    the seed paper's method. NaN rows are dropped and counted; Z is the tool tip. A chunked
    store too large for --memory-limit runs in tiles, and a killed run resumes.

    With --dialect the summary says what the controller will cut; --tolerance NM picks the
    step and decimals for it; --machine PROFILE.toml times the program within the machine's
    limits, rest to rest; --axes auto writes X-Z for a symmetric part; --stock adds the
    roughing passes; --tool-edge places the measured edge, not a perfect circle.

    Example: tpkern toolpath part.npy -o part.nc --dialect gcode --tolerance 1 --feed 0.1
    """
    with handle_errors():
        tool, edge = tool_and_edge(tool_radius, rake_angle, tool_edge, included_angle)
        feed = finishing_feed(feed, finish_feed, roughness, tool.radius)
        placement = Placement(center, aperture, flip_z, units)
        job = ToolpathJob(
            cloud=cloud, out=out, tool=tool, tool_edge=edge, axes=axes.value,
            spiral=Spiral(r_out=r_out, r_in=r_in, feed=feed, angle_step=angle_step,
                          max_arc_length=max_arc, start_angle=start_angle,
                          direction=-1 if reverse_spindle else 1),
            method=resolve_method(interp, normals, neighbours), source=source,
            source_options={"spacing": spacing, "strict": strict or None},
            placement=placement, dialect=dialect, passes=pass_options(
                stock, placement, depth_of_cut, finish_depth, rough_feed, program_per_pass),
            nc=nc_options(decimals, x_sign, c_sign, z_reference, z_offset, spindle_rpm, cloud,
                          precompensate),
            tolerance=tolerance, machine=machine, check=check, clearance_angle=clearance_angle,
            strict=strict, smooth_radius=smooth, tiled=tiled,
            memory_limit=parse_bytes(memory_limit), scheduler=scheduler, halo=halo,
            tile_units=tile_chunks, arch=start_backend(arch), tool_offset=parse_tool_offset(
                tool_offset))
        with progress_bar(quiet) as progress:
            result = make_toolpath(job, progress)
            write_toolpath_page(result, cloud, progress)  # <output>.report.html beside it
    print_run(result, quiet, tolerance)
