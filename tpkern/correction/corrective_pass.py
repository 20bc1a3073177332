"""One corrective pass, files to files: form error, filter, compensated cloud, new tool path,
program, pictures and report, written into one folder atomically.

corrected = nominal - gain * filtered(measured - nominal) on the part: NaN nodes of a nominal
height map are outside it, and part points beyond the measurement keep their height with the
correction faded to zero over one cut-off. The report gives PV and RMS of the measured error,
of the filtered error and the predicted residual (what stays when the machine repeats its
error), outside :data:`AXIS_EXCLUSION_MM` of the axis; with a dialect also what the
controller adds between the points.
"""
from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Optional

import numpy as np

from ..errors import ToolpathParameterError, naming
from ..io.atomic import atomic_path
from ..io.placement import Placement
from ..method import Method
from ..plugin.dialects import NCOptions
from ..progress import ProgressCallback, one_step
from ..types import Spiral, Tool, ToolPath
from .form_error import (
    AXIS_EXCLUSION_MM,
    compensate,
    correction_on_part,
    filter_error,
    form_error,
    mean_of_parts,
    pv_rms,
)

if TYPE_CHECKING:
    from ..tool.tool_set import ToolSet


@dataclass(frozen=True)
class CorrectiveJob:
    """What a corrective pass is asked (see the module's docs)."""

    nominal: Path
    measured: Path
    out: Path
    gain: float = 1.0
    cutoff: float = 0.8
    filter: str = "robust"
    order: int = 2
    remove: tuple = ("piston", "tilt")
    register: bool = False
    tool: Tool = Tool()
    spiral: Spiral = Spiral()
    method: Method = Method()
    placement: Placement = Placement()  # of the measurement, into the nominal's frame
    dialect: Optional[str] = None
    nc: NCOptions = NCOptions()
    tolerance: Optional[float] = None
    machine: Optional[Path] = None
    strict: bool = False
    tool_edge: Optional[object] = None  # tpkern.tool.edge.ToolEdge: the measured edge
    more_measured: tuple = ()           # further parts cut with the same program
    repeatability: Optional[float] = None  # nm RMS: gains by band from one measurement
    axes: str = "xzc"                   # as ToolpathJob.axes: "auto" and "xz" write X-Z
    tool_offset: Optional["ToolSet"] = None  # a tool known to be off


@dataclass
class PassView:
    """What a pass's page shows (the page is drawn by :mod:`tpkern.pages`, which passes a
    :data:`PageWriter`): the report, the maps (name -> (values mm at ``xy``, title)), the
    files read, and the new path with its program's dialect and options."""

    report: dict
    xy: np.ndarray
    maps: dict
    inputs: list
    path: ToolPath
    dialect: Optional[str]   # None: no program written, the path only
    options: NCOptions


# writes report.html into the pass's folder (still under its temporary name)
PageWriter = Callable[[Path, PassView], None]


@dataclass
class CorrectiveResult:
    report: dict
    execution: Optional[dict] = None
    pictures: list = field(default_factory=list)


