"""tpkern correct, error, simulate: the corrective-machining loop on the command line."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Optional

import typer

from tpkern.correction.corrective_pass import (
    AXIS_EXCLUSION_MM,
    CorrectiveJob,
    corrective_pass,
    form_error_report,
)
from tpkern.correction.simulate import simulate_file
from tpkern.io.placement import Placement
from tpkern.method import Interpolation, resolve_method
from tpkern.pages.errors import correct_page
from tpkern.tool.tool_set import parse_tool_offset
from tpkern.types import Spiral

from ._common import handle_errors, progress_bar, start_backend
from .options import (
    AngleStepOpt,
    ApertureOpt,
    ArchOpt,
    CenterOpt,
    CSignOpt,
    CsvRakeOpt,
    CsvToolOpt,
    DecimalsOpt,
    DialectOpt,
    FeedOpt,
    FilterKind,
    FlipZOpt,
    IncludedAngleOpt,
    InterpOpt,
    MachineOpt,
    MaxArcOpt,
    Precompensation,
    PrecompOpt,
    RakeOpt,
    RInOpt,
    ROutOpt,
    RpmOpt,
    ToleranceOpt,
    ToolEdgeOpt,
    ToolOffsetOpt,
    ToolRadiusOpt,
    UnitsOpt,
    XSignOpt,
    ZOffsetOpt,
    ZReference,
    ZRefOpt,
    nc_options,
    tool_and_edge,
)
from .summary import print_execution, say

RemoveOpt = Annotated[str, typer.Option(help="Remove piston and/or tilt: 'piston,tilt', "
                                        "'piston' or 'none'.")]
RegisterOpt = Annotated[bool, typer.Option(help="Fit an x/y shift and rotation first.")]
MeasuredArg = Annotated[Path, typer.Argument(help="Measured cloud (any grid source).")]
MeasuredListArg = Annotated[list[Path], typer.Argument(
    help="Measured cloud(s) (any grid source). Several: parts cut with one program; their "
         "scatter is what does not repeat, and each band of wavelengths takes the gain its "
         "repeatability earns.")]
CutoffOpt = Annotated[float, typer.Option(help="Filter cut-off wavelength, mm.")]
FilterOpt = Annotated[FilterKind, typer.Option(help="The error's filter.")]
OrderOpt = Annotated[int, typer.Option(help="Regression order of the filter: 2 follows the "
                                       "form's slope and curvature to the rim; 0 is the "
                                       "classic Gaussian mean.")]
StrictOpt = Annotated[bool, typer.Option(
    help="Make an excess of the --machine profile an error: nothing written.")]
GainOpt = Annotated[float, typer.Option(
    help="Fraction of the filtered error taken off (with several measurements or "
         "--repeatability: the most any band may take).")]
RepeatabilityOpt = Annotated[Optional[float], typer.Option(
    help="The machine's repeatability, nm RMS (parts cut with one program differ by sqrt 2 "
         "of it): one measurement then takes gains by band too.", show_default=False)]


def removed(option: str) -> tuple[str, ...]:
    return tuple(r.strip() for r in option.split(",") if r.strip() and r.strip() != "none")


def error(
    measured: MeasuredArg, nominal: Annotated[Path, typer.Argument(help="Nominal cloud.")],
    remove: RemoveOpt = "piston,tilt", register: RegisterOpt = False,
    out: Annotated[Optional[Path], typer.Option("-o", "--out",
                                                help="PNG map of the error.")] = None,
    report_file: Annotated[Optional[Path], typer.Option(
        "--json", help="Keep the full record (every Zernike term, the ISO figures, what was "
                       "removed) in this JSON file; '-' prints it instead of the summary.")
    ] = None,
    page: Annotated[Optional[Path], typer.Option(
        "--html", help="The report as a page (map, profile, Zernike terms, ISO 10110-5); "
                       "default: report.html beside -o's map.", show_default=False)] = None,
    center: CenterOpt = None, aperture: ApertureOpt = None, flip_z: FlipZOpt = False,
    units: UnitsOpt = None,
) -> None:
    """Form error of a measurement against the nominal cloud: PV and RMS in nm, the Fringe
    Zernike terms Z1...Z37 (normalised to the measured aperture) and the ISO 10110-5 figures
    (sagitta deviation, irregularity, rotationally symmetric irregularity, RMSt/i/a).

    The placement options (--center, --aperture, --flip-z, --units) act on the measurement,
    to put it in the nominal's frame.

    Example: tpkern error scan.x3p nominal.zarr -o form_error.png
    """
    with handle_errors():
        from tpkern.pages.errors import form_error_with_page

        page = page or (out.parent / "report.html" if out else None)
        placement = Placement(center, aperture, flip_z, units)
        with progress_bar() as progress:
            if page is None:
                report = form_error_report(measured, nominal, remove=removed(remove),
                                           register=register, placement=placement,
                                           picture=out, progress=progress)
            else:
                report = form_error_with_page(measured, nominal, page, remove=removed(remove),
                                              register=register, placement=placement,
                                              picture=out, progress=progress)
        if report_file is not None and str(report_file) != "-":
            from tpkern.io.atomic import atomic_path

            with atomic_path(report_file) as tmp:
                tmp.write_text(json.dumps(report, indent=2))
    if report_file is not None and str(report_file) == "-":
        typer.echo(json.dumps(report, indent=2))
        return
    for line in form_error_lines(report):
        typer.echo(line)


SHOWN_TERMS = 6       # the largest Zernike terms the summary names


def form_error_lines(report: dict) -> list[str]:
    """The few lines a person reads of `tpkern error`'s record (its keys, in words, nm)."""
    form, iso = report["form_error"], report["iso10110_5"]
    lines = [f"form error outside {AXIS_EXCLUSION_MM} mm of the axis: PV {form['pv_nm']:.2f} "
             f"nm, RMS {form['rms_nm']:.2f} nm, PVr {form['pvr_nm']:.2f} nm ({iso['points']:,} "
             "points)"]
    removed = report.get("removed") or {}
    if removed:
        words = {"piston": ("piston", 1e6, "nm"), "tilt_x": ("tilt about y (x slope)", 1e6,
                                                           "urad"),
                 "tilt_y": ("tilt about x (y slope)", 1e6, "urad")}
        lines.append("removed: " + ", ".join(
            f"{words[k][0]} {v * words[k][1]:.4g} {words[k][2]}" for k, v in removed.items()
            if k in words))
    rigid = (report.get("registration") or {}).get("rigid") or {}
    if rigid:
        shown = []
        for name, p in rigid.items():
            if not isinstance(p, dict) or not p.get("observable"):
                continue
            scale, unit = (1e3, "um") if p["unit"] == "mm" else (math.pi / 180 * 1e6, "urad")
            shown.append(f"{name} {p['value'] * scale:+.3g} +/- {p['u'] * scale:.2g} {unit}")
        unseen = (report["registration"].get("unobservable") or [])
        lines.append("registered: " + ", ".join(shown)
                     + (f"; not shown by this part: {', '.join(unseen)}" if unseen else ""))
    from tpkern.correction.figures import TERM_FLOOR_NM

    zernike = report["zernike_fringe"]
    terms = sorted((t for t in zernike["terms"] if t["term"] != "Z1"),
                   key=lambda t: -abs(t["nm"]))
    big = [t for t in terms if abs(t["nm"]) >= TERM_FLOOR_NM][:SHOWN_TERMS]
    lines.append(f"largest Fringe Zernike terms (normalised to r = "
                 f"{zernike['normalisation_radius_mm']:.4g} mm): "
                 + (", ".join(f"{t['term']} {t['nm']:+.2f} nm" for t in big)
                    or f"none above {TERM_FLOOR_NM} nm"))
    lines.append(f"ISO 10110-5: sagitta deviation {iso['sagitta_deviation_nm']:.2f} nm, "
                 f"irregularity {iso['irregularity_nm']:.2f} nm, rotationally symmetric "
                 f"irregularity {iso['rotationally_symmetric_irregularity_nm']:.2f} nm; RMSt "
                 f"{iso['rms_total_nm']:.2f}, RMSi {iso['rms_irregularity_nm']:.2f}, RMSa "
                 f"{iso['rms_asymmetric_nm']:.2f} nm")
    lines.append("the full record: --json FILE (or --json - to print it)")
    return lines


