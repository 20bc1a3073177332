"""The options commands share, each written once: tool, spiral, method, NC program, budget,
placement, backend. A command's signature names them; the helpers below turn them into the
library's values."""
from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from tpkern.method import Interpolation, NormalFit


class Arch(str, Enum):
    cpu = "cpu"
    cuda = "cuda"
    auto = "auto"


class Precompensation(str, Enum):
    exact = "exact"
    three_point = "3pt"
    none = "none"


class FilterKind(str, Enum):
    robust = "robust"
    gaussian = "gaussian"
    none = "none"


class Axes(str, Enum):
    auto = "auto"
    xz = "xz"
    xzc = "xzc"


AxesOpt = Annotated[Axes, typer.Option(
    help="Which axes the program moves. auto: X and Z only (the spindle in velocity mode: "
         "G96/G97 S, G95 feed per rev) where the tool-center heights vary around every ring "
         "by less than --tolerance (1 nm without one), else X, Z and C; xz: refuse a surface "
         "that is not rotationally symmetric; xzc: always three axes.")]


class ZReference(str, Enum):
    tip = "tip"
    center = "center"  # type: ignore[assignment]  # (a member named as str.center)


CloudArg = Annotated[Path, typer.Argument(
    help="Surface cloud: .npy (N, 3), .xyz/.csv/.txt (x y z per row), a tpkern .zarr store, "
         "or any file an installed grid source reads (X3P, ...). mm.")]

# -- the tool and the spiral ------------------------------------------------------------------
ToolRadiusOpt = Annotated[float, typer.Option(help="Tool nose radius r_T, mm.")]
RakeOpt = Annotated[float, typer.Option(help="Tool rake angle beta, degrees.")]
ToolEdgeOpt = Annotated[Optional[Path], typer.Option(
    help="The measured tool edge, CSV: angle_deg,delta_nm (the radius error over the contact "
         "angle, degrees from the tool axis, positive towards +X) with --tool-radius, or "
         "x_mm,z_mm edge points under that header (their fitted arc's radius is the tool "
         "radius). The path places this edge, not a perfect circle, on the surface.",
    show_default=False)]
IncludedAngleOpt = Annotated[Optional[float], typer.Option(
    help="The tool's included angle, degrees: a contact beyond half of it either side of the "
         "tool axis is refused (the flank would cut). Default: the edge file's span.",
    show_default=False)]
ROutOpt = Annotated[Optional[float], typer.Option(
    help="Spiral start radius, mm. Default: the largest radius the tool-center cloud covers.",
    show_default=False)]
RInOpt = Annotated[float, typer.Option(help="Spiral end radius, mm (0: on the axis).")]
FeedOpt = Annotated[float, typer.Option(help="Radial feed per spindle revolution, mm/rev.")]
AngleStepOpt = Annotated[float, typer.Option(help="Spindle angle between points, degrees.")]
MaxArcOpt = Annotated[Optional[float], typer.Option(
    help="Cap on the arc length between points, mm (shortens the step at large radii).",
    show_default=False)]
StartAngleOpt = Annotated[float, typer.Option(help="C at the first point, degrees.")]
ReverseOpt = Annotated[bool, typer.Option(help="C falls along the path instead of growing.")]

# -- the method -------------------------------------------------------------------------------
InterpOpt = Annotated[Interpolation, typer.Option(
    help="high-order (quadratic-fit normals, each tool center in its own rake plane, local "
         "cubic fits of the tool-center cloud up to its edge, an exact contact solve near the "
         "axis: ~0.01 nm where linear gives ~50 nm at 1E6 points), cubic (the same fits "
         "without the rake-plane and axis refinements) or linear (the seed's method: the "
         "tool-center cloud on its Delaunay triangles).")]
NormalsOpt = Annotated[Optional[NormalFit], typer.Option(
    help="plane-fit (the k_n nearest points; default for linear), quadratic-fit (gradient of "
         "a local quadratic, O(h^2) up to the edge; default otherwise) or scan-triangulation "
         "(a spiral probe scan in scan order: its own triangulation's normals).",
    show_default=False)]
NeighboursOpt = Annotated[Optional[int], typer.Option(
    "--neighbours", "--neighbors",
    help="k_n: neighbours of the normal fit, the point itself included (default 5 for "
         "plane-fit: on a grid the point and its 4 axial neighbours; 9 for quadratic-fit).",
    show_default=False)]
ArchOpt = Annotated[Optional[Arch], typer.Option(
    help="Kernel backend (default: env TPKERN_ARCH, else cpu).", show_default=False)]

# -- reading the cloud ------------------------------------------------------------------------
SourceOpt = Annotated[Optional[str], typer.Option(
    help="Grid source for CLOUD; default: a source that recognises the file, else by suffix.",
    show_default=False)]
GridSpacingOpt = Annotated[Optional[float], typer.Option(
    "--spacing", help="Grid spacing, mm, for sources that need it (gridded .npy).",
    show_default=False)]
CenterOpt = Annotated[Optional[str], typer.Option(
    "--center", help="Put the part's axis at x = y = 0: auto (the centre of the smallest "
    "circle enclosing the valid points) or X,Y in mm. Vendor maps start at a corner.",
    show_default=False)]