def corrective_pass(job: CorrectiveJob, page: Optional[PageWriter] = None,
                    progress: Optional[ProgressCallback] = None) -> CorrectiveResult:
    """Run the pass and write its folder (``corrected.zarr``, ``toolpath.zarr``, a program with
    a dialect, PNG maps, ``report.json``, and with ``page`` its ``report.html``); returns the
    report. ``progress`` hears of each step: form error (and registration), filter, the
    path's own steps, the page."""
    from ..io.files import open_cloud

    started = time.perf_counter()
    if (job.tolerance is not None or job.machine is not None) and job.dialect is None:
        raise ToolpathParameterError("tolerance and machine judge a program: name a dialect")
    nominal = open_cloud(job.nominal)
    measured = job.placement.apply(open_cloud(job.measured))  # into the nominal's frame
    with one_step(progress, "registration" if job.register else "form error"):
        error = form_error(measured, nominal, remove=job.remove, register=job.register)
    with one_step(progress, "filter"):
        filtered, filter_report = filter_error(nominal, error.error, job.cutoff, job.filter,
                                               job.order)
    by_band = None
    if job.more_measured or job.repeatability is not None:
        by_band = _gains_by_band(job, nominal, measured, progress)
        filtered = by_band.correction  # the gains already in it
        error.error = mean_of_parts(by_band.errors)
    correction, coverage = correction_on_part(nominal, error.error, filtered, job.cutoff)
    corrected = compensate(nominal, correction, 1.0 if by_band else job.gain)
    path, writer, options, execution = _new_path(job, corrected, progress)
    rejected = filter_report.pop("rejected")
    # figures over the measured area, outside the axis; the residual without the points the
    # robust filter rejected (outliers): what the next pass leaves if the machine repeats its
    # error and the rest is measurement noise
    area = np.isfinite(error.error) & (np.hypot(*error.xy.T) >= AXIS_EXCLUSION_MM)
    residual = error.error - (1.0 if by_band else job.gain) * filtered
    report = {
        "measured_error": pv_rms(error.error, area),
        "filtered_error": pv_rms(filtered, area),
        "predicted_residual": pv_rms(residual, area & ~rejected),
        "rejected_points": int(rejected.sum()), "coverage": coverage,
        "removed": error.removed, "registration": error.registration,
        "filter": filter_report, "gain": job.gain, "toolpath_points": len(path)}
    if by_band is not None:
        report["repeatability"] = by_band.report["gains"]
        report["registration"] = by_band.report["registration"] or error.registration
    if execution and not execution.get("two_axis"):
        report.update(_executed_residual(path, writer, options, execution, error.xy,
                                         residual, area & ~rejected))
    if execution:
        report["program"] = program_record(execution, job.tolerance)
    report["seconds"] = time.perf_counter() - started
    pictures = {
        "form_error.png": (error.error, "Measured form error"),
        "correction.png": (correction, "Correction taken off (faded beyond the measured "
                           f"area, {coverage['uncovered_area_mm2']:.3g} mm^2)"),
        "filtered_error.png": (np.where(np.isfinite(error.error), filtered, np.nan),
                               f"Filtered ({job.filter}, lc {job.cutoff} mm)"),
        "predicted_residual.png": (np.where(rejected, np.nan, residual), "Predicted residual")}
    view = PassView(report, error.xy, pictures, [job.nominal, job.measured, *job.more_measured],
                    path, writer.name if writer else None, options)
    with one_step(progress, "program and page"):
        _write_folder(job, corrected, writer, execution, view, page)
    return CorrectiveResult(report, execution, list(pictures))


def program_record(execution: dict, tolerance=None) -> dict:
    """The new program as the console tells it (tpkern.io.nc.execution_lines): its cycle
    time, spindle and every limit it keeps or passes, for the pass's report and page."""
    from ..io.nc import execution_lines

    return {"cycle_s": execution.get("cycle_s"),
            "lines": [line for _, line in execution_lines(execution, tolerance)]}


def _gains_by_band(job: CorrectiveJob, nominal, first, progress=None):
    """The pass's measurements, the gains their repeatability earns band by band, and the
    correction (:func:`tpkern.correction.loop_step.loop_step`, from a correction of zero)."""
    from ..io.files import open_cloud
    from .loop_step import LoopMemory, loop_step

    clouds = [first] + [job.placement.apply(open_cloud(m)) for m in job.more_measured]
    return loop_step(nominal, [c.points for c in clouds], np.zeros(len(nominal.points)),
                     LoopMemory(), cutoff=job.cutoff, filter=job.filter, order=job.order,
                     repeatability_nm=job.repeatability, gain=job.gain,
                     register=job.register, progress=progress)


def _new_path(job: CorrectiveJob, corrected, progress=None):
    """The corrected cloud's tool path, and its program's writer, options and report."""
    from ..io.nc import check_strict, decimals_for_jerk, execution_report
    from ..pipeline.memory import generate_toolpath
    from ..pipeline.run import (
        machine_profile,
        path_within_tolerance,
        two_axis_profile,
        two_axis_report,
    )
    from ..plugin.registry import get_registry
    from ..tool.tool_set import compensated

    writer = get_registry().dialect(job.dialect) if job.dialect else None

    def generate(spiral: Spiral):
        return compensated(generate_toolpath(corrected, tool=job.tool, spiral=spiral,
                                             method=job.method, tool_edge=job.tool_edge,
                                             progress=progress), job.tool_offset)

    with naming(f"{job.nominal} (corrected)"):
        path, options = path_within_tolerance(job, writer, generate)
    execution = None
    if writer is not None:
        profile = machine_profile(job.machine)
        if profile is not None:  # the next pass's program plays the profile's schedule
            options = dataclasses.replace(options, machine=profile)
        two_axis = two_axis_profile(job, writer, path)  # type: ignore[arg-type]
        if two_axis is not None:  # an X-Z program, timed by its spindle as toolpath's
            execution = two_axis_report(job, writer, path, two_axis,  # type: ignore[arg-type]
                                        options)
            execution["profile_xz"] = two_axis
            return path, writer, options, execution
        options, jerk_note = decimals_for_jerk(path, writer, options)
        execution = execution_report(path, writer, options, profile)
        if jerk_note:
            execution["notes"].append(jerk_note)
        check_strict(execution, job.strict)
    return path, writer, options, execution


