"""tpkern toolpath: a cloud in, a steady-X tool path out."""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.markup import escape

from tpkern import runtime
from tpkern.errors import CutCheckError, ToolpathParameterError
from tpkern.io import write_toolpath
from tpkern.nc import execution_report, write_program
from tpkern.registry import get_registry
from tpkern.tiled import generate_toolpath_tiled
from tpkern.tolerance import fit_to_tolerance
from tpkern.toolpath import generate_toolpath
from tpkern.types import Spiral, Tool

from ._common import (ApertureOpt, CenterOpt, FlipZOpt, UnitsOpt, err_console, handle_errors,
                      load_cloud, nc_options_from, placed, progress_bar)
from .nc import (CSignOpt, DecimalsOpt, MachineOpt, PrecompOpt, Precompensation, RpmOpt, ToleranceOpt, XSignOpt,
                 ZOffsetOpt, ZRefOpt, check_strict, load_profile, print_execution)


def toolpath(
    cloud: Annotated[Path, typer.Argument(help="Surface cloud: .npy (N, 3), .xyz/.csv/.txt "
                                          "(x y z per row), a tpkern .zarr store, or any file "
                                          "an installed grid source reads (X3P, ...). mm.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Tool path to write: .csv (columns "
                                      "c,x,y,z,X,Z,cx,cy,cz) or .zarr; with --dialect, the NC "
                                      "program.")],
    tool_radius: Annotated[float, typer.Option(help="Tool nose radius r_T, mm.")] = 1.0,
    rake_angle: Annotated[float, typer.Option(help="Tool rake angle beta, degrees.")] = 0.0,
    r_out: Annotated[Optional[float], typer.Option(
        help="Spiral start radius, mm. Default: the largest radius the tool-center cloud "
             "covers.")] = None,
    r_in: Annotated[float, typer.Option(help="Spiral end radius, mm (0: on the axis).")] = 0.0,
    feed: Annotated[float, typer.Option(help="Radial feed per spindle revolution, mm/rev.")] = 0.01,
    angle_step: Annotated[float, typer.Option(help="Spindle angle between points, degrees.")] = 1.0,
    max_arc: Annotated[Optional[float], typer.Option(
        help="Cap on the arc length between points, mm (shortens the step at large radii).")] = None,
    start_angle: Annotated[float, typer.Option(help="C at the first point, degrees.")] = 0.0,
    reverse_spindle: Annotated[bool, typer.Option(
        help="C falls along the path instead of growing.")] = False,
    neighbors: Annotated[Optional[int], typer.Option(
        help="k_n: neighbours of the normal fit, the point itself included (default 5 for "
             "plane-fit: on a grid the point and its 4 axial neighbours; 9 for "
             "quadratic-fit).", show_default=False)] = None,
    interp: Annotated[str, typer.Option(
        help="high-order (quadratic-fit normals, each tool center in its own rake plane, "
             "local cubic fits of the tool-center cloud up to its edge, an exact contact solve "
             "near the axis: ~0.01 nm where linear gives ~50 nm at 1E6 points, in ~4x "
             "linear's time), cubic (the same fits without the rake-plane and axis "
             "refinements) or linear (the seed's method: the tool-center cloud on its "
             "Delaunay triangles).")] = "high-order",
    normals: Annotated[Optional[str], typer.Option(
        help="plane-fit (the k_n nearest points; default for linear), quadratic-fit "
             "(gradient of a local quadratic, O(h^2) up to the edge; default for cubic and "
             "high-order) or "
             "scan-triangulation (a spiral probe scan in scan order: angle-weighted normals of "
             "its own triangulation).", show_default=False)] = None,
    arch: Annotated[Optional[str], typer.Option(
        help="Kernel backend: cpu, cuda or auto (default: env TPKERN_ARCH, else cpu).")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar, no summary.")] = False,
    dialect: Annotated[Optional[str], typer.Option(
        help="Write OUT as an NC program of this dialect (`tpkern plugins` lists them).")] = None,
    source: Annotated[Optional[str], typer.Option(
        help="Grid source for CLOUD; default: by suffix, else guessed.")] = None,
    spacing: Annotated[Optional[float], typer.Option(
        help="Grid spacing, mm, for sources that need it (gridded .npy).")] = None,
    decimals: DecimalsOpt = 6, x_sign: XSignOpt = 1, c_sign: CSignOpt = 1,
    z_reference: ZRefOpt = "tip", z_offset: ZOffsetOpt = 0.0, spindle_rpm: RpmOpt = 20.0,
    precompensate: PrecompOpt = Precompensation.exact,
    tolerance: ToleranceOpt = None,
    machine: MachineOpt = None,
    check: Annotated[bool, typer.Option(
        help="Look for gouging: concave stretches with a radius of curvature below the nose "
             "radius (reported with positions).")] = False,
    clearance_angle: Annotated[Optional[float], typer.Option(
        help="The tool's clearance angle, degrees: report slopes beyond it (implies --check).")] = None,
    strict: Annotated[bool, typer.Option(
        help="Make any gouging or clearance finding, or an excess of the --machine profile, "
             "an error (implies --check): no output.")] = False,
    smooth: Annotated[Optional[float], typer.Option(
        help="Smooth measured height noise first: each height becomes a biweight local "
             "polynomial fit over this radius, mm (degree 4; degree 6 over 3x the radius where "
             "the disc is cut by an edge). 15-20 point spacings, e.g. 0.4 at 21 um spacing: "
             "sigma = 2 nm noise leaves 0.9 nm in the path there, bias 0.04 nm (z1 b = 1).",
        show_default=False)] = None,
    tiled: Annotated[Optional[bool], typer.Option(
        "--tiled/--in-memory", help="Process a chunked store (tpkern ingest --chunked) tile by "
        "tile in bounded memory. Default: tiled when the cloud would not fit --memory-limit "
        "or --scheduler is given.", show_default=False)] = None,
    memory_limit: Annotated[str, typer.Option(
        help="Memory the tiled run may use, all workers together (e.g. 2GB, 800MB); sets the "
             "tile size.")] = "2GB",
    scheduler: Annotated[Optional[str], typer.Option(
        help="Where tiles run: processes (Dask's local process scheduler) or a Dask "
             "scheduler address (tcp://host:8786). Default: one after the other, here.")] = None,
    halo: Annotated[Optional[float], typer.Option(
        help="Tile halo, mm (default: 8 point spacings for the normals, 12 beyond the largest "
             "tool-center shift for the heights). Too small is an error, never a seam.")] = None,
    center: CenterOpt = None, aperture: ApertureOpt = None, flip_z: FlipZOpt = False,
    units: UnitsOpt = None,
    tile_chunks: Annotated[Optional[int], typer.Option(
        help="Tiles of this many store chunks a side, instead of what --memory-limit "
             "picks.")] = None,
) -> None:
    """Compute the tool path that cuts the surface sampled by CLOUD.

    Normals come from a quadratic fitted to the k_n nearest points, each tool center is offset
    by the nose radius in its rake plane, and the tool-center height at every point of a
    steady-X spiral is a local cubic fit of the tool centers (near the axis an exact contact
    solve): --interp high-order, the default. --interp linear is the seed paper's method.
    Rows with NaN are dropped and counted. Z in the output is the tool tip (center - r_T);
    z is the tool center.

    A chunked store (tpkern ingest --chunked) too large for --memory-limit is processed in
    tiles with halos; a killed tiled run started again with the same options resumes where
    it stopped (the work store .OUT.tpkern-work.zarr sits beside OUT until the end).

    With --dialect the summary says what the controller will cut: its motion between the
    points (straight lines for gcode, a pre-compensated B-spline for power-pmac, PVT cubics
    for power-pmac-pvt) against the path, and --tolerance NM picks the angle step, arc limit
    and decimals that keep it within NM.

    Example: tpkern toolpath part.npy -o part_path.csv --tool-radius 0.5 --feed 0.005

    Example: tpkern toolpath part.npy -o part.nc --dialect gcode --tolerance 1 --feed 0.1
    """
    with handle_errors():
        started = time.perf_counter()
        arch = runtime.init(arch)  # resolved: --arch, else TPKERN_ARCH, else cpu
        tool = Tool(radius=tool_radius, rake_angle=rake_angle)
        spiral = Spiral(r_out=r_out, r_in=r_in, feed=feed, angle_step=angle_step,
                        max_arc_length=max_arc, start_angle=start_angle,
                        direction=-1 if reverse_spindle else 1)
        writer = get_registry().dialect(dialect) if dialect else None
        if writer is None and out.suffix.lower() not in (".csv", ".zarr"):
            raise ValueError(f"{out}: unknown suffix {out.suffix!r} for a tool path; use .csv or "
                             ".zarr, or give --dialect for an NC program")
        options = nc_options_from(decimals, x_sign, c_sign, z_reference, z_offset,
                                  spindle_rpm, str(cloud),
                                  Precompensation(precompensate).value) if writer else None
        if (tolerance is not None or machine is not None) and writer is None:
            raise ToolpathParameterError("--tolerance and --machine judge a program: give "
                                         "--dialect (and an NC program as --out)")
        profile = load_profile(machine)
        limit = parse_bytes(memory_limit)
        if use_tiles(cloud, tiled, limit, scheduler):
            if (normals == "scan-triangulation" or check or strict or clearance_angle or smooth
                    or tolerance is not None or machine is not None or center or aperture
                    or flip_z or units):
                raise ValueError("tiled runs take plane-fit or quadratic-fit normals; "
                                 "--normals scan-triangulation, --smooth, the cut checks, "
                                 "--tolerance, --machine and the placement options need "
                                 "--in-memory (or place the cloud when ingesting it)")
            with progress_bar(quiet) as progress:
                summary = generate_toolpath_tiled(
                    cloud, out, tool=tool, spiral=spiral, neighbors=neighbors,
                    memory_limit=limit, scheduler=scheduler, halo=halo, writer=writer,
                    options=options, arch=arch, tile_units=tile_chunks, interp=interp,
                    normals=normals, progress=progress)
            rotary_hint(writer, summary.points)
            if not quiet:
                print_tiled_summary(summary, out, time.perf_counter() - started)
            return
        t = time.perf_counter()
        data = placed(load_cloud(cloud, source, spacing=spacing), center, aperture, flip_z,
                      units, quiet)
        read_s = time.perf_counter() - t
        with progress_bar(quiet) as progress:
            def generate(spiral: Spiral):
                return generate_toolpath(data, tool=tool, spiral=spiral, interp=interp,
                                         neighbors=neighbors, normals=normals,
                                         check=check or strict,
                                         clearance_angle=clearance_angle,
                                         smooth_radius=smooth, progress=progress)

            if tolerance is not None:
                fitted = fit_to_tolerance(generate, spiral, writer.trajectory,
                                          options.precompensate, tolerance, options.decimals,
                                          writer.name)
                path = fitted.path
                options = dataclasses.replace(options, decimals=fitted.decimals)
            else:
                path = generate(spiral)
        findings = (path.stats.get("check") or {}).get("messages", [])
        if strict and findings:
            raise CutCheckError("; ".join(findings) + " (--strict: nothing written)")
        report = execution_report(path, writer, options, profile) if writer else None
        if report:
            check_strict(report, strict)
        t = time.perf_counter()
        if writer:
            write_program(path, writer, out, options)
        else:
            write_toolpath(path, out)
        write_s = time.perf_counter() - t
    rotary_hint(writer, len(path))
    for line in findings:
        err_console.print(f"[bold yellow]warning:[/] {escape(line)}", highlight=False)
    if not quiet:
        s = path.stats
        steps = {"read": read_s, **s["seconds"], "write": write_s}
        err_console.print(
            f"points read {s['points_read']:,}, dropped (NaN/inf) {s['points_dropped']:,}; "
            f"{s['interp']} from {s['normals']} normals; spiral {s['spiral_points']:,} points, r_out {path.spiral.r_out:.6f} mm "
            f"(cloud covers {s['covered_radius']:.6f} mm)", highlight=False)
        err_console.print(f"Z (tool tip) {path.Z.min():.6f} ... {path.Z.max():.6f} mm; "
                          f"wrote {out}", highlight=False)
        err_console.print("seconds: " + ", ".join(f"{k} {v:.2f}" for k, v in steps.items())
                          + f"; total {time.perf_counter() - started:.2f}", highlight=False)
        if report:
            print_execution(report, tolerance)


def parse_bytes(text: str) -> float:
    """'2GB', '800MB', '1.5G', '3e9' -> bytes (decimal units)."""
    import re

    match = re.fullmatch(r"\s*([0-9.eE+]+)\s*([kKmMgGtT]?)(i?[bB])?\s*", text)
    try:
        value = float(match.group(1)) if match else float("nan")
    except ValueError:
        value = float("nan")
    if not value > 0:
        raise ValueError(f"--memory-limit {text!r}: expected a size such as 2GB or 800MB")
    scale = {"": 1, "k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12}[match.group(2).lower()]
    if match.group(3) and match.group(3).lower().startswith("i"):
        scale = {"": 1, "k": 2 ** 10, "m": 2 ** 20, "g": 2 ** 30, "t": 2 ** 40}[match.group(2).lower()]
    return value * scale


def use_tiles(cloud: Path, tiled: Optional[bool], limit: float, scheduler) -> bool:
    """Tiled when asked, or for a chunked store too big for the limit (or with a scheduler)."""
    from tpkern.chunked import is_chunked, open_chunked
    from tpkern.tiled import BASE_BYTES, BYTES_NORMALS

    chunked = is_chunked(cloud)
    if tiled and not chunked:
        raise ValueError(f"{cloud}: --tiled needs a chunked store; make one with "
                         f"tpkern ingest {cloud} -o {cloud.stem}.zarr --chunked")
    if tiled is not None:
        return tiled
    if not chunked:
        return False
    return (scheduler is not None
            or open_chunked(cloud).points_valid * BYTES_NORMALS + BASE_BYTES > limit)


def print_tiled_summary(summary, out: Path, seconds: float) -> None:
    s = summary.stats
    resumed = s["tiles_resumed"]
    err_console.print(
        f"points read {s['points_read']:,}, dropped (NaN) {s['points_dropped']:,}; tiles "
        f"{s['tiles'][0]} (normals) and {s['tiles'][1]} (heights) on {s['scheduler']}"
        + (f", resumed with {resumed['normals']} + {resumed['heights']} done"
           if resumed["normals"] or resumed["heights"] else ""), highlight=False)
    err_console.print(
        f"spiral {s['spiral_points']:,} points, r_out {summary.spiral.r_out:.6f} mm (cloud covers "
        f"{s['covered_radius']:.6f} mm); largest tool-center shift {s['largest_shift_mm']:.6f} "
        f"mm; wrote {out}", highlight=False)
    err_console.print("seconds: " + ", ".join(f"{k} {v:.2f}" for k, v in s["seconds"].items())
                      + f"; total {seconds:.2f}", highlight=False)


ROTARY_HINT_LINES = 1_000_000  # beyond this a program may not fit a Power PMAC program buffer


def rotary_hint(writer, points: int) -> None:
    if writer is not None and writer.name == "power-pmac" and points > ROTARY_HINT_LINES:
        err_console.print(
            f"[bold yellow]note:[/] the program has {points:,} point lines; if the "
            "controller's program buffer cannot hold it, write it with --dialect "
            "power-pmac-rotary and stream it through the rotary buffer", highlight=False)