def correct(
    nominal: Annotated[Path, typer.Argument(help="Nominal cloud: a height map (NaN outside the "
                                            "part) or scattered points (filtered on a lattice).")],
    measured: MeasuredListArg,
    out: Annotated[Path, typer.Option("-o", "--out", help="Folder for the corrected cloud, "
                                      "tool path, program, pictures and report.")],
    gain: GainOpt = 1.0, repeatability: RepeatabilityOpt = None,
    cutoff: CutoffOpt = 0.8, filter: FilterOpt = FilterKind.robust, order: OrderOpt = 2,
    remove: RemoveOpt = "piston,tilt", register: RegisterOpt = False,
    tool_radius: ToolRadiusOpt = 1.0, rake_angle: RakeOpt = 0.0, feed: FeedOpt = 0.01,
    angle_step: AngleStepOpt = 1.0, r_out: ROutOpt = None, r_in: RInOpt = 0.0,
    max_arc: MaxArcOpt = None, interp: InterpOpt = Interpolation.high_order,
    dialect: DialectOpt = None, decimals: DecimalsOpt = 6, x_sign: XSignOpt = 1,
    c_sign: CSignOpt = 1, z_reference: ZRefOpt = ZReference.tip, z_offset: ZOffsetOpt = 0.0,
    spindle_rpm: RpmOpt = None, precompensate: PrecompOpt = Precompensation.exact,
    tolerance: ToleranceOpt = None, machine: MachineOpt = None,
    strict: StrictOpt = False, arch: ArchOpt = None, center: CenterOpt = None,
    aperture: ApertureOpt = None,
    flip_z: FlipZOpt = False, units: UnitsOpt = None, tool_edge: ToolEdgeOpt = None,
    included_angle: IncludedAngleOpt = None,
    axes: Annotated[str, typer.Option(
        help="xzc (three axes), xz (X-Z, the spindle in velocity mode) or auto (X-Z where "
             "the corrected part is rotationally symmetric), as `tpkern toolpath --axes`; "
             "xzc by default, as before.")] = "xzc",
    tool_offset: ToolOffsetOpt = None,
) -> None:
    """One corrective pass: form error, filter, compensated cloud, new tool path, report.

    corrected = nominal - gain * filtered(measured - nominal) on the part: NaN nodes of a
    nominal height map are outside it, and part points beyond the measurement keep their
    height with the correction faded to zero over one cut-off (correction.png shows it). The
    report gives PV and RMS of the measured and the filtered error and the predicted residual,
    outside 0.5 mm of the axis; with --dialect also what the controller adds between the
    points (--tolerance picks the step for a budget). The placement options act on the
    measurement.

    Several measurements or --repeatability: each band of wavelengths takes the gain
    S_rep / (S_rep + S_nonrep / n) (report.json's "repeatability"); a loop: `tpkern loop`.

    Example: tpkern correct nominal.zarr scan.x3p -o pass2 --cutoff 0.8 --dialect power-pmac
    """
    with handle_errors():
        start_backend(arch)
        tool, edge = tool_and_edge(tool_radius, rake_angle, tool_edge, included_angle)
        job = CorrectiveJob(
            nominal=nominal, measured=measured[0], out=out, gain=gain, cutoff=cutoff,
            more_measured=tuple(measured[1:]), repeatability=repeatability,
            filter=FilterKind(filter).value, order=order, remove=removed(remove),
            register=register, tool=tool, tool_edge=edge,
            spiral=Spiral(r_out, r_in, feed, angle_step, max_arc_length=max_arc),
            method=resolve_method(interp), placement=Placement(center, aperture, flip_z, units),
            dialect=dialect, nc=nc_options(decimals, x_sign, c_sign, z_reference, z_offset,
                                           spindle_rpm, nominal, precompensate),
            tolerance=tolerance, machine=machine, strict=strict, axes=axes,
            tool_offset=parse_tool_offset(tool_offset))
        with progress_bar() as progress:
            result = corrective_pass(job, page=correct_page, progress=progress)
    if result.execution:
        print_execution(result.execution, tolerance)
    say_pass(result.report, out)


