"""A corrective loop kept in one folder: every pass's program, measurements, registration,
gains, correction and report, and the loop's memory (what repeats, what does not).

    LOOP/loop.json          the loop: options, the passes and every file's SHA-256
    LOOP/nominal.zarr       the original nominal (each correction is against it)
    LOOP/pass-00/           program.<suffix>, correction.npy (zeros), report.json
    LOOP/pass-00/measured/  the pass's measurements, as given (``loop add``)
    LOOP/pass-01/           from ``loop next``: correction.npy, corrected.zarr, the program,
                            report.json, report.html, PNG maps of the residual and the gains

Writes are atomic: a pass folder is built under a temporary name and renamed, then
``loop.json`` is replaced. A ``loop next`` that was killed leaves either a temporary folder or
a pass folder ``loop.json`` does not list; the next command removes it and computes the pass
again, to the same bytes (nothing in a pass depends on the clock). A listed file whose SHA-256
differs, or is missing, was edited or lost by hand: the loop is refused, naming it.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..errors import CloudFormatError, ToolpathParameterError
from ..io.atomic import atomic_path
from ..io.digest import sha256
from ..progress import ProgressCallback, one_step
from .corrective_pass import PageWriter, PassView

FORMAT = "tpkern.loop"
MACHINE = "machine.toml"  # the loop's machine profile, copied in at init (hashed like the rest)
VERSION = 1
MANIFEST = "loop.json"


def pass_name(number: int) -> str:
    return f"pass-{number:02d}"


def files_of(folder: Path, root: Path) -> dict:
    """Every file under ``folder``, by its path relative to ``root``, with its SHA-256."""
    return {str(p.relative_to(root)): sha256(p) for p in sorted(folder.rglob("*"))
            if p.is_file()}


def init_loop(nominal: Path, out: Path, options: dict,
              machine: Optional[Path] = None) -> dict:
    """A new loop folder: the nominal, and pass 0's program cut from it. ``options`` may
    hold ``tolerance`` (nm) and ``axes`` as `tpkern toolpath` takes them; ``machine``, a
    profile, is copied into the folder and times every pass's program."""
    from ..controller.machine import read_profile
    from ..io.files import open_cloud, write_cloud
    from ..pipeline.run import AXES_CHOICES

    out = Path(out)
    if out.exists():
        raise ToolpathParameterError(f"{out}: already exists; a loop starts in a new folder")
    tolerance = options.get("tolerance")
    if tolerance is not None and not (np.isfinite(tolerance) and tolerance > 0):
        raise ToolpathParameterError(f"tolerance must be > 0 nm, got {tolerance}")
    if options.get("axes", "xzc") not in AXES_CHOICES:
        raise ToolpathParameterError(f"axes must be one of {', '.join(AXES_CHOICES)}, got "
                                     f"{options['axes']!r}")
    if machine is not None:
        read_profile(machine)  # its errors name the file and the field, before anything
    options = dict(options, machine=machine is not None)
    cloud = open_cloud(Path(nominal))
    if cloud.grid is None:
        raise CloudFormatError(f"{nominal}: a loop needs a gridded nominal (a height map): "
                               "its corrections are filtered on the lattice")
    with atomic_path(out, directory=True) as tmp:
        tmp.mkdir()
        write_cloud(cloud, tmp / "nominal.zarr")
        if machine is not None:
            shutil.copyfile(machine, tmp / MACHINE)
        folder = tmp / pass_name(0)
        folder.mkdir()
        correction = np.zeros(len(cloud.points))
        report = _program(cloud, correction, folder, options)[0]
        np.save(folder / "correction.npy", correction)
        (folder / "report.json").write_text(json.dumps(report, indent=2, sort_keys=True))
        manifest = {"format": FORMAT, "version": VERSION, "nominal_source": str(nominal),
                    "options": options, "memory": None,
                    "files": files_of(tmp, tmp),
                    "passes": [{"number": 0, "measured": []}]}
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True))
    return manifest


