"""tpkern correct, error, simulate: the corrective-machining loop on the command line."""
from __future__ import annotations

import dataclasses
import html
import json
import time
from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer

from tpkern import runtime
from tpkern.atomic import atomic_path
from tpkern.correction import (compensate, correction_on_part, filter_error, form_error,
                               measured_at, pv_rms)
from tpkern.io import read_toolpath, write_cloud, write_toolpath
from tpkern.nc import write_program
from tpkern.plots import plot_form_error
from tpkern.registry import get_registry
from tpkern.sampling import cartesian_disc
from tpkern.errors import ToolpathParameterError
from tpkern.nc import execution_report, program_for
from tpkern.simulate import executed_deviation, scallop_height, simulate_cut
from tpkern.tolerance import decimals_for, fit_to_tolerance
from tpkern.trajectory import rounded
from tpkern.toolpath import generate_toolpath
from tpkern.types import Spiral, Tool

from ._common import (ApertureOpt, CenterOpt, FlipZOpt, UnitsOpt, err_console, handle_errors,
                      load_cloud, nc_options_from, placed)
from .nc import (CSignOpt, CsvRakeOpt, CsvToolOpt, DecimalsOpt, MachineOpt, PrecompOpt,
                 Precompensation, ToleranceOpt, XSignOpt, ZOffsetOpt, ZRefOpt, check_strict,
                 load_profile, print_execution, record_program)

AXIS_EXCLUSION_MM = 0.5  # PV figures leave out the axis, where turning leaves its centre mark


def _remove(option: str) -> tuple[str, ...]:
    return tuple(r.strip() for r in option.split(",") if r.strip() and r.strip() != "none")


def error(
    measured: Annotated[Path, typer.Argument(help="Measured cloud (any grid source).")],
    nominal: Annotated[Path, typer.Argument(help="Nominal cloud.")],
    remove: Annotated[str, typer.Option(help="Remove piston and/or tilt: 'piston,tilt', "
                                        "'piston' or 'none'.")] = "piston,tilt",
    register: Annotated[bool, typer.Option(help="Fit an x/y shift and rotation first.")] = False,
    out: Annotated[Optional[Path], typer.Option("-o", "--out", help="PNG map of the error.")] = None,
    center: CenterOpt = None, aperture: ApertureOpt = None, flip_z: FlipZOpt = False,
    units: UnitsOpt = None,
) -> None:
    """Form error of a measurement against the nominal cloud: PV and RMS in nm.

    The placement options (--center, --aperture, --flip-z, --units) act on the measurement,
    to put it in the nominal's frame.

    Example: tpkern error scan.x3p nominal.zarr -o form_error.png
    """
    with handle_errors():
        nom = load_cloud(nominal)
        meas = placed(load_cloud(measured), center, aperture, flip_z, units)
        result = form_error(meas, nom, remove=_remove(remove), register=register)
        stats = pv_rms(result.error, np.hypot(*result.xy.T) >= AXIS_EXCLUSION_MM)
        if out:
            plot_form_error(result.xy, result.error, out, title="Form error")
    typer.echo(json.dumps({"form_error": stats, "removed": result.removed,
                           "registration": result.registration}, indent=2))