def say_pass(report: dict, out: Path) -> None:
    m, r, c = (report[k] for k in ("measured_error", "predicted_residual", "coverage"))
    executed = report.get("predicted_residual_executed")
    say(f"measured error PV {m['pv_nm']:.2f} nm, RMS {m['rms_nm']:.2f} nm -> predicted "
        f"residual, geometric (the corrected cloud's points) PV {r['pv_nm']:.2f} nm, RMS "
        f"{r['rms_nm']:.2f} nm" + (f"; executed (as the controller moves) PV "
                                   f"{executed['pv_nm']:.2f} nm, RMS {executed['rms_nm']:.2f} "
                                   "nm" if executed else "")
        + f" (outside {AXIS_EXCLUSION_MM} mm of the axis); wrote {out}/")
    say(f"measured {100 * c['measured_fraction']:.1f} % of the part: corrected "
        f"{c['corrected_area_mm2']:.4g} mm^2, uncovered {c['uncovered_area_mm2']:.4g} mm^2 "
        f"(kept nominal, the correction faded over {c['taper_mm']:g} mm)")


def simulate(
    toolpath: Annotated[Path, typer.Argument(help="Tool path (.csv or .zarr).")],
    nominal: Annotated[Optional[Path], typer.Option(help="Nominal cloud to compare with.")] = None,
    spacing: Annotated[float, typer.Option(
        help="Grid spacing of the simulated surface, mm.")] = 0.05,
    out: Annotated[Optional[Path], typer.Option("-o", "--out",
                                                help="PNG of the error map.")] = None,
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
    tool_radius: CsvToolOpt = None, rake_angle: CsvRakeOpt = None,
    tool_edge: Annotated[Optional[Path], typer.Option(
        help="Cut with the measured tool edge (the file `toolpath --tool-edge` took) instead "
             "of a perfect circle.", show_default=False)] = None,
) -> None:
    """Cut the tool path in simulation: the nose envelope, feed marks included.

    With a dialect (given, or recorded by `tpkern export` and `tpkern correct`) the tool
    moves as that controller moves it between the points: form_error is then the executed
    cut, form_error_points the cut of straight lines through the points, and
    executed_minus_points what the controller adds (PV, RMS, largest, nm).
    With --nominal both are compared with the nominal surface (outside 0.5 mm of the axis)
    beside the theoretical scallop height.
    """
    with handle_errors():
        from tpkern.pages.errors import simulate_with_page

        chosen = None if precompensate is None else Precompensation(precompensate).value
        if out is not None and nominal is not None:  # a map: its page beside it
            report = simulate_with_page(
                toolpath, out.parent / "report.html", nominal=nominal, spacing=spacing,
                dialect=dialect, precompensate=chosen, decimals=decimals,
                tool_radius=tool_radius, rake_angle=rake_angle, picture=out,
                tool_edge=tool_edge)
        else:
            report = simulate_file(
                toolpath, nominal=nominal, spacing=spacing, dialect=dialect,
                precompensate=chosen, decimals=decimals, tool_radius=tool_radius,
                rake_angle=rake_angle, picture=out, tool_edge=tool_edge)
    typer.echo(json.dumps(report, indent=2))