ApertureOpt = Annotated[Optional[float], typer.Option(
    "--aperture", help="Clear aperture radius, mm (after --center): points beyond it become "
    "NaN.", show_default=False)]
FlipZOpt = Annotated[bool, typer.Option("--flip-z", help="z -> -z: a departure map against "
                                        "heights.")]
UnitsOpt = Annotated[Optional[str], typer.Option(
    "--units", help="The file's length unit where it states none: mm, um, nm, m or in.",
    show_default=False)]

# -- the NC program ---------------------------------------------------------------------------
DialectOpt = Annotated[Optional[str], typer.Option(
    help="Write an NC program of this dialect (`tpkern plugins` lists them).",
    show_default=False)]
DecimalsOpt = Annotated[int, typer.Option(help="Decimals of X, Z (mm) and C (deg): 6 = 1 nm.")]
XSignOpt = Annotated[int, typer.Option(help="Sign of X on the machine: 1 or -1.")]
CSignOpt = Annotated[int, typer.Option(help="Sign of C on the machine: 1 or -1 (vendors "
                                       "differ; some flip C and X together).")]
ZRefOpt = Annotated[ZReference, typer.Option(help="Z of the program: the tool tip "
                                             "(center - r_T) or the center.")]
ZOffsetOpt = Annotated[float, typer.Option(help="Added to every Z, mm (machine Z zero).")]
ToolOffsetOpt = Annotated[Optional[str], typer.Option(
    "--tool-offset", metavar="DX,DH",
    help="Program for a tool known to be off, mm: its tip passes the axis at X + DX and "
         "sits DH above (+) or below centre height (`tpkern toolset` measures both). X is "
         "written as sqrt(X^2 - DH^2) - DX and C turned by the tip's angle, so the tip cuts "
         "where the part needs it (nothing reaches inside radius |DH|). Example: 0.003,-0.008.",
    show_default=False)]
RpmOpt = Annotated[Optional[float], typer.Option(
    help="Spindle speed, rev/min: sets segment times. Default 20 rpm for X-Z-C programs "
         "(the slow tool servo's), 1000 rpm for X-Z programs (a lathe's finishing speed); "
         "--machine times the program within its profile instead.", show_default=False)]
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
MachineOpt = Annotated[Optional[Path], typer.Option(
    help="Machine profile (TOML: per-axis velocity, acceleration, jerk, bandwidth; spindle "
         "rpm range): report the program's peaks against it and the highest spindle speed "
         "within it. Example with placeholder limits: tpkern/data/machine-example.toml.",
    show_default=False)]
CsvToolOpt = Annotated[Optional[float], typer.Option(
    "--tool-radius", help="Nose radius, mm, for a CSV tool path that does not record its tool "
    "(written by another program or an older tpkern); tpkern's own files say it.",
    show_default=False)]
CsvRakeOpt = Annotated[Optional[float], typer.Option(
    "--rake-angle", help="Rake angle, degrees, with --tool-radius (default 0).",
    show_default=False)]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar, no summary.")]


def nc_options(decimals: int, x_sign: int, c_sign: int, z_reference: ZReference,
               z_offset: float, spindle_rpm: Optional[float], source,
               precompensate: Precompensation):
    from tpkern.plugin.dialects import NCOptions

    return NCOptions(decimals=decimals, x_sign=x_sign, c_sign=c_sign,
                     z_reference=ZReference(z_reference).value, z_offset=z_offset,
                     spindle_rpm=20.0 if spindle_rpm is None else spindle_rpm,
                     spindle_rpm_stated=spindle_rpm is not None, source=str(source),
                     precompensate=Precompensation(precompensate).value)


def tool_and_edge(radius: float, rake_angle: float, edge_file: Optional[Path],
                  included_angle: Optional[float]):
    """The tool and its measured edge (None without a file); an edge of points sets the
    radius."""
    from tpkern.tool.edge import read_edge
    from tpkern.types import Tool

    if edge_file is None:
        return Tool(radius=radius, rake_angle=rake_angle), None
    edge = read_edge(edge_file, radius=radius, included_angle=included_angle)
    return Tool(radius=edge.radius, rake_angle=rake_angle), edge


def arch_value(arch: Optional[Arch]) -> Optional[str]:
    return None if arch is None else Arch(arch).value


def finishing_feed(feed: float, finish_feed, roughness, tool_radius: float) -> float:
    """The finishing pass's feed: --finish-feed, or the feed whose marks are --roughness nm
    (f = sqrt(8 r_T Rt)), or --feed."""
    from tpkern.controller.passes import feed_for_roughness
    from tpkern.errors import ToolpathParameterError

    if roughness is not None:
        if finish_feed is not None:
            raise ToolpathParameterError("give --roughness or --finish-feed, not both")
        return feed_for_roughness(roughness, tool_radius)
    return finish_feed if finish_feed is not None else feed


def pass_options(stock, placement, depth_of_cut: float, finish_depth: float, rough_feed,
                 program_per_pass: bool):
    """--stock and its companions as the library's PassOptions (None without --stock)."""
    from tpkern.pipeline.passes import PassOptions, read_stock

    if stock is None:
        return None
    return PassOptions(stock=read_stock(stock, placement), depth_of_cut=depth_of_cut,
                       finish_depth=finish_depth, rough_feed=rough_feed,
                       program_per_pass=program_per_pass, stock_name=stock)
