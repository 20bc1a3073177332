"""A tool-path job from files to files: what ``tpkern toolpath`` runs, as one library call.

The policy lives here, not in the command line: which reader opens the cloud
(:func:`tpkern.io.files.open_cloud`), whether the run goes in tiles (:func:`should_tile`), what a
tiled run supports (:func:`check_tiled`), the tolerance's choice of step, the machine profile, the
strict checks, and the atomic write of the tool path or program.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional, Protocol, Union

import numpy as np

from ..errors import CloudFormatError, CutCheckError, ToolpathParameterError, naming
from ..io.files import TOOLPATH_SUFFIXES
from ..io.placement import Placement, describe
from ..method import Method
from ..plugin.dialects import NCDialect, NCOptions
from ..progress import ProgressCallback, StepTimer
from ..types import PathSummary, Spiral, Tool, ToolPath

if TYPE_CHECKING:
    from ..tool.tool_set import ToolSet


class PathJob(Protocol):
    """What :func:`path_within_tolerance` reads of a job (a tool path's or a corrective
    pass's)."""

    @property
    def spiral(self) -> Spiral: ...

    @property
    def tolerance(self) -> Optional[float]: ...

    @property
    def nc(self) -> NCOptions: ...


@dataclass(frozen=True)
class ToolpathJob:
    """Everything a tool-path run is asked: the cloud file and its reading, the method, the
    output (a tool path, or a program of ``dialect``), the program's judging (``tolerance``
    nm, ``machine`` profile, ``strict``) and, for chunked stores, the tiling."""

    cloud: Path
    out: Path
    tool: Tool = Tool()
    spiral: Spiral = Spiral()
    method: Method = Method()
    source: Optional[str] = None
    source_options: dict = field(default_factory=dict)
    placement: Placement = Placement()
    dialect: Optional[str] = None
    nc: NCOptions = NCOptions()
    tolerance: Optional[float] = None
    machine: Optional[Path] = None
    check: bool = False
    clearance_angle: Optional[float] = None
    strict: bool = False
    smooth_radius: Optional[float] = None
    tiled: Optional[bool] = None
    memory_limit: float = 2e9
    scheduler: Optional[str] = None
    halo: Optional[float] = None
    tile_units: Optional[int] = None
    arch: Optional[str] = None
    tool_edge: Optional[object] = None  # tpkern.tool.edge.ToolEdge: the measured edge
    # "xzc" (three axes), "xz" (X-Z, the spindle in velocity mode: refused for a surface that
    # is not rotationally symmetric) or "auto" (X-Z where the heights vary around every ring
    # by less than the tolerance, TWO_AXIS_NM without one)
    axes: str = "auto"
    passes: Optional[object] = None  # tpkern.pipeline.passes.PassOptions: roughing from a blank
    tool_offset: Optional["ToolSet"] = None  # program for a tool known to be off

    @property
    def judges_program(self) -> bool:
        return self.tolerance is not None or self.machine is not None

    def writer(self) -> Optional[NCDialect]:
        from ..plugin.registry import get_registry

        return get_registry().dialect(self.dialect) if self.dialect else None


@dataclass
class ToolpathResult:
    """What a run wrote and found: the path (in memory) or its summary (tiled), the
    execution report of a program, the cut check's findings, notes for the user (a program
    beyond the controller's buffer), what was done to the cloud (``info``: its placement),
    seconds per step."""

    out: Path
    summary: PathSummary
    path: Optional[ToolPath] = None
    execution: Optional[dict] = None
    findings: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    info: list = field(default_factory=list)
    seconds: dict = field(default_factory=dict)
    tiled: bool = False
    roughness: str = ""   # the feed marks' peak-to-valley, a line
    options: Optional[NCOptions] = None  # the program's, as written (its page redraws it)
    # a tiled run's path, every preview_stride-th point (its page's maps and path)
    preview: Optional[ToolPath] = None
    preview_stride: int = 1


def should_tile(cloud: Path, tiled: Optional[bool], memory_limit: float,
                scheduler=None) -> bool:
    """Tiled when asked, or for a chunked store too big for the memory limit (or with a
    scheduler); a file that is not a chunked store cannot be."""
    from ..io.chunked import is_chunked, open_chunked
    from .tiled import BASE_BYTES, BYTES_NORMALS

    chunked = is_chunked(cloud)
    if tiled and not chunked:
        raise CloudFormatError(f"{cloud}: a tiled run needs a chunked store; make one with "
                               f"`tpkern ingest {cloud} -o {Path(cloud).stem}.zarr --chunked`")
    if tiled is not None:
        return tiled
    if not chunked:
        return False
    return (scheduler is not None
            or open_chunked(cloud).points_valid * BYTES_NORMALS + BASE_BYTES > memory_limit)


def check_tiled(job: ToolpathJob) -> None:
    """The one check of what a tiled run supports."""
    job.method.check_tiled()
    unsupported = [name for name, asked in (
        ("smooth_radius", job.smooth_radius), ("check", job.check or job.strict),
        ("clearance_angle", job.clearance_angle is not None),
        ("stock", job.passes is not None),
        ("placement", job.placement.given), ("tool_edge", job.tool_edge is not None),
        ("tool_offset", job.tool_offset is not None)) if asked]
    if unsupported:
        raise ToolpathParameterError(
            f"tiled runs do not take {', '.join(unsupported)}: run in memory (or place the "
            "cloud when ingesting it)")


def make_toolpath(job: ToolpathJob, progress: Optional[ProgressCallback] = None
                  ) -> ToolpathResult:
    """Run the job: read, compute, judge and write; returns what it wrote and found."""
    from ..io.nc import buffer_note

    writer = job.writer()
    if writer is None and job.out.suffix.lower() not in TOOLPATH_SUFFIXES:
        raise ToolpathParameterError(
            f"{job.out}: unknown suffix {job.out.suffix!r} for a tool path; use .csv or "
            ".zarr, or name a dialect for an NC program")
    if job.judges_program and writer is None:
        raise ToolpathParameterError("tolerance and machine judge a program: name a dialect "
                                     "(and an NC program as the output)")
    timer = StepTimer(progress)
    with naming(job.cloud):
        if should_tile(job.cloud, job.tiled, job.memory_limit, job.scheduler):
            result = _tiled(job, writer, progress)
        else:
            result = _in_memory(job, writer, timer, progress)
    note = buffer_note(writer, result.summary.points)
    if note:
        result.notes.append(note)
    result.roughness = roughness_line(result.summary.spiral.feed, job.tool.radius,
                                      job.tool_edge)
    result.seconds["total"] = timer.total()
    return result


def _tiled(job: ToolpathJob, writer, progress) -> ToolpathResult:
    from .tiled import TiledRun

    check_tiled(job)
    if job.tolerance is not None:
        return _tiled_within_tolerance(job, writer, progress)
    options = job.nc
    profile = machine_profile(job.machine)
    if profile is not None:  # the streamed program plays the profile's schedule too
        options = dataclasses.replace(options, machine=profile)
    run = TiledRun(job.cloud, job.out, tool=job.tool, spiral=job.spiral, method=job.method,
                   memory_limit=job.memory_limit, scheduler=job.scheduler, halo=job.halo,
                   arch=job.arch, tile_units=job.tile_units, progress=progress)
    summary = run.run(writer=writer, options=options if writer else None)
    from ..method.folds import fold_messages, fold_notes

    info = fold_notes(summary.stats.folds)
    if writer is not None and options.timed:
        info += stated_schedule(job.out, writer.comment_prefix)
    return ToolpathResult(job.out, summary, findings=fold_messages(summary.stats.folds),
                          info=info, seconds=dict(summary.stats.seconds), tiled=True,
                          preview=run.preview, preview_stride=run.preview_stride)


def _tiled_within_tolerance(job: ToolpathJob, writer, progress) -> ToolpathResult:
    """--tolerance on a chunked store: each step the tolerance tries is a tiled run into a
    temporary tool-path store (the spiral's points fit in memory where the cloud does not);
    the program is then judged and written from the path as in memory."""
    import tempfile

    from ..io.files import read_toolpath
    from ..io.nc import check_strict, execution_report, write_program
    from ..method.folds import fold_messages, fold_notes
    from .tiled import generate_toolpath_tiled

    with tempfile.TemporaryDirectory(prefix="tpkern-tolerance-") as scratch:
        tries: list[Path] = []

        def generate(spiral: Spiral) -> ToolPath:
            out = Path(scratch) / f"try{len(tries)}.zarr"
            tries.append(out)
            generate_toolpath_tiled(
                job.cloud, out, tool=job.tool, spiral=spiral, method=job.method,
                memory_limit=job.memory_limit, scheduler=job.scheduler, halo=job.halo,
                arch=job.arch, tile_units=job.tile_units, progress=progress)
            return read_toolpath(out)

        path, options = path_within_tolerance(job, writer, generate)
    profile = machine_profile(job.machine)
    if profile is not None:
        options = dataclasses.replace(options, machine=profile)
    execution = execution_report(path, writer, options, profile)
    check_strict(execution, job.strict)
    write_program(path, writer, job.out, options)
    return ToolpathResult(job.out, path.summary(), path, execution,
                          findings=fold_messages(path.stats.folds),
                          info=fold_notes(path.stats.folds), seconds=dict(path.stats.seconds),
                          tiled=True, options=options)


def stated_schedule(program: Path, comment: str) -> list:
    """The schedule lines a timed program's header states (a tiled run writes it block by
    block and keeps no report)."""
    lines = []
    with open(program) as stream:
        for line in stream:
            if not line.startswith(comment):
                break
            text = line[len(comment):].strip().rstrip(")")
            if text.startswith(("schedule:", "one constant speed", "leads:")):
                lines.append(text)
    return lines


def _in_memory(job: ToolpathJob, writer, timer: StepTimer, progress) -> ToolpathResult:
    from ..io.files import open_cloud

    with timer("read"):
        cloud = job.placement.apply(open_cloud(job.cloud, job.source, **job.source_options))
    return cloud_program(cloud, job, writer, timer, progress)


def cloud_program(cloud, job: ToolpathJob, writer, timer: StepTimer,
                  progress=None) -> ToolpathResult:
    """The job's path of a cloud already read, judged and written (a tool path, or a program
    timed within the machine, X-Z where the part allows): what `tpkern toolpath` does after
    reading, for a loop's pass too."""
    from ..io.files import write_toolpath
    from ..io.nc import check_strict, decimals_for_jerk, execution_report, write_program
    from ..method.folds import fold_messages, fold_notes
    from ..tool.tool_set import compensated
    from .memory import generate_toolpath

    info = [line for line in [describe(cloud)] if line]

    def generate(spiral: Spiral) -> ToolPath:
        path = generate_toolpath(cloud, tool=job.tool, spiral=spiral, method=job.method,
                                 check=job.check or job.strict,
                                 clearance_angle=job.clearance_angle,
                                 smooth_radius=job.smooth_radius, progress=progress,
                                 tool_edge=job.tool_edge)
        return compensated(path, job.tool_offset)  # X and C for the tool as it is set

    if job.tool_offset is not None:
        info.append(job.tool_offset.check(job.tool.radius).describe()
                    + ": X programmed as sqrt(X^2 - dh^2) - dx, C turned by the tip's angle")

    path, options = path_within_tolerance(job, writer, generate)
    findings = (path.stats.check or {}).get("messages", []) + fold_messages(path.stats.folds)
    if job.strict and findings:
        raise CutCheckError("; ".join(findings) + " (strict: nothing written)")
    info += fold_notes(path.stats.folds) + (path.stats.check or {}).get("notes", [])
    info += edge_notes(path.stats.edge)
    execution = None
    if job.passes is not None:
        return _with_passes(job, writer, path, options, generate, findings, info, timer)
    two_axis = two_axis_profile(job, writer, path)
    if two_axis is not None:
        # the profile's feeds and controller units reach the writer; an X-Z program is
        # timed by its spindle, not scheduled
        options = dataclasses.replace(options, machine=machine_profile(job.machine))
        execution = two_axis_report(job, writer, path, two_axis, options)
        with timer("write"):
            write_two_axis(path, writer, job.out, options, two_axis, execution["spindle"])
        timer.seconds.update(path.stats.seconds)
        return ToolpathResult(job.out, path.summary(), path, execution, findings, info=info,
                              seconds=timer.seconds)
    if writer is not None:
        profile = machine_profile(job.machine)
        if profile is not None:
            options = dataclasses.replace(options, machine=profile)
        options, jerk_note = decimals_for_jerk(path, writer, options)
        info += [jerk_note] if jerk_note else []
        execution = execution_report(path, writer, options, profile)
        check_strict(execution, job.strict)
    timer.seconds.update(path.stats.seconds)
    with timer("write"):
        if writer is not None:
            write_program(path, writer, job.out, options)
        else:
            write_toolpath(path, job.out)
    return ToolpathResult(job.out, path.summary(), path, execution, findings, info=info,
                          seconds=timer.seconds, options=options if writer else None)


def _with_passes(job, writer, path, options, generate, findings, info, timer) -> ToolpathResult:
    """Every pass from the blank in one program (or one a pass)."""
    import io

    from ..controller.two_axis import RadialProfile, cycle_time, radial_profile
    from ..io.nc import execution_report, program_for
    from .passes import ROUGH_TOLERANCE_NM, passes_program

    if writer is None:
        raise ToolpathParameterError("--stock plans passes of a program: name a dialect")
    profile = machine_profile(job.machine)
    if profile is not None:
        options = dataclasses.replace(options, machine=profile)
    two_axis = two_axis_profile(job, writer, path)
    tolerance = job.tolerance if job.tolerance is not None else TWO_AXIS_NM
    spindle: dict[str, Any] = {}
    if two_axis is not None:
        spindle = two_axis_report(job, writer, path, two_axis, options)["spindle"]

    def pass_tolerance(kind: str) -> float:
        return tolerance if kind == "finish" else max(tolerance, ROUGH_TOLERANCE_NM)

    def text_of(pass_path: ToolPath, kind: str) -> str:
        stream = io.StringIO()
        if two_axis is None:
            writer.write(pass_path, stream, options=options)
        else:
            writer.write_two_axis(radial_profile(pass_path, pass_tolerance(kind)),
                                  pass_path.summary(), spindle, stream, options=options)
        return stream.getvalue()

    def timing_of(pass_path: ToolPath, dialect, opts, kind: str):
        if two_axis is None:
            return program_for(pass_path, dialect, opts)
        profile_xz: RadialProfile = radial_profile(pass_path, pass_tolerance(kind))
        seconds = cycle_time(profile_xz, spindle["rpm_cap"], spindle.get("cutting_speed"))
        return _TwoAxisTiming(np.array([pass_path.c[0], pass_path.c[-1]]), seconds)

    with timer("write"):
        report = passes_program(path, generate, writer, job.out, options, job.passes,
                                timing_of, text_of)
    execution = (two_axis_report(job, writer, path, two_axis, options) if two_axis is not None
                 else execution_report(path, writer, options, profile))
    execution["passes"] = report
    timer.seconds.update(path.stats.seconds)
    return ToolpathResult(job.out, path.summary(), path, execution, findings, info=info,
                          seconds=timer.seconds)


@dataclass
class _TwoAxisTiming:
    """What the passes need of an X-Z program: where its C (the spindle's turning) starts
    and ends, and its time."""

    C: np.ndarray
    cycle_s: float
    timing: Optional[dict] = None


TWO_AXIS_NM = 1.0  # the tolerance --axes auto and xz judge symmetry by without --tolerance
AXES_CHOICES = ("auto", "xz", "xzc")


def two_axis_profile(job: ToolpathJob, writer, path: ToolPath):
    """The X-Z profile where the job writes a two-axis program, else None."""
    from ..controller.two_axis import azimuthal_variation, check_symmetric, radial_profile

    if job.axes not in AXES_CHOICES:
        raise ToolpathParameterError(f"axes must be one of {', '.join(AXES_CHOICES)}, got "
                                     f"{job.axes!r}")
    if writer is None or job.axes == "xzc":
        return None
    if not writer.supports_two_axis:
        if job.axes == "xz":
            raise ToolpathParameterError(f"the {writer.name} dialect writes no X-Z programs")
        return None
    tolerance = job.tolerance if job.tolerance is not None else TWO_AXIS_NM
    variation = azimuthal_variation(path)
    if job.axes == "xz":
        check_symmetric(variation, tolerance)
    elif variation["max_nm"] > tolerance:
        return None
    return radial_profile(path, tolerance)


def two_axis_report(job: ToolpathJob, writer, path: ToolPath, profile, options) -> dict:
    """What an X-Z program does: its spindle, chord, cycle time and the axes' peaks."""
    from ..controller.two_axis import cycle_time

    machine = machine_profile(job.machine)
    cap, source = xz_spindle(machine, options)
    css = machine.spindle.get("cutting_speed_max") if machine is not None else None
    spindle: dict[str, Any] = {"rpm_cap": float(cap), "cutting_speed": css,
                               "rpm_source": source}
    return {"two_axis": True, "dialect": writer.name, "spindle": spindle,
            "variation": profile.variation, "chord_nm": profile.chord_nm,
            "program_points": int(profile.X.shape[0]),
            "cycle_s": cycle_time(profile, spindle["rpm_cap"], css),
            "decimals": options.decimals}


def xz_spindle(machine, options) -> tuple[float, str]:
    """An X-Z program's spindle speed (rpm) and whence: the profile's rpm_max, the stated
    --spindle-rpm, or the X-Z default (never the slow tool servo's 20 rpm unasked)."""
    from ..controller.two_axis import DEFAULT_XZ_RPM

    if machine is not None and machine.rpm_max:
        return machine.rpm_max, "the machine profile's rpm_max"
    if options.spindle_rpm_stated:
        return options.spindle_rpm, "--spindle-rpm"
    return DEFAULT_XZ_RPM, (f"the X-Z default, {DEFAULT_XZ_RPM:g} rpm: set it with "
                            "--spindle-rpm or --machine")


def write_two_axis(path: ToolPath, writer, out: Path, options, profile, spindle) -> None:
    from ..io.atomic import atomic_path

    with atomic_path(out) as tmp, open(tmp, "w", newline="\n") as stream:
        writer.write_two_axis(profile, path.summary(), spindle, stream, options=options)


def roughness_line(feed: float, radius: float, edge=None) -> str:
    """The feed marks' theoretical peak-to-valley, with the measured edge where given."""
    from ..controller.passes import roughness_nm

    line = (f"feed marks: {roughness_nm(feed, radius):.4g} nm peak to valley (f^2 / 8 r_T at "
            f"{feed:g} mm/rev)")
    if edge is not None:
        line += f"; with the measured edge {roughness_nm(feed, edge.radius, edge):.4g} nm"
    return line


def edge_notes(edge: Optional[dict]) -> list:
    """What the measured tool edge did to the path, in a line."""
    if not edge:
        return []
    (low, high), (down, up) = edge["contact_angle_deg"], edge["lift_nm"]
    return [f"tool edge (radius {edge['radius_mm']:.6f} mm): contact angles {low:.2f} ... "
            f"{high:.2f} deg, the centers lifted by {down:.2f} ... {up:.2f} nm"]


def path_within_tolerance(job: PathJob, writer, generate):
    """The path, and the NC options it is written with (a tolerance picks the step and the
    decimals)."""
    from ..controller.tolerance import fit_to_tolerance

    if job.tolerance is None:
        return generate(job.spiral), job.nc
    fitted = fit_to_tolerance(generate, job.spiral, writer.trajectory, job.nc.precompensate,
                              job.tolerance, job.nc.decimals, writer.name)
    return fitted.path, dataclasses.replace(job.nc, decimals=fitted.decimals)


def machine_profile(machine: Union[Path, str, None]):
    from ..controller.machine import read_profile

    return read_profile(machine) if machine else None