def correct(
    nominal: Annotated[Path, typer.Argument(help="Nominal cloud: a height map (NaN outside the "
                                            "part) or scattered points (filtered on a lattice).")],
    measured: Annotated[Path, typer.Argument(help="Measured cloud (any grid source).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Folder for the corrected cloud, "
                                      "tool path, program, pictures and report.")],
    gain: Annotated[float, typer.Option(help="Fraction of the filtered error taken off.")] = 1.0,
    cutoff: Annotated[float, typer.Option(help="Filter cut-off wavelength, mm.")] = 0.8,
    filter: Annotated[str, typer.Option(help="robust, gaussian or none.")] = "robust",
    order: Annotated[int, typer.Option(help="Regression order of the filter: 2 follows the "
                                       "form's slope and curvature to the rim; 0 is the classic "
                                       "Gaussian mean.")] = 2,
    remove: Annotated[str, typer.Option(help="'piston,tilt', 'piston' or 'none'.")] = "piston,tilt",
    register: Annotated[bool, typer.Option(help="Fit an x/y shift and rotation first.")] = False,
    tool_radius: Annotated[float, typer.Option(help="Nose radius, mm.")] = 1.0,
    rake_angle: Annotated[float, typer.Option(help="Tool rake angle beta, degrees.")] = 0.0,
    feed: Annotated[float, typer.Option(help="Feed per revolution, mm/rev.")] = 0.01,
    angle_step: Annotated[float, typer.Option(help="Degrees between points.")] = 1.0,
    r_out: Annotated[Optional[float], typer.Option(help="Spiral start radius, mm.")] = None,
    r_in: Annotated[float, typer.Option(help="Spiral end radius, mm (0: on the axis).")] = 0.0,
    max_arc: Annotated[Optional[float], typer.Option(
        help="Cap on the arc length between points, mm.")] = None,
    interp: Annotated[str, typer.Option(
        help="high-order (default), cubic or linear, as for `tpkern toolpath`.")] = "high-order",
    dialect: Annotated[Optional[str], typer.Option(help="Also write an NC program.")] = None,
    decimals: DecimalsOpt = 6, x_sign: XSignOpt = 1, c_sign: CSignOpt = 1,
    z_reference: ZRefOpt = "tip", z_offset: ZOffsetOpt = 0.0,
    spindle_rpm: Annotated[float, typer.Option(help="Spindle speed for the program.")] = 20.0,
    precompensate: PrecompOpt = Precompensation.exact,
    tolerance: ToleranceOpt = None,
    machine: MachineOpt = None,
    strict: Annotated[bool, typer.Option(
        help="Make an excess of the --machine profile an error: nothing written.")] = False,
    arch: Annotated[Optional[str], typer.Option(help="cpu, cuda or auto (default: env "
                                                "TPKERN_ARCH, else cpu).")] = None,
    center: CenterOpt = None, aperture: ApertureOpt = None, flip_z: FlipZOpt = False,
    units: UnitsOpt = None,
) -> None:
    """One corrective pass: form error, filter, compensated cloud, new tool path, report.

    corrected = nominal - gain * filtered(measured - nominal) on the part: NaN nodes of a
    nominal height map are outside it, and part points beyond the measurement keep their
    height with the correction faded to zero over one cut-off (the report gives the
    corrected and the uncovered area, correction.png shows them). The report gives PV and RMS of
    the measured error, of the filtered error, and the predicted residual (what stays when
    the machine repeats its error), outside 0.5 mm of the axis. With --dialect the program's
    executed motion is predicted too (--tolerance picks the step for a budget), and the
    residual is also given with what the controller adds between the points.

    Example: tpkern correct nominal.zarr scan.x3p -o pass2 --cutoff 0.8 --dialect power-pmac
    """
    with handle_errors():
        started = time.perf_counter()
        runtime.init(arch)
        writer = get_registry().dialect(dialect) if dialect else None
        if (tolerance is not None or machine is not None) and writer is None:
            raise ToolpathParameterError("--tolerance and --machine judge a program: give "
                                         "--dialect")
        profile = load_profile(machine)
        options = nc_options_from(decimals_for(tolerance, decimals) if tolerance else decimals,
                                  x_sign, c_sign, z_reference, z_offset, spindle_rpm,
                                  str(nominal), Precompensation(precompensate).value)
        nom = load_cloud(nominal)
        meas = placed(load_cloud(measured), center, aperture, flip_z, units)  # its frame
        result = form_error(meas, nom, remove=_remove(remove), register=register)
        filtered, filter_report = filter_error(nom, result.error, cutoff, filter, order)
        # NaN nodes of the nominal lie outside the part; part points the measurement misses
        # keep their height, the correction fading to zero over one cut-off from its edge
        correction, coverage = correction_on_part(nom, result.error, filtered, cutoff)
        corrected = compensate(nom, correction, gain)
        spiral = Spiral(r_out=r_out, r_in=r_in, feed=feed, angle_step=angle_step,
                        max_arc_length=max_arc)
        tool = Tool(radius=tool_radius, rake_angle=rake_angle)

        def generate(spiral: Spiral):
            return generate_toolpath(corrected, tool=tool, spiral=spiral, interp=interp)

        if tolerance is not None:
            fitted = fit_to_tolerance(generate, spiral, writer.trajectory, options.precompensate,
                                      tolerance, options.decimals, writer.name)
            path, options = fitted.path, dataclasses.replace(options, decimals=fitted.decimals)
        else:
            path = generate(spiral)
        execution = execution_report(path, writer, options, profile) if writer else None
        if execution:
            check_strict(execution, strict)
        rejected = filter_report.pop("rejected")
        # figures over the measured area, outside the axis; the residual without the points
        # the robust filter rejected (outliers): what the next pass leaves if the machine
        # repeats its error and the rest is measurement noise
        measured_area = np.isfinite(result.error) & (np.hypot(*result.xy.T) >= AXIS_EXCLUSION_MM)
        residual = result.error - gain * filtered
        report = {
            "measured_error": pv_rms(result.error, measured_area),
            "filtered_error": pv_rms(filtered, measured_area),
            "predicted_residual": pv_rms(residual, measured_area & ~rejected),
            "rejected_points": int(rejected.sum()), "coverage": coverage,
            "removed": result.removed, "registration": result.registration,
            "filter": filter_report, "gain": gain,
            "toolpath_points": len(path), "seconds": time.perf_counter() - started,
        }
        if execution:
            # what the controller adds between the points, cut by the nose at the nominal
            # points of the measured area, on top of the residual
            program = rounded(program_for(path, writer, options), options.decimals)
            where = np.flatnonzero(measured_area & ~rejected)
            added = np.full(residual.shape, np.nan)
            added[where] = executed_deviation(path, program, result.xy[where])
            report["executed"] = {k: execution[k] for k in (
                "dialect", "trajectory", "precompensate", "decimals", "predicted_executed",
                "program_points", "angle_step", "max_arc_length")}
            report["predicted_residual_executed"] = pv_rms(residual + added,
                                                           measured_area & ~rejected)
            report["seconds"] = time.perf_counter() - started
        pictures = {"form_error.png": (result.error, "Measured form error"),
                    "correction.png": (correction, "Correction taken off (faded beyond the "
                                       f"measured area, {coverage['uncovered_area_mm2']:.3g} "
                                       "mm^2)"),
                    "filtered_error.png": (np.where(np.isfinite(result.error), filtered, np.nan),
                                           f"Filtered ({filter}, lc {cutoff} mm)"),
                    "predicted_residual.png": (np.where(rejected, np.nan, residual),
                                               "Predicted residual")}
        # everything into a temporary folder renamed at the end: never a half-written pass
        with atomic_path(out, directory=True) as folder:
            folder.mkdir()
            write_cloud(corrected, folder / "corrected.zarr")
            write_toolpath(path, folder / "toolpath.zarr")
            if writer:
                name = f"program{writer.suffix}"
                write_program(path, writer, folder / name, options)
                record_program(folder / "toolpath.zarr", out / name, options, execution)
            for name, (values, title) in pictures.items():
                plot_form_error(result.xy, values, folder / name, title=title)
            (folder / "report.json").write_text(json.dumps(report, indent=2))
            (folder / "report.html").write_text(_html(report, nominal, measured,
                                                      list(pictures)))
    if execution:
        print_execution(execution, tolerance)
    m, r = report["measured_error"], report["predicted_residual"]
    err_console.print(f"measured error PV {m['pv_nm']:.1f} nm, RMS {m['rms_nm']:.1f} nm -> "
                      f"predicted residual PV {r['pv_nm']:.1f} nm, RMS {r['rms_nm']:.1f} nm "
                      f"(outside {AXIS_EXCLUSION_MM} mm of the axis); wrote {out}/",
                      highlight=False)
    c = report["coverage"]
    err_console.print(f"measured {100 * c['measured_fraction']:.1f} % of the part: corrected "
                      f"{c['corrected_area_mm2']:.4g} mm^2, uncovered {c['uncovered_area_mm2']:.4g}"
                      f" mm^2 (kept nominal, the correction faded over {c['taper_mm']:g} mm)",
                      highlight=False)


