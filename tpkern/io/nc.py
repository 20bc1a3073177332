"""Writing NC programs: the dialect-independent part (header facts, atomic files)."""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable, Iterable, Optional, Union

import numpy as np

from ..errors import CutCheckError, ToolpathParameterError
from ..plugin.dialects import NCDialect, NCOptions
from ..types import PathSummary, ToolPath
from .atomic import atomic_path


def _summary(path: Union[ToolPath, PathSummary]) -> PathSummary:
    return path.summary() if isinstance(path, ToolPath) else path


def angle_step(path: Union[ToolPath, PathSummary]) -> float:
    """The path's typical spindle-angle step, degrees (the median: an arc cap varies it)."""
    return _summary(path).angle_step


def header_facts(path: Union[ToolPath, PathSummary], options: NCOptions) -> list[str]:
    """The lines every program header states, without comment markers."""
    from .. import __version__

    path = _summary(path)
    step = path.angle_step
    return [
        f"tool path by tpkern {__version__}",
        f"source: {options.source or 'unknown'}",
        f"tool: nose radius {path.tool.radius:.6f} mm, rake angle {path.tool.rake_angle:.4f} deg",
        f"spiral: r_out {path.spiral.r_out} mm, r_in {path.spiral.r_in} mm, feed "
        f"{path.spiral.feed} mm/rev, angle step {step:.6g} deg, {path.points} points",
        ("spindle: timed by the machine profile (below)" if options.timed else
         f"spindle: {options.spindle_rpm:g} rpm, one speed for the whole spiral (no machine "
         "profile that bounds the spindle: nothing times the program)"),
        f"units: mm and degrees; C continuous; Z reference: tool "
        f"{'tip (center - r_T)' if options.z_reference == 'tip' else 'center'}"
        f"{f', Z offset {options.z_offset} mm' if options.z_offset else ''}",
        f"signs: X {'+' if options.x_sign > 0 else '-'}, C {'+' if options.c_sign > 0 else '-'}",
    ]


def timing_facts(program) -> list[str]:
    """Header lines of a timed program: its cycle time, the constant speed's beside it."""
    from ..controller.timed import LIFT_SPAN_DEG
    from ..controller.trajectory import LEAD_LIFT_MM

    timing = program.timing
    if not timing:
        return []
    low, high = timing["rpm_range"]
    facts = [f"schedule: the fastest within {timing['profile']} at {timing['margin']:.0%} of "
             f"every limit, from rest to rest; cycle {timing['section_s']:.3f} s (cut "
             f"{timing['cut_s']:.3f} s, leads {timing['lead_s']:.3f} s); spindle {low:.4g} ... "
             f"{high:.4g} rpm over the cut",
             f"one constant speed within the same limits: {timing['constant_rpm']:.4g} rpm, "
             f"{timing['constant_s']:.3f} s with its spin-up and stop",
             f"leads: {timing['lead_turns'][0]:g} and {timing['lead_turns'][1]:g} revolutions, "
             f"the spiral continued in the air (Z lifted {LEAD_LIFT_MM:g} mm over "
             f"{LIFT_SPAN_DEG:g} deg), C, X and Z from rest and back to rest within the limits"]
    from ..controller.trajectory import one_segment_time, timing_words

    facts.append(timing_words(program.trajectory))
    if one_segment_time(program.trajectory):
        facts.append(f"spline segment time {timing['segment_ms']:.4f} ms")
    return facts


def two_axis_facts(path: Union[ToolPath, PathSummary], profile, spindle: dict,
                   options: NCOptions) -> list[str]:
    """Header lines of an X-Z program (tpkern.controller.two_axis)."""
    from ..controller.two_axis import cycle_time

    facts = [line for line in header_facts(path, options) if not line.startswith("spindle:")]
    variation = profile.variation
    css = spindle.get("cutting_speed")
    facts += ["two-axis program: X and Z only, the spindle in velocity mode ("
              + (f"constant surface speed {css:g} m/min up to {spindle['rpm_cap']:g} rpm"
                 if css else f"{spindle['rpm_cap']:g} rpm")
              + (f"; the speed from {spindle['rpm_source']}" if spindle.get("rpm_source")
                 else "") + ")",
              f"rotationally symmetric: the tool-center heights vary by at most "
              f"{variation['max_nm']:.3g} nm around a ring (at radius "
              f"{variation['radius_mm']:.4f} mm)",
              f"motion: straight lines through {profile.X.shape[0]} profile points, chord "
              f"within {profile.chord_nm:.3g} nm of the profile; feed {profile.feed:g} mm/rev",
              f"cycle {cycle_time(profile, spindle['rpm_cap'], css):.3f} s"]
    return facts