def set_tool_offset(loop: Path, tool_set) -> dict:
    """Keep ``tool_set`` (tpkern.tool.tool_set.ToolSet) as the loop's: the next passes'
    programs are written for a tool that far off."""
    manifest = read_loop(Path(loop))
    tool_set.check(manifest["options"]["tool_radius"])
    manifest["options"]["tool_offset"] = [tool_set.dx, tool_set.dh]
    _write_manifest(Path(loop), manifest)
    return manifest


def read_loop(loop: Path) -> dict:
    """The manifest, every listed file checked; the leftovers of a killed command removed."""
    loop = Path(loop)
    path = loop / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise CloudFormatError(f"{loop}: not a loop folder (no {MANIFEST})") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise CloudFormatError(f"{path}: not readable JSON ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise CloudFormatError(f"{path}: not a tpkern loop manifest")
    if manifest.get("version") != VERSION:
        raise CloudFormatError(f"{path}: loop version {manifest.get('version')!r}, this "
                               f"tpkern reads {VERSION}")
    _check_fields(path, manifest)
    for name, digest in manifest["files"].items():
        file = loop / name
        if not file.is_file():
            raise CloudFormatError(f"{file}: listed in {MANIFEST} but missing: the pass is "
                                   "incomplete (restore it or start the loop again)")
        if sha256(file) != digest:
            raise CloudFormatError(f"{file}: changed since the loop wrote it (its SHA-256 "
                                   "differs): edited by hand?")
    listed = {pass_name(p["number"]) for p in manifest["passes"]}
    for entry in loop.iterdir():
        interrupted = entry.name.startswith(".") and entry.name.endswith(".partial")
        if interrupted or (entry.is_dir() and entry.name.startswith("pass-")
                           and entry.name not in listed):
            # a killed command's own output, never listed: computed again
            shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
    return manifest


OPTIONS = ("dialect", "tool_radius", "rake_angle", "r_out", "feed", "angle_step", "decimals",
           "cutoff", "filter", "order", "gain", "repeatability_nm")


def _check_fields(path: Path, manifest: dict) -> None:
    """The manifest is the one file no checksum guards: each field it must hold, by name."""
    def refuse(field: str, wanted: str):
        raise CloudFormatError(f"{path}: field '{field}' is {manifest.get(field)!r}, "
                               f"expected {wanted}")
    files = manifest.get("files")
    if not isinstance(files, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                              for k, v in files.items()):
        refuse("files", "a mapping of file names to SHA-256 digests")
    passes = manifest.get("passes")
    if not (isinstance(passes, list) and passes and all(
            isinstance(p, dict) and type(p.get("number")) is int
            and isinstance(p.get("measured"), list) for p in passes)
            and [p["number"] for p in passes] == list(range(len(passes)))):
        refuse("passes", "the passes 0, 1, ... each with its number and measured files")
    options = manifest.get("options")
    if not isinstance(options, dict) or any(k not in options for k in OPTIONS):
        refuse("options", f"a mapping with {', '.join(OPTIONS)}")
    if manifest.get("memory") is not None and not isinstance(manifest["memory"], dict):
        refuse("memory", "null or a mapping")


def _write_manifest(loop: Path, manifest: dict) -> None:
    with atomic_path(loop / MANIFEST) as tmp:
        tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True))


def add_measurements(loop: Path, measured: list) -> dict:
    """The last pass's measurements (files copied as they are)."""
    from ..io.files import open_cloud

    loop = Path(loop)
    manifest = read_loop(loop)
    last = manifest["passes"][-1]
    folder = loop / pass_name(last["number"]) / "measured"
    folder.mkdir(exist_ok=True)
    for source in map(Path, measured):
        open_cloud(source)  # refuse a file that does not read, before anything is kept
        name = f"{len(last['measured']) + 1:02d}-{source.name}"
        with atomic_path(folder / name, directory=source.is_dir()) as tmp:
            if source.is_dir():
                shutil.copytree(source, tmp)
            else:
                shutil.copyfile(source, tmp)
        last["measured"].append(name)
    manifest["files"].update(files_of(folder, loop))
    _write_manifest(loop, manifest)
    return manifest


