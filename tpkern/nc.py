"""Writing NC programs: the dialect-independent part (header facts, atomic files)."""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Iterable, Union

from .atomic import atomic_path
from .dialects import NCDialect, NCOptions
from .types import PathSummary, ToolPath


def _summary(path: Union[ToolPath, PathSummary]) -> PathSummary:
    return path.summary() if isinstance(path, ToolPath) else path


def angle_step(path: Union[ToolPath, PathSummary]) -> float:
    """The path's typical spindle-angle step, degrees (the median: an arc cap varies it)."""
    return _summary(path).angle_step


def header_facts(path: Union[ToolPath, PathSummary], options: NCOptions) -> list[str]:
    """The lines every program header states, without comment markers."""
    from . import __version__

    path = _summary(path)
    step = path.angle_step
    return [
        f"tool path by tpkern {__version__}",
        f"source: {options.source or 'unknown'}",
        f"tool: nose radius {path.tool.radius:.6f} mm, rake angle {path.tool.rake_angle:.4f} deg",
        f"spiral: r_out {path.spiral.r_out} mm, r_in {path.spiral.r_in} mm, feed "
        f"{path.spiral.feed} mm/rev, angle step {step:.6g} deg, {path.points} points",
        f"spindle: {options.spindle_rpm:g} rpm",
        f"units: mm and degrees; C continuous; Z reference: tool "
        f"{'tip (center - r_T)' if options.z_reference == 'tip' else 'center'}"
        f"{f', Z offset {options.z_offset} mm' if options.z_offset else ''}",
        f"signs: X {'+' if options.x_sign > 0 else '-'}, C {'+' if options.c_sign > 0 else '-'}",
    ]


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
    with atomic_path(out) as tmp, open(tmp, "w", newline="\n") as stream:
        dialect.write_stream(summary, blocks(), stream, options=options)