def motion_facts(trajectory: str, precompensate: str = "none", lead_points: int = 0) -> list[str]:
    """Header lines that say how the controller moves through the section, and why."""
    facts = {"linear": ["motion: straight lines between the points (G01), the cut is the "
                        "chord of the path between them"],
             "bspline": [f"motion: uniform cubic B-spline through way points (P(n-1) + 4 P(n) "
                         f"+ P(n+1)) / 6; pre-compensation {precompensate}"
                         + {"exact": ": the way points equal the tool path",
                            "3pt": ": local (-P(n-1) + 8 P(n) - P(n+1)) / 6",
                            "none": ": the cut passes inside the points"}[precompensate]],
             "hermite": ["motion: PVT cubics through every point with velocities of the C2 "
                         "spline through the points (mm/s and deg/s: Coord[x].FeedTime = "
                         "1000 ms)"]}[trajectory]
    if lead_points:
        facts.append(f"lead-in and lead-out: {lead_points} points each on the spiral continued "
                     "beyond the cut ends, Z lifted above the path, so the controller's start "
                     "and stop curves run in the air")
    return facts


def program_for(path: ToolPath, dialect: NCDialect, options: NCOptions):
    """The interpolated section ``dialect`` writes for ``path`` (tpkern.controller.trajectory;
    timed by the machine profile where it bounds the spindle, tpkern.controller.timed)."""
    from ..controller.trajectory import programmed_axes

    if options.timed:
        from ..controller.timed import timed_program

        return timed_program(path.X, path.Z, path.c, dialect.trajectory, options.machine,
                             options.precompensate, options.decimals)
    return programmed_axes(path, dialect.trajectory, segment_time_ms(path, options) / 1000.0,
                           options.precompensate)


JERK_ROOM = 1.01  # a jerk read back within this share of the profile's figure is kept


def decimals_for_jerk(path: ToolPath, dialect: NCDialect,
                      options: NCOptions) -> tuple[NCOptions, Optional[str]]:
    """The options with as many decimals (up to 9) as the profile's jerk limits need, and a
    line saying why, where they need more: rounding a position to 1 nm puts up to
    12 q / T^3 of jerk into a cubic of T seconds (6e4 mm/s^3 at 0.6 ms), more than a slow
    slide's limit, whatever the schedule. Only for timed programs whose profile states a
    jerk and whose motion has one (not G01's steps)."""
    from ..controller.machine import peak_dynamics
    from ..controller.trajectory import rounded

    profile = options.machine
    if not options.timed or profile is None:
        return options, None
    jerks = {axis: limits.jerk for axis, limits in profile.axes.items() if limits.jerk}
    if not jerks:
        return options, None
    # one schedule: the program at the given decimals, rounded to each count in turn (more
    # decimals only lower the rounding's share of every limit), then kept for the count
    # chosen, so that the writer plays the same schedule
    program = program_for(path, dialect, options)
    if program.stepped:
        return options, None
    span = (0.0, float(program.knots - 1))
    first, chosen = None, 9
    for decimals in range(options.decimals, 10):
        peaks = peak_dynamics(rounded(program, decimals), span)
        over = {axis: peaks[axis]["jerk"] for axis, limit in jerks.items()
                if peaks[axis]["jerk"] > JERK_ROOM * limit}
        if first is None:
            first = over
        if not over:
            chosen = decimals
            break
    if chosen == options.decimals:
        return options, None
    from ..controller.timed import keep_schedule

    trial = dataclasses.replace(options, decimals=chosen)
    keep_schedule(program, path.X, path.Z, path.c, dialect.trajectory, profile,
                  options.precompensate, chosen)
    said = "; ".join(f"{axis} {jerk:.3g} > {jerks[axis]:.3g}"
                     for axis, jerk in (first or {}).items())
    return trial, (f"decimals raised from {options.decimals} to {chosen}: with "
                   f"{options.decimals}, the rounding alone asks more jerk than the profile "
                   f"gives ({said})")