def next_pass(loop: Path, page: Optional[PageWriter] = None,
              progress: Optional[ProgressCallback] = None,
              overview: Optional[Callable[[Path], object]] = None) -> dict:
    """The next pass from the last one's measurements: its correction, program, report and,
    with ``page`` (:mod:`tpkern.pages`), its ``report.html``; ``progress`` hears of each step
    (registration, filter, the path's own steps, program, page). ``overview(loop)`` (the
    loop's own page) runs once the pass folder is in place and before the manifest records
    it: the manifest is written last, so a run killed before it leaves a pass to redo, never
    a recorded pass with a stale page."""
    from ..io.files import open_cloud
    from .loop_step import LoopMemory, loop_step

    loop = Path(loop)
    manifest = read_loop(loop)
    last = manifest["passes"][-1]
    if not last["measured"]:
        raise ToolpathParameterError(
            f"{loop / pass_name(last['number'])}: no measurements yet; add them with "
            f"`tpkern loop add {loop} MEASURED...`")
    options = manifest["options"]
    nominal = open_cloud(loop / "nominal.zarr")
    here = loop / pass_name(last["number"])
    correction = np.load(here / "correction.npy")
    measured = [open_cloud(here / "measured" / name).points for name in last["measured"]]
    memory = LoopMemory.from_dict(manifest["memory"]) if manifest["memory"] else LoopMemory()
    step = loop_step(nominal, measured, correction, memory, cutoff=options["cutoff"],
                     filter=options["filter"], order=options["order"],
                     repeatability_nm=options.get("repeatability_nm"), gain=options["gain"],
                     progress=progress)
    number = last["number"] + 1
    with one_step(progress, "tool set"):
        tool_set = _tool_set(here, loop, last["measured"], measured)
    with atomic_path(loop / pass_name(number), directory=True) as folder:
        folder.mkdir()
        np.save(folder / "correction.npy", step.correction)
        report = dict(step.report, number=number, measured_pass=last["number"],
                      tool_set=tool_set)
        report["program"], path, nc = _program(nominal, step.correction, folder, options,
                                               progress)
        report["zernike_repeatable"] = _zernike(nominal, step)
        report["trend"] = _trend(manifest, step)
        (folder / "report.json").write_text(json.dumps(report, indent=2, sort_keys=True))
        maps = _pictures(nominal, step, folder, report)
        if page is not None:
            with one_step(progress, "report.html"):
                page(folder, PassView(report, nominal.points[:, :2], maps,
                                      [loop / "nominal.zarr"] + [here / "measured" / name
                                                                 for name in last["measured"]],
                                      path, report["program"]["dialect"], nc))
    if overview is not None:
        with one_step(progress, "loop page"):
            overview(loop)
    manifest["passes"].append({"number": number, "measured": []})
    manifest["memory"] = step.memory.as_dict()
    manifest["files"].update(files_of(loop / pass_name(number), loop))
    _write_manifest(loop, manifest)
    return report


def _tool_set(here: Path, loop: Path, names: list, measured: list) -> dict:
    """The tool set (tpkern.correction.toolset) the pass's parts show, against the cloud
    that pass cut (its corrected cloud: the loop's own correction takes up the cone a tool
    set leaves, so the nominal would hide it), or why it could not be fitted."""
    from ..errors import TpkernError
    from ..io.files import open_cloud
    from .toolset import fit_tool_set

    cut = here / "corrected.zarr" if (here / "corrected.zarr").exists() else loop / "nominal.zarr"
    try:
        fit = fit_tool_set(open_cloud(cut).points, list(zip(names, measured)))
    except TpkernError as exc:
        return {"not_fitted": str(exc)}
    return {**fit.as_report(), "against": cut.name}


