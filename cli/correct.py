"""tpkern correct, error, simulate: the corrective-machining loop on the command line."""
from __future__ import annotations

import html
import json
import time
from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer

from tpkern import runtime
from tpkern.correction import compensate, filter_error, form_error, measured_at, pv_rms
from tpkern.io import read_toolpath, write_cloud, write_toolpath
from tpkern.nc import write_program
from tpkern.plots import plot_form_error
from tpkern.registry import get_registry
from tpkern.sampling import cartesian_disc
from tpkern.simulate import scallop_height, simulate_cut
from tpkern.toolpath import generate_toolpath
from tpkern.types import Spiral, Tool

from ._common import err_console, handle_errors, load_cloud, nc_options_from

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
) -> None:
    """Form error of a measurement against the nominal cloud: PV and RMS in nm.

    Example: tpkern error scan.x3p nominal.zarr -o form_error.png
    """
    with handle_errors():
        nom = load_cloud(nominal)
        result = form_error(load_cloud(measured), nom, remove=_remove(remove), register=register)
        stats = pv_rms(result.error, np.hypot(*result.xy.T) >= AXIS_EXCLUSION_MM)
        if out:
            plot_form_error(result.xy, result.error, out, title="Form error")
    typer.echo(json.dumps({"form_error": stats, "removed": result.removed,
                           "registration": result.registration}, indent=2))


def correct(
    nominal: Annotated[Path, typer.Argument(help="Nominal cloud (gridded, for filtering).")],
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
    feed: Annotated[float, typer.Option(help="Feed per revolution, mm/rev.")] = 0.01,
    angle_step: Annotated[float, typer.Option(help="Degrees between points.")] = 1.0,
    r_out: Annotated[Optional[float], typer.Option(help="Spiral start radius, mm.")] = None,
    dialect: Annotated[Optional[str], typer.Option(help="Also write an NC program.")] = None,
    spindle_rpm: Annotated[float, typer.Option(help="Spindle speed for the program.")] = 20.0,
    arch: Annotated[str, typer.Option(help="cpu, cuda or auto.")] = "cpu",
) -> None:
    """One corrective pass: form error, filter, compensated cloud, new tool path, report.

    corrected = nominal - gain * filtered(measured - nominal). The report gives PV and RMS of
    the measured error, of the filtered error, and the predicted residual (what stays when
    the machine repeats its error), outside 0.5 mm of the axis.

    Example: tpkern correct nominal.zarr scan.x3p -o pass2 --cutoff 0.8 --dialect power-pmac
    """
    with handle_errors():
        started = time.perf_counter()
        runtime.init(arch)
        writer = get_registry().dialect(dialect) if dialect else None
        nom = load_cloud(nominal)
        result = form_error(load_cloud(measured), nom, remove=_remove(remove), register=register)
        filtered, filter_report = filter_error(nom, result.error, cutoff, filter, order)
        corrected = compensate(nom, filtered, gain)
        path = generate_toolpath(corrected, tool=Tool(radius=tool_radius),
                                 spiral=Spiral(r_out=r_out, feed=feed, angle_step=angle_step))
        out.mkdir(parents=True, exist_ok=True)
        write_cloud(corrected, out / "corrected.zarr")
        write_toolpath(path, out / "toolpath.zarr")
        if writer:
            write_program(path, writer, out / f"program{writer.suffix}",
                          nc_options_from(6, 1, 1, "tip", 0.0, spindle_rpm, str(nominal)))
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
            "rejected_points": int(rejected.sum()),
            "removed": result.removed, "registration": result.registration,
            "filter": filter_report, "gain": gain,
            "toolpath_points": len(path), "seconds": time.perf_counter() - started,
        }
        pictures = {"form_error.png": (result.error, "Measured form error"),
                    "filtered_error.png": (np.where(np.isfinite(result.error), filtered, np.nan),
                                           f"Filtered ({filter}, lc {cutoff} mm)"),
                    "predicted_residual.png": (np.where(rejected, np.nan, residual),
                                               "Predicted residual")}
        for name, (values, title) in pictures.items():
            plot_form_error(result.xy, values, out / name, title=title)
        (out / "report.json").write_text(json.dumps(report, indent=2))
        (out / "report.html").write_text(_html(report, nominal, measured, list(pictures)))
    m, r = report["measured_error"], report["predicted_residual"]
    err_console.print(f"measured error PV {m['pv_nm']:.1f} nm, RMS {m['rms_nm']:.1f} nm -> "
                      f"predicted residual PV {r['pv_nm']:.1f} nm, RMS {r['rms_nm']:.1f} nm "
                      f"(outside {AXIS_EXCLUSION_MM} mm of the axis); wrote {out}/",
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
) -> None:
    """Cut the tool path in simulation: the nose envelope, feed marks included.

    With --nominal the simulated surface is compared with the nominal one (PV, RMS outside
    0.5 mm of the axis) beside the theoretical scallop height.
    """
    with handle_errors():
        path = read_toolpath(toolpath)
        xy, _ = cartesian_disc(0.98 * float(np.max(path.X)), spacing=spacing)
        cut = simulate_cut(path, xy)
        report = {"points": len(xy), "scallop_flat_nm": scallop_height(
            path.spiral.feed, path.tool.radius) * 1e6}
        if nominal:
            reference = measured_at(load_cloud(nominal).points, xy)
            diff = cut - reference
            report["form_error"] = pv_rms(diff, np.hypot(*xy.T) >= AXIS_EXCLUSION_MM)
            if out:
                plot_form_error(xy, diff, out, title="Simulated cut - nominal")
    typer.echo(json.dumps(report, indent=2))