def program_for_blocks(summary: PathSummary, blocks: Iterable[ToolPath], dialect: NCDialect,
                       options: NCOptions):
    """As :func:`program_for`, for a path given as consecutive blocks (X, Z and C held whole:
    the exact pre-compensation and the C2 velocities are global solves)."""
    from ..controller.trajectory import axis_program

    parts = list(blocks)
    X, Z, C = (np.concatenate([getattr(p, name) for p in parts]) for name in ("X", "Z", "c"))
    if options.timed:
        from ..controller.timed import timed_program

        return timed_program(X, Z, C, dialect.trajectory, options.machine,
                             options.precompensate, options.decimals)
    return axis_program(X, Z, C, summary.spiral.feed, dialect.trajectory,
                        segment_time_ms(summary, options) / 1000.0, options.precompensate)


def execution_report(path: ToolPath, dialect: NCDialect, options: NCOptions,
                     profile=None) -> dict:
    """What the controller will cut with ``dialect``'s program for ``path``: the predicted
    executed error (nm, over the cut, to the written decimals), program lines, the path's
    noise and, with a machine ``profile`` (tpkern.controller.machine), the axis dynamics."""
    from ..controller.machine import dynamics_report
    from ..controller.trajectory import NOISE_WARN_NM, executed_errors, path_noise_nm

    program = program_for(path, dialect, options)
    predicted = executed_errors(path, program, decimals=options.decimals)
    report = {"dialect": dialect.name, "trajectory": dialect.trajectory,
              "precompensate": program.precompensate, "decimals": options.decimals,
              "predicted_executed": predicted, "program_points": len(program),
              "lead_points": program.lead_points, "angle_step": angle_step(path),
              "max_arc_length": path.spiral.max_arc_length, "warnings": []}
    noise = path_noise_nm(path.Z)
    report["path_noise_nm"] = noise
    if program.amplifies_noise and noise > NOISE_WARN_NM:
        report["warnings"].append(
            f"the path carries ~{noise:.2g} nm of point-to-point noise; exact "
            "pre-compensation programs it up to 3x larger (the way points keep it as is, the "
            "Z accelerations grow): smooth the cloud first (smooth_radius) or pre-compensate "
            "with '3pt'")
    if program.timing is not None and options.machine is not None:
        from ..controller.machine import timed_report

        report["dynamics"] = timed_report(program, options.machine)
        report["cycle_s"] = program.timing["section_s"]
    elif profile is not None or not program.stepped:
        report["dynamics"] = dynamics_report(program, options.spindle_rpm, profile)
        report["cycle_s"] = program.cycle_s
    else:
        report["cycle_s"] = program.cycle_s
    report["notes"] = []
    if program.timing is None and profile is None:
        report["notes"].append(
            f"one spindle speed ({options.spindle_rpm:g} rpm) for the whole spiral, "
            f"{program.cycle_s:.1f} s: give --machine PROFILE.toml to time the program "
            "within the machine's limits")
    return report


