"""The pages of tool paths and programs: `tpkern toolpath`, `tpkern export` and
`tpkern fts-table`. Each shows the path over XY, what the controller's motion adds between
the points against the radius (the written dialect beside one of every other kind of motion),
the axes against the machine profile's limits, and the program's size and cycle time."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from ..progress import ProgressCallback, one_step
from .report import MapPanel, Page, one_line, write_report

# a program's facts on its page, in words (the JSON keeps its keys)
PROGRAM_FACTS = {"dialect": "dialect", "trajectory": "motion between the points",
                 "precompensate": "pre-compensation", "decimals": "decimals",
                 "program_points": "program points", "cycle_s": "cycle time s",
                 "angle_step": "angle step deg",
                 "predicted_executed": "predicted executed error (nm)"}


def program_figures(page: Page, path, dialect: Optional[str], options) -> None:
    """The path over XY, the executed error against the radius per kind of motion, and
    (with a dialect) the axes' velocity and acceleration against the limits of the machine
    profile the options carry."""
    from ..io.nc import program_for
    from ..plugin.dialects import NCOptions
    from ..plugin.registry import get_registry
    from .program import dynamics_svg, executed_by_radius, executed_svg, path_svg

    if path is None or len(path) < 2:
        return
    options = options or NCOptions()
    profile = options.machine
    # the written program once, for both its executed error and its axes
    program = program_for(path, get_registry().dialect(dialect), options) if dialect else None
    caption, svg = path_svg(path)
    page.figures.append(("The path over XY", caption, svg))
    curves = executed_by_radius(path, options, dialect, program)
    page.figures.append((
        "Executed error against the radius, per kind of motion",
        f"The largest |executed Z - path| in each ring, nm, with {options.decimals} decimals: "
        "straight lines (G01), the controller's B-spline, PVT cubics"
        + (f"; {dialect} is the program written." if dialect else "."),
        executed_svg(curves, dialect)))
    if program is not None and not program.stepped:
        page.maps.extend(speed_maps(program, profile))
    if program is not None:
        limits = "" if profile is None else f", the limits of {profile.source or profile.name}"
        page.figures.append((
            "The axes against the radius",
            f"Largest |velocity| and |acceleration| in each ring over the cut{limits} dashed "
            "(straight lines: the steps spread over one segment).",
            dynamics_svg(program, profile)))


SPEED_SAMPLES = 300_000  # executed samples a speed map is drawn from, at most


def speed_maps(program, profile=None) -> list:
    """What the schedule does, over XY: Z's speed (mm/s, or its share of the Z velocity
    limit where the profile gives one) and, for a timed program, the spindle's rpm; from the
    executed motion over the cut."""
    from ..controller.trajectory import executed

    k0, k1 = program.cut
    knots = np.linspace(k0, k1, int(min(SPEED_SAMPLES, 2 * (k1 - k0) + 1)))
    X, C = executed(program, knots, "X"), executed(program, knots, "C")
    theta = -np.radians(C)
    xy = np.column_stack([X * np.cos(theta), X * np.sin(theta)])
    radius = float(np.abs(X).max(initial=0.0)) or 1.0
    vz = np.abs(executed(program, knots, "Z", 1))
    limit = getattr(profile.axes.get("Z"), "velocity", None) if profile is not None else None
    panels = [MapPanel("Z speed over XY" + (" (share of its limit, %)" if limit else ", mm/s"),
                       xy, vz, radius, scale=100.0 / limit if limit else 1.0,
                       unit="%" if limit else "mm/s", profile=False)]
    if program.timing is not None:
        rpm = np.abs(executed(program, knots, "C", 1)) / 6.0
        panels.append(MapPanel("Spindle speed over XY, rpm", xy, rpm, radius, scale=1.0,
                               unit="rpm", profile=False))
    return panels


def program_facts(execution: dict, program: Path) -> dict:
    facts = {words: one_line(execution[key]) for key, words in PROGRAM_FACTS.items()
             if key in execution}
    if Path(program).is_file():
        facts["program bytes"] = f"{Path(program).stat().st_size:,}"
    return facts


def dynamics_table(page: Page, execution: dict) -> None:
    dynamics = execution.get("dynamics") or {}
    rows = [[axis, name, float(peak)] for axis, kinds in dynamics.get("peaks", {}).items()
            for name, peak in kinds.items() if not isinstance(peak, bool)]
    if not rows:
        return
    over = dynamics.get("excess", []) + dynamics.get("jerk_over", [])
    title = ("The axes' peaks (no machine profile given)" if not dynamics.get("profile")
             else f"The axes' peaks under the machine profile ({dynamics.get('profile')}): "
             + ("; ".join(over) if over else "every limit kept"))
    page.tables.append((title, ["axis", "quantity", "peak (mm or deg, per s, s^2, s^3)"], rows))


def tip_height_map(path) -> MapPanel:
    return MapPanel("Tool tip height Z over XY (the spiral's points)",
                    np.column_stack([path.x, path.y]), path.Z, float(path.spiral.r_out),
                    scale=1e3, unit="um")


def toolpath_page(result, cloud: Path) -> Page:
    """The page of `tpkern toolpath`: the run's facts, the path's height over XY (in memory),
    the path drawn, what the program makes the controller do, and the axes."""
    summary = result.summary
    stats = summary.stats
    facts = {"output": str(result.out), "spiral points": summary.points,
             "r_out mm": summary.spiral.r_out, "feed mm": summary.spiral.feed,
             "tool radius mm": summary.tool.radius, "rake angle deg": summary.tool.rake_angle,
             "method": f"{stats.interp}, {stats.normals} normals, k {stats.neighbours}",
             "points read / used": f"{stats.points_read:,} / {stats.points_used:,}",
             "seconds": round(float(result.seconds.get("total", 0.0)), 2)}
    execution = result.execution or {}
    facts.update(program_facts(execution, result.out) if execution else {})
    page = Page("Tool path", inputs=[cloud], outputs=[result.out], facts=facts)
    if result.path is not None:
        path = result.path
        page.maps.append(tip_height_map(path))
        if not execution.get("two_axis") and "passes" not in execution:
            program_figures(page, path, execution.get("dialect"), result.options)
    elif getattr(result, "preview", None) is not None and len(result.preview) > 1:
        # a tiled run: its path kept one point in preview_stride as it was written
        from .program import path_svg

        preview, every = result.preview, result.preview_stride
        panel = tip_height_map(preview)
        panel.title += f", one point in {every}" if every > 1 else ""
        page.maps.append(panel)
        caption, svg = path_svg(preview)
        page.figures.append(("The path over XY", caption + (
            f" Of the tiled run's path as written, one point in {every}." if every > 1
            else ""), svg))
        page.facts["page drawn from"] = (f"the written path, one point in {every} "
                                         f"({len(preview):,} of {summary.points:,})")
    dynamics_table(page, execution)
    return page


def write_toolpath_page(result, cloud: Path, progress: Optional[ProgressCallback] = None
                        ) -> Path:
    """``<output>.report.html`` beside the tool path or program (a step of ``progress``)."""
    out = Path(result.out)
    with one_step(progress, "report.html"):
        return write_report(toolpath_page(result, cloud),
                            out.with_name(out.name + ".report.html"))


def write_export_page(path, out: Path, options, execution: dict, inputs: list) -> Path:
    """``<program>.report.html`` of `tpkern export`: the program's facts and figures, with the
    path and the options it was written with (the decimals the tolerance chose, the profile)."""
    page = Page("NC program", inputs=inputs, outputs=[out],
                facts={"program": str(out), "points": len(path),
                       **program_facts(execution, out)})
    page.maps.append(tip_height_map(path))
    program_figures(page, path, execution["dialect"], options)
    dynamics_table(page, execution)
    out = Path(out)
    return write_report(page, out.with_name(out.name + ".report.html"))


def write_fts_page(report: dict, cloud: Path, machine: Optional[Path] = None) -> Path:
    """``report.html`` in the folder of `tpkern fts-table`: the table's map (dz over XY, as
    the spindle carries it), its harmonics against the servo's band, the base program."""
    import zarr

    from .program import svg_text

    folder = Path(report["out"])
    r, theta, dz = (np.asarray(zarr.open_array(str(folder / "fts_table.zarr" / name), mode="r"))
                    for name in ("r_mm", "theta_deg", "dz_mm"))
    rr, tt = np.meshgrid(r, np.radians(theta), indexing="ij")
    xy = np.column_stack([(rr * np.cos(tt)).ravel(), (rr * np.sin(tt)).ravel()])
    servo = report["servo"]
    facts = {"rings x angles": f"{report['rings']:,} x {report['n_theta']}",
             "radial step mm": report["radial_step_mm"], "angle step deg": report[
                 "theta_step_deg"], "servo": one_line(servo),
             "base + table against the path": one_line(report["reconstruction"]),
             "base program": report["base_program"],
             **program_facts(report["base_execution"], folder / report["base_program"])}
    page = Page("Fast tool servo table", inputs=[cloud] + ([machine] if machine else []),
                outputs=[p for p in sorted(folder.iterdir()) if p.name != "report.html"],
                facts=facts, maps=[MapPanel("FTS offsets dz over XY", xy, dz.ravel(),
                                            float(r.max()), scale=1e3, unit="um")])
    page.figures.append(("Harmonics of dz per revolution", (
        f"Largest amplitude of each harmonic over the rings; the servo plays harmonic k at "
        f"k x {servo['spindle_rpm']:g} / 60 Hz. Harmonics below {servo['significant_nm']:g} nm "
        f"are no part of the band (up to k = {servo['highest_harmonic']})."),
        svg_text(harmonics_figure(dz, servo))))
    dynamics_table(page, report["base_execution"])
    return write_report(page, folder / "report.html")


