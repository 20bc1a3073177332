"""The pages of what is measured and corrected: `tpkern error`, `tpkern simulate --nominal`,
`tpkern correct` and `tpkern loop next`. Each shows its maps as an interferometer does, with
the Fringe Zernike terms and the ISO 10110-5 figures of the form error."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from ..correction.figures import TERM_FLOOR_NM
from ..correction.form_error import AXIS_EXCLUSION_MM
from .report import MapPanel, Page, one_line, write_report


def error_page(report: dict, xy: np.ndarray, error: np.ndarray, inputs: list,
               outputs: list, title: str = "Form error") -> Page:
    """The page of `tpkern error`: the map, its Zernike terms and ISO 10110-5 figures."""
    radius = report.get("zernike_fringe", {}).get("normalisation_radius_mm") or float(
        np.hypot(*xy[np.isfinite(error)].T).max())
    page = Page(title, inputs=inputs, outputs=outputs,
                maps=[MapPanel("Form error (measured - nominal)", xy, error, radius,
                               axis_excluded_mm=AXIS_EXCLUSION_MM)])
    drawing_tables(page, report)
    return page


def form_error_with_page(measured: Path, nominal: Path, page: Path, **options) -> dict:
    """`tpkern error` with its page: the report (:func:`tpkern.correction.form_error_report`)
    and ``page`` beside the files it wrote."""
    from ..correction.corrective_pass import form_error_report
    from ..progress import one_step

    report, xy, error = form_error_report(measured, nominal, with_map=True, **options)
    written = [p for p in (options.get("picture"),) if p is not None]
    with one_step(options.get("progress"), "report.html"):
        write_report(error_page(report, xy, error, [measured, nominal], written), page)
    return report


def simulate_with_page(toolpath: Path, page: Path, **options) -> dict:
    """`tpkern simulate --nominal` with its page: the cut's error map and its figures."""
    from ..correction.corrective_pass import drawing_figures
    from ..correction.simulate import simulate_file

    report, xy, error = simulate_file(toolpath, with_map=True, **options)
    if error is not None:
        figures = drawing_figures(xy, error)
        written = [p for p in (options.get("picture"),) if p is not None]
        inputs = [toolpath] + [p for p in (options.get("nominal"),) if p is not None]
        view = error_page(figures, xy, error, inputs, written, title="Simulated cut")
        view.maps[0].title = "Simulated cut - nominal"
        view.facts = {k: one_line(v) for k, v in report.items()}
        write_report(view, page)
    return report


def drawing_tables(page: Page, figures: dict, what: str = "") -> None:
    """The Fringe Zernike terms and the ISO 10110-5 figures (as drawing_figures gives them)."""
    zernike = figures.get("zernike_fringe")
    if zernike:
        page.tables.append((f"Fringe Zernike terms{what} (normalisation radius "
                            f"{zernike['normalisation_radius_mm']:.4g} mm, peak nm; below "
                            f"{TERM_FLOOR_NM} nm: -)", ["term", "n", "m", "nm"],
                            [[t["term"], t["n"], t["m"],
                              t["nm"] if abs(t["nm"]) >= TERM_FLOOR_NM else "-"]
                             for t in zernike["terms"]]))
    iso: Optional[dict] = figures.get("iso10110_5")
    if iso:
        page.tables.append((f"ISO 10110-5 figures{what} (nm of surface)", ["figure", "value"],
                            [[k.replace("_", " "), v] for k, v in iso.items()]))


def folder_files(folder: Path) -> list:
    """What a pass's folder holds, for the page's links (the page itself left out)."""
    return [p for p in sorted(Path(folder).iterdir()) if p.name != "report.html"]


def pass_maps(view) -> list:
    radius = float(np.hypot(*view.xy[np.isfinite(next(iter(view.maps.values()))[0])].T).max())
    return [MapPanel(title, view.xy, values, radius, axis_excluded_mm=AXIS_EXCLUSION_MM)
            for values, title in view.maps.values()]


# one name for each figure, on the page as on the console (cli/correct.py)
RESIDUAL_NAMES = {
    "measured_error": "measured error",
    "filtered_error": "filtered error",
    "predicted_residual": "predicted residual, geometric (the corrected cloud's points)",
    "predicted_residual_executed": "predicted residual, executed (as the controller moves)",
}


def correct_page(folder: Path, view) -> None:
    """``report.html`` of `tpkern correct` (a :data:`tpkern.correction.PageWriter`): the
    measured, filtered, residual and correction maps, the measured error's Zernike terms
    and ISO 10110-5 figures, the gains by band, and the new program."""
    from ..correction.corrective_pass import drawing_figures
    from .paths import program_figures

    report = view.report
    facts = {"gain": report["gain"], "filter": one_line(report["filter"]),
             "toolpath points": report["toolpath_points"],
             "rejected points (outliers)": report["rejected_points"],
             "coverage": one_line(report["coverage"]), "seconds": round(report["seconds"], 2)}
    for key, name in RESIDUAL_NAMES.items():
        if key in report:
            facts[f"{name}, PV / RMS nm (outside {AXIS_EXCLUSION_MM:g} mm of the axis)"] = (
                f"{report[key]['pv_nm']:.2f} / {report[key]['rms_nm']:.2f}")
    page = Page("Corrective pass", inputs=view.inputs, outputs=folder_files(folder),
                facts=facts, maps=pass_maps(view))
    measured = next(iter(view.maps.values()))[0]
    drawing_tables(page, drawing_figures(view.xy, measured), " of the measured error")
    bands = (report.get("repeatability") or {}).get("bands", [])
    if bands:
        page.tables.append(band_table(bands))
    program_lines(page, report.get("program"))
    if view.dialect:
        program_figures(page, view.path, view.dialect, view.options)
    write_report(page, folder / "report.html")