def execution_lines(report: dict, tolerance: Optional[float] = None) -> list:
    """What the machine will cut, as (kind, line) pairs: "fact", "warning" or "note". The
    console prints them (cli/summary.py) and the pages show them, in the same words."""
    from ..controller.machine import describe
    from ..controller.trajectory import advice, describe_motion

    if report.get("two_axis"):
        spindle, variation = report["spindle"], report["variation"]
        css = spindle.get("cutting_speed")
        return [
            ("fact", f"two-axis program ({report['dialect']}): X and Z only, the spindle in "
                     f"velocity mode at " + (f"{css:g} m/min up to {spindle['rpm_cap']:g} rpm"
                                             if css else f"{spindle['rpm_cap']:g} rpm")
             + (f" ({spindle['rpm_source']})" if spindle.get("rpm_source") else "")
             + f"; {report['program_points']:,} profile points, chord within "
             f"{report['chord_nm']:.3g} nm; cycle {report['cycle_s']:.1f} s"),
            ("fact", f"rotationally symmetric: the heights vary by at most "
                     f"{variation['max_nm']:.3g} nm around a ring (largest at radius "
                     f"{variation['radius_mm']:.4f} mm)")]
    e = report["predicted_executed"]
    step = f"angle step {report['angle_step']:.4g} deg"
    if report.get("max_arc_length"):
        step += f", arc <= {report['max_arc_length'] * 1e3:.4g} um"
    lines = [("fact", f"executed as {report['dialect']} "
                      f"({describe_motion(report['trajectory'], report['precompensate'])}): "
                      f"e_max {e['e_max']:.3g} nm, e_mean {e['e_mean']:.3g} nm (predicted over "
                      f"the cut, {report['decimals']} decimals"
              + (f", budget {tolerance:g} nm" if tolerance is not None else "")
              + f"); {report['program_points']:,} program points, {step}"
              + (f"; cycle {report['cycle_s']:.1f} s" if report.get("cycle_s") else ""))]
    lines += [("fact", line) for line in (describe(report["dynamics"])
                                          if "dynamics" in report else [])]
    lines += [("warning", line) for line in report["warnings"]]
    lines += [("note", line) for line in report.get("notes", [])]
    lines += [("note", line) for line in advice(report["trajectory"], report["precompensate"],
                                                 e["e_max"], tolerance)]
    return lines


def segment_time_ms(path: Union[ToolPath, PathSummary], options: NCOptions) -> float:
    """Time per segment at the typical angle step and the spindle speed, ms."""
    return angle_step(path) / (360.0 * options.spindle_rpm / 60.0) * 1000.0


def write_program(path: ToolPath, dialect: NCDialect, out: Path, options: NCOptions) -> None:
    """Write ``path`` as a program of ``dialect`` to ``out``: temporary name, then rename."""
    with atomic_path(out) as tmp, open(tmp, "w", newline="\n") as stream:
        dialect.write(path, stream, options=options)


def write_program_blocks(summary: PathSummary, blocks: Callable[[], Iterable[ToolPath]],
                         dialect: NCDialect, out: Path, options: NCOptions) -> None:
    """Write a program from consecutive blocks of a path that is not held in memory.

    ``blocks()`` yields the path's points in order as tool paths of a few thousand to a few
    million points. Dialects that stream (``write_stream``) never see the whole path.
    """
    if options.timed and options.machine is not None and any(
            limits.jerk for limits in options.machine.axes.values()):
        # the decimals a profile's jerk needs, as a path in memory gets them (the axes are
        # held whole for the schedule anyway)
        parts = list(blocks())
        whole = ToolPath(**{name: np.concatenate([getattr(p, name) for p in parts])
                            for name in parts[0].columns()},  # type: ignore[arg-type]
                         tool=summary.tool, spiral=summary.spiral)
        options, _ = decimals_for_jerk(whole, dialect, options)
    with atomic_path(out) as tmp, open(tmp, "w", newline="\n") as stream:
        dialect.write_stream(summary, blocks(), stream, options=options)


def check_tolerance(report: dict, tolerance: Optional[float], out) -> None:
    """Refuse a program whose predicted executed error exceeds the budget."""
    e = report["predicted_executed"]["e_max"]
    if tolerance is not None and e > tolerance:
        raise ToolpathParameterError(
            f"{out}: the {report['dialect']} program would cut {e:.3g} nm off the path, over the "
            f"{tolerance:g} nm budget (nothing written); compute the path with this dialect "
            f"and a tolerance of {tolerance:g} nm, which picks the step")


def check_strict(report: dict, strict: bool) -> None:
    """With ``strict``, an excess of the machine profile is an error."""
    excess = (report.get("dynamics") or {}).get("excess") or []
    if strict and excess:
        raise CutCheckError("the program exceeds the machine profile: " + "; ".join(excess)
                            + " (strict: nothing written)")


def buffer_note(dialect: Optional[NCDialect], points: int) -> Optional[str]:
    """A note where the program may not fit the controller's program buffer, naming the
    dialect's streaming form (read from the dialect's capabilities, not its name)."""
    limit = getattr(dialect, "program_buffer_lines", None)
    streaming = getattr(dialect, "streaming_form", None)
    if dialect is None or not limit or not streaming or points <= limit:
        return None
    return (f"the program has {points:,} point lines; if the controller's program buffer "
            f"cannot hold it, write it as {streaming} and stream it")