def _html(report, nominal, measured, pictures) -> str:
    rows = "".join(f"<tr><td>{html.escape(k.replace('_', ' '))}</td><td>{v['pv_nm']:.1f}</td>"
                   f"<td>{v['rms_nm']:.1f}</td></tr>"
                   for k, v in report.items() if isinstance(v, dict) and "pv_nm" in v)
    images = "".join(f'<img src="{p}" style="width:32%">' for p in pictures)
    return (f"<!doctype html><meta charset=utf-8><title>tpkern corrective pass</title>"
            f"<body style='font-family:sans-serif;max-width:1100px'>"
            f"<h1>Corrective pass</h1><p>nominal <code>{html.escape(str(nominal))}</code>, "
            f"measured <code>{html.escape(str(measured))}</code>, gain {report['gain']}, "
            f"filter {html.escape(str(report['filter']))}</p>"
            f"<table border=1 cellpadding=4><tr><th></th><th>PV nm</th><th>RMS nm</th></tr>"
            f"{rows}</table><p>outside {AXIS_EXCLUSION_MM} mm of the axis</p>{images}</body>")


def simulate(
    toolpath: Annotated[Path, typer.Argument(help="Tool path (.csv or .zarr).")],
    nominal: Annotated[Optional[Path], typer.Option(help="Nominal cloud to compare with.")] = None,
    spacing: Annotated[float, typer.Option(help="Grid spacing of the simulated surface, mm.")] = 0.05,
    out: Annotated[Optional[Path], typer.Option("-o", "--out", help="PNG of the error map.")] = None,
    dialect: Annotated[Optional[str], typer.Option(
        help="Cut with this dialect's executed motion (its controller's interpolation between "
             "the points). Default: the dialect `tpkern export` recorded in a .zarr tool "
             "path, else straight lines through the points.", show_default=False)] = None,
    precompensate: Annotated[Optional[Precompensation], typer.Option(
        help="Pre-compensation the program was written with (default: as recorded, else "
             "exact).", show_default=False)] = None,
    decimals: Annotated[Optional[int], typer.Option(
        help="Decimals the program was written with (default: as recorded, else 6).",
        show_default=False)] = None,
    tool_radius: CsvToolOpt = None,
    rake_angle: CsvRakeOpt = None,
) -> None:
    """Cut the tool path in simulation: the nose envelope, feed marks included.

    With a dialect (given, or recorded by `tpkern export` and `tpkern correct`) the tool
    moves as that controller moves it between the points: form_error is then the executed
    cut, form_error_points the cut of straight lines through the points, and
    executed_minus_points what the controller adds (PV, RMS, largest, nm).
    With --nominal both are compared with the nominal surface (outside 0.5 mm of the axis)
    beside the theoretical scallop height.
    """
    from tpkern.nc import program_for
    from tpkern.simulate import executed_toolpath, ideal_toolpath
    from tpkern.store import recorded_program
    from tpkern.trajectory import rounded

    with handle_errors():
        path = read_toolpath(toolpath, tool_radius, rake_angle)
        record = recorded_program(toolpath) if toolpath.suffix.lower() == ".zarr" else None
        recorded = (record or {}).get("options", {})
        name = dialect or (record or {}).get("dialect")
        xy, _ = cartesian_disc(0.98 * float(np.max(path.X)), spacing=spacing)
        # without a dialect: straight lines through the points, as before; with one, the
        # path itself between its points is the reference the executed cut is held to
        cut = simulate_cut(path if name is None else ideal_toolpath(path), xy)
        report = {"points": len(xy), "scallop_flat_nm": scallop_height(
            path.spiral.feed, path.tool.radius) * 1e6}
        outside_axis = np.hypot(*xy.T) >= AXIS_EXCLUSION_MM
        reference = measured_at(load_cloud(nominal).points, xy) if nominal else None
        if reference is not None:
            # form_error: what the machine cuts (the executed motion where a dialect is known)
            report["form_error" if name is None else "form_error_points"] = pv_rms(
                cut - reference, outside_axis)
        shown = cut
        if name is not None:
            writer = get_registry().dialect(name)
            options = nc_options_from(
                decimals if decimals is not None else recorded.get("decimals", 6), 1, 1, "tip",
                0.0, recorded.get("spindle_rpm", 20.0), str(toolpath),
                Precompensation(precompensate).value if precompensate is not None
                else recorded.get("precompensate", "exact"))
            program = rounded(program_for(path, writer, options), options.decimals)
            executed_cut = simulate_cut(executed_toolpath(path, program), xy)
            report["dialect"] = {"name": name, "trajectory": writer.trajectory,
                                 "precompensate": program.precompensate,
                                 "decimals": options.decimals,
                                 "from": "given" if dialect else "recorded by export"}
            added = (executed_cut - cut)[outside_axis & np.isfinite(cut)]
            report["executed_minus_points"] = {**pv_rms(executed_cut - cut, outside_axis),
                                               "max_abs_nm": float(np.abs(added).max() * 1e6)}
            if reference is not None:
                report["form_error"] = pv_rms(executed_cut - reference, outside_axis)
            shown = executed_cut
        if out and reference is not None:
            plot_form_error(xy, shown - reference, out, title="Simulated cut - nominal"
                            + (f" ({name})" if name else ""))
    typer.echo(json.dumps(report, indent=2))