def _executed_residual(path, writer, options, execution, xy, residual, where) -> dict:
    """What the controller adds between the points, cut by the nose at the nominal points of
    the measured area, on top of the residual."""
    from ..controller.trajectory import rounded
    from ..io.nc import program_for
    from .simulate import executed_deviation

    program = rounded(program_for(path, writer, options), options.decimals)
    rows = np.flatnonzero(where)
    added = np.full(residual.shape, np.nan)
    added[rows] = executed_deviation(path, program, xy[rows])
    return {"executed": {k: execution[k] for k in (
                "dialect", "trajectory", "precompensate", "decimals", "predicted_executed",
                "program_points", "angle_step", "max_arc_length")},
            "predicted_residual_executed": pv_rms(residual + added, where)}


def _write_folder(job, corrected, writer, execution, view: PassView,
                  page: Optional[PageWriter]):
    """Everything into a temporary folder renamed at the end: never a half-written pass."""
    from ..io.files import write_cloud, write_toolpath
    from ..io.nc import record_program, write_program
    from ..pipeline.run import machine_profile
    from ..plots import plot_form_error

    with atomic_path(job.out, directory=True) as folder:
        folder.mkdir()
        write_cloud(corrected, folder / "corrected.zarr")
        write_toolpath(view.path, folder / "toolpath.zarr")
        if writer and execution and execution.get("two_axis"):
            from ..pipeline.run import write_two_axis

            options = dataclasses.replace(view.options, machine=machine_profile(job.machine))
            write_two_axis(view.path, writer, folder / f"program{writer.suffix}", options,
                           execution.pop("profile_xz"), execution["spindle"])
        elif writer:
            name = f"program{writer.suffix}"
            write_program(view.path, writer, folder / name, view.options)
            record_program(folder / "toolpath.zarr", job.out / name, view.options, execution)
        for name, (values, title) in view.maps.items():
            plot_form_error(view.xy, values, folder / name, title=title)
        (folder / "report.json").write_text(json.dumps(view.report, indent=2))
        if page is not None:
            page(folder, view)


def form_error_report(measured: Path, nominal: Path, *, remove=("piston", "tilt"),
                      register: bool = False, placement: Placement = Placement(),
                      picture: Optional[Path] = None, with_map: bool = False,
                      progress: Optional[ProgressCallback] = None):
    """Form error of a measurement file against the nominal one: PV and RMS in nm outside
    the axis, what was removed, the registration, the Zernike terms and ISO 10110-5 figures;
    ``picture``: a PNG map of it; ``with_map``: (the report, the nominal's XY, the error)."""
    from ..io.files import open_cloud
    from ..plots import plot_form_error
    from .figures import robust_pv_nm

    with one_step(progress, "registration" if register else "form error"):
        result = form_error(placement.apply(open_cloud(measured)), open_cloud(nominal),
                            remove=remove, register=register)
    if picture:
        plot_form_error(result.xy, result.error, picture, title="Form error")
    outside = np.hypot(*result.xy.T) >= AXIS_EXCLUSION_MM
    report = {"form_error": pv_rms(result.error, outside),
              "removed": result.removed, "registration": result.registration,
              **drawing_figures(result.xy, result.error)}
    # the robust PV on the same points and aperture as the page's (one number, one name)
    report["form_error"]["pvr_nm"] = robust_pv_nm(
        result.xy, np.where(outside, result.error, np.nan),
        report["zernike_fringe"]["normalisation_radius_mm"])
    return (report, result.xy, result.error) if with_map else report


def drawing_figures(xy: np.ndarray, error: np.ndarray) -> dict:
    """The Fringe Zernike terms (Z1...Z37) and the ISO 10110-5 figures of a form error over
    the measured aperture (the largest radius the error reaches: the normalisation radius)."""
    from .figures import iso10110_5
    from .zernike import REPORT_TERMS, fringe_terms

    finite = np.isfinite(error)
    radius = float(np.hypot(*xy[finite].T).max()) if finite.any() else 0.0
    if not radius > 0:
        return {}
    return {"zernike_fringe": {"normalisation_radius_mm": radius,
                               "terms": fringe_terms(xy, error, radius, REPORT_TERMS)},
            "iso10110_5": iso10110_5(xy, error, radius)}