def program_lines(page: Page, program: Optional[dict]) -> None:
    """The new program's cycle time, spindle and limits, in the console's words."""
    if program and program.get("lines"):
        page.tables.append(("The new program (as the console says)", ["", ""],
                            [[k + 1, line] for k, line in enumerate(program["lines"])]))
        if program.get("cycle_s") is not None:
            page.facts["cycle time s (the new program)"] = round(float(program["cycle_s"]), 2)


def band_table(bands: list) -> tuple:
    return ("Gains by band of wavelengths", ["wavelengths", "mean nm", "repeatable nm",
                                            "non-repeatable nm", "gain"],
            [[b["wavelengths"], b["mean_rms_nm"], b["repeatable_rms_nm"],
              b["nonrepeatable_rms_nm"], b["gain"]] for b in bands])


def loop_page(folder: Path, view) -> None:
    """``report.html`` of a loop's pass (a :data:`tpkern.correction.PageWriter`): the figures
    against the non-repeatable floor, the maps, the gains by band and the trend, the
    registration with its uncertainties, the repeatable error's Zernike terms, the program."""
    from .paths import program_figures
    from .program import svg_text

    report = view.report
    gains = report["gains"]
    facts = {"pass": report["number"], "from the measurements of pass": report["measured_pass"],
             "measured in band, RMS nm": report["measured_rms_nm"],
             "predicted for it, RMS nm": report.get("predicted_rms_nm") or "-",
             "non-repeatable floor, RMS nm": gains["floor_rms_nm"],
             "floor from": gains["nonrepeatable_from"],
             "next pass predicted, RMS nm": gains["predicted_next_rms_nm"],
             "flagged (worse than predicted: next gain lowered)": bool(report["flagged"])}
    page = Page(f"Corrective loop, pass {report['number']}", inputs=view.inputs,
                outputs=folder_files(folder), facts=facts, maps=pass_maps(view))
    page.tables.append(band_table(gains["bands"]))
    page.figures.append(("Gains and trend", "The gain each band of wavelengths takes, and the "
                         "measured RMS against the non-repeatable floor over the passes.",
                         svg_text(gains_and_trend(gains["bands"], report["trend"]))))
    names = ("dx", "dy", "dz", "tilt_x", "tilt_y", "clocking")
    page.tables.append(("Registration of each measurement (value +- standard uncertainty)",
                        ["#", *names],
                        [[i + 1, *[f"{r[n]['value']:.6g} +- {r[n]['u']:.2g} {r[n]['unit']}"
                                   if r[n]["observable"] else "not observable" for n in names]]
                         for i, r in enumerate(report["registration"])]))
    page.tables.append(("Repeatable error taken off, Fringe Zernike (peak nm)", ["term", "nm"],
                        [[z["term"], z["nm"]] for z in report["zernike_repeatable"]]))
    tool_set = report.get("tool_set") or {}
    if tool_set.get("dx_um") is not None or tool_set.get("not_shown"):
        rows = [["dx um", _plus_minus(tool_set, "dx")], ["dh um", _plus_minus(tool_set, "dh")]]
        rows += [["to do", line] for line in tool_set.get("correction", [])]
        rows += [["not shown", line] for line in tool_set.get("not_shown", [])]
        page.tables.append(("The tool set these parts show (tpkern toolset)", ["", ""], rows))
    program_lines(page, report.get("program"))
    program_figures(page, view.path, view.dialect, view.options)
    write_report(page, folder / "report.html")


def _plus_minus(record: dict, name: str) -> str:
    value, sigma = record.get(f"{name}_um"), record.get(f"{name}_sigma_um")
    return "-" if value is None else f"{value:+.4f} +/- {sigma:.4f}"


def gains_and_trend(bands: list, trend: list):
    from ..plots import _pyplot

    fig, (left, right) = _pyplot().subplots(1, 2, figsize=(10, 3.4))
    left.bar(range(len(bands)), [b["gain"] for b in bands], color="#4477aa")
    left.set_xticks(range(len(bands)), [b["wavelengths"] for b in bands], rotation=20,
                    fontsize=8)
    left.set(ylim=(0, 1.05), ylabel="gain", title="Gain by band of wavelengths")
    passes = [t["pass"] for t in trend]
    right.plot(passes, [t["measured_rms_nm"] for t in trend], "o-", label="measured (in band)")
    right.plot(passes, [t["floor_rms_nm"] for t in trend], "s--", label="non-repeatable floor")
    right.set(xlabel="pass", ylabel="RMS nm", title="Trend over passes")
    right.legend(fontsize=8)
    return fig