def _program(nominal, correction: np.ndarray, folder: Path, options: dict,
             progress: Optional[ProgressCallback] = None) -> tuple:
    """The pass's program from nominal - correction: its tool path and NC program, made as
    `tpkern toolpath` makes one (within the loop's tolerance, timed within its machine
    profile, X-Z where its axes allow)."""
    from ..io.files import write_cloud
    from ..pipeline.run import ToolpathJob, cloud_program
    from ..plugin.dialects import NCOptions
    from ..plugin.registry import get_registry
    from ..progress import StepTimer
    from ..tool.tool_set import ToolSet
    from ..types import Cloud, Spiral, Tool
    from .form_error import compensate

    corrected = compensate(nominal, correction) if np.any(correction) else Cloud(
        nominal.points.copy(), kind=nominal.kind, grid=nominal.grid, attrs=dict(nominal.attrs))
    if np.any(correction):
        write_cloud(corrected, folder / "corrected.zarr")
    writer = get_registry().dialect(options["dialect"])
    name = f"program{writer.suffix}"
    machine = folder.parent / MACHINE if options.get("machine") else None
    cut = folder / "corrected.zarr" if np.any(correction) else folder.parent / "nominal.zarr"
    job = ToolpathJob(cloud=cut, out=folder / name,
                      tool=Tool(options["tool_radius"], options["rake_angle"]),
                      spiral=Spiral(r_out=options["r_out"], feed=options["feed"],
                                    angle_step=options["angle_step"]),
                      dialect=writer.name, nc=NCOptions(decimals=options["decimals"]),
                      tolerance=options.get("tolerance"), machine=machine,
                      axes=options.get("axes", "xzc"),
                      tool_offset=ToolSet(*options["tool_offset"])
                      if options.get("tool_offset") else None)
    result = cloud_program(corrected, job, writer, StepTimer(progress), progress)
    path = result.path
    assert path is not None  # in memory: the path is kept
    execution = result.execution or {}
    program = {"file": name, "dialect": writer.name, "points": len(path)}
    if execution.get("two_axis"):
        program.update(axes="xz", program_points=execution["program_points"])
    if execution.get("cycle_s") is not None:
        program["cycle_s"] = float(execution["cycle_s"])
    if execution:
        from .corrective_pass import program_record

        program["lines"] = program_record(execution, options.get("tolerance"))["lines"]
    return program, path, result.options or job.nc


def _zernike(nominal, step) -> list:
    from .zernike import fringe_terms

    xy = nominal.points[:, :2]
    radius = float(np.hypot(*xy[np.isfinite(nominal.points[:, 2])].T).max())
    gained = step.correction  # what this pass takes off (accumulated): the repeatable error
    return fringe_terms(xy, gained, radius)


def _trend(manifest: dict, step) -> list:
    """Measured RMS and the floor per pass so far (nm), this one last."""
    earlier = manifest.get("trend", [])
    row = {"pass": manifest["passes"][-1]["number"], "measured_rms_nm": step.report[
        "measured_rms_nm"], "floor_rms_nm": step.gains.floor_rms_nm(),
        "predicted_next_rms_nm": float(np.sqrt(step.gains.predicted_next.sum()) * 1e6)}
    manifest["trend"] = [*earlier, row]
    return manifest["trend"]


def _pictures(nominal, step, folder: Path, report: dict) -> dict:
    """Maps of the mean measured error and the correction; the gains by band; the trend.
    Returns the maps (name -> (values mm, title))."""
    from ..plots import _pyplot, _save, plot_form_error
    from .form_error import mean_of_parts

    xy = nominal.points[:, :2]
    maps = {"measured_error.png": (mean_of_parts(step.errors),
                                   f"Mean measured error, pass {report['measured_pass']}"),
            "correction.png": (step.correction,
                               f"Correction taken off in pass {report['number']}")}
    for name, (values, title) in maps.items():
        plot_form_error(xy, values, folder / name, title=title)
    plt = _pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.6))
    labels = step.gains.labels
    left.bar(range(len(labels)), step.gains.gain, color="#4477aa")
    left.set_xticks(range(len(labels)), labels, rotation=20, fontsize=8)
    left.set_ylim(0, 1.05)
    left.set_ylabel("gain")
    left.set_title("Gain by band of wavelengths")
    trend = report["trend"]
    passes = [t["pass"] for t in trend]
    right.plot(passes, [t["measured_rms_nm"] for t in trend], "o-", label="measured (in band)")
    right.plot(passes, [t["floor_rms_nm"] for t in trend], "s--", label="non-repeatable floor")
    right.set_xlabel("pass")
    right.set_ylabel("RMS nm")
    right.set_title("Trend over passes")
    right.legend(fontsize=8)
    _save(fig, folder / "gains_and_trend.png")
    return maps