def harmonics_figure(dz: np.ndarray, servo: dict):
    from ..plots import _pyplot

    amplitude = np.abs(np.fft.rfft(dz, axis=1)) * (2.0 / dz.shape[1])
    peak_nm = amplitude.max(axis=0)[1:] * 1e6
    fig, ax = _pyplot().subplots(figsize=(7.0, 3.2))
    ax.semilogy(np.arange(1, peak_nm.size + 1), np.maximum(peak_nm, 1e-4), ".-", lw=1)
    ax.axhline(servo["significant_nm"], color="#b22", ls="--", lw=1,
               label=f"{servo['significant_nm']:g} nm")
    ax.set(xlabel="harmonic k (per revolution)", ylabel="largest amplitude nm")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig


def write_demo_page(folder: Path, path, exact: np.ndarray, summary: dict) -> Path:
    """``report.html`` of `tpkern demo`: the path's error against the exact one as a map, its
    height, the path over XY and what each kind of controller motion would add to it."""
    errors = summary["errors_nm"]
    facts = {"cloud points": summary["cloud_points"], "path points": summary["path_points"],
             "method": summary["stats"].get("interp"),
             "error against the exact path, nm": one_line(errors)}
    folder = Path(folder)
    page = Page("tpkern demo: the seed's freeform z1", inputs=[],
                outputs=[folder / name for name in summary["files"] if name != "report.html"],
                facts=facts)
    xy = np.column_stack([path.x, path.y])
    page.maps.append(MapPanel("Tool-center height - exact (nm)", xy, path.z - exact,
                              float(path.spiral.r_out)))
    page.maps.append(tip_height_map(path))
    program_figures(page, path, None, None)
    return write_report(page, folder / "report.html")