def record_program(toolpath: Path, out: Path, options: NCOptions, report: dict) -> None:
    """Note in a .zarr tool path which dialect and options wrote a program from it, so a
    simulation cuts with the same motion."""
    import dataclasses

    from .store import record_program as record

    if Path(toolpath).suffix.lower() == ".zarr":
        record(Path(toolpath), {"file": str(out), "dialect": report["dialect"],
                                "options": dataclasses.asdict(options),
                                "predicted_executed": report["predicted_executed"]})


def export_program(toolpath: Path, dialect: NCDialect, out: Path, options: NCOptions, *,
                   tolerance: Optional[float] = None, machine: Optional[Path] = None,
                   strict: bool = False, tool_radius: Optional[float] = None,
                   rake_angle: Optional[float] = None,
                   tool_offset=None) -> tuple[dict, ToolPath, NCOptions]:
    """Write a tool-path file as a program of ``dialect``; returns the execution report, the
    path and the options it was written with (the decimals the budget chose, the machine
    profile). With ``tolerance`` (nm) the decimals follow the budget and a program over it is
    refused: the points are fixed here. ``tool_offset`` (tpkern.tool.tool_set.ToolSet): X and C
    programmed for a tool known to be off."""
    import dataclasses

    from ..controller.machine import read_profile
    from ..controller.tolerance import decimals_for
    from ..tool.tool_set import compensated
    from .files import read_toolpath

    path = compensated(read_toolpath(toolpath, tool_radius, rake_angle), tool_offset)
    if tolerance is not None:
        options = dataclasses.replace(options, decimals=decimals_for(tolerance,
                                                                     options.decimals))
    profile = read_profile(machine) if machine else None
    if profile is not None:
        options = dataclasses.replace(options, machine=profile)
    options, jerk_note = decimals_for_jerk(path, dialect, options)
    report = execution_report(path, dialect, options, profile)
    if jerk_note:
        report["notes"].append(jerk_note)
    check_tolerance(report, tolerance, out)
    check_strict(report, strict)
    write_program(path, dialect, out, options)
    record_program(toolpath, out, options, report)
    return report, path, options


def join_programs(texts: list, comment: str, safe_z: float, decimals: int,
                  titles: list) -> str:
    """Programs of one dialect's passes as one program, cut in order: each pass's header
    under its title, the first program's opening, the last one's end; between two passes
    the tool rises to ``safe_z`` (above everything the program reaches), moves over the next
    pass's start there, and the next pass's own approach takes it down."""
    pmac = comment == "//"
    out = []
    for i, (text, title) in enumerate(zip(texts, titles)):
        lines = text.splitlines()
        if pmac:
            note = f"// pass {i + 1}: {title}"
            body = [line for line in lines if (i == 0 or not line.startswith("open "))
                    and (i == len(texts) - 1 or line != "close")]
        else:
            note = f"(pass {i + 1}: {title})"
            body = [line for line in lines if i == len(texts) - 1 or line not in ("M30", "M5")]
        if i > 0:
            approach = next(k for k, line in enumerate(body) if is_approach(line, pmac))
            over = over_start(body[approach], safe_z, decimals, pmac)
            body = body[:approach] + over + body[approach:]
        out.append(note)
        out.extend(body)
        if i < len(texts) - 1:
            out.append(f"Z{safe_z:.{decimals}f}  // rise between passes" if pmac else
                       f"G00 Z{safe_z:.{decimals}f} (rise between passes)")
    return "\n".join(out) + "\n"


def is_approach(line: str, pmac: bool) -> bool:
    return line.endswith("// approach") if pmac else line.startswith("G00 X")


def over_start(approach: str, safe_z: float, decimals: int, pmac: bool) -> list:
    """The moves at ``safe_z`` over the point an approach line goes to."""
    import re

    words = dict(re.findall(r"([XC])(-?\d+(?:\.\d+)?)", approach.split("//")[0]
                            .split("(")[0]))
    xc = " ".join(f"{axis}{words[axis]}" for axis in ("X", "C") if axis in words)
    if pmac:
        x, *c = xc.split(" ")
        return [f"{x} Z{safe_z:.{decimals}f}" + (f" {c[0]}" if c else "")]
    return [f"G00 {xc}"]
