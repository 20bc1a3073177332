"""Writing NC programs: the dialect-independent part (header facts, atomic files)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .atomic import atomic_path
from .dialects import NCDialect, NCOptions
from .types import ToolPath


def angle_step(path: ToolPath) -> float:
    """The path's typical spindle-angle step, degrees (the median: an arc cap varies it)."""
    steps = np.abs(np.diff(path.c))
    return float(np.median(steps)) if steps.size else path.spiral.angle_step


def header_facts(path: ToolPath, options: NCOptions) -> list[str]:
    """The lines every program header states, without comment markers."""
    from . import __version__

    step = angle_step(path)
    return [
        f"tool path by tpkern {__version__}",
        f"source: {options.source or 'unknown'}",
        f"tool: nose radius {path.tool.radius:.6f} mm, rake angle {path.tool.rake_angle:.4f} deg",
        f"spiral: r_out {path.spiral.r_out} mm, r_in {path.spiral.r_in} mm, feed "
        f"{path.spiral.feed} mm/rev, angle step {step:.6g} deg, {len(path)} points",
        f"spindle: {options.spindle_rpm:g} rpm",
        f"units: mm and degrees; C continuous; Z reference: tool "
        f"{'tip (center - r_T)' if options.z_reference == 'tip' else 'center'}"
        f"{f', Z offset {options.z_offset} mm' if options.z_offset else ''}",
        f"signs: X {'+' if options.x_sign > 0 else '-'}, C {'+' if options.c_sign > 0 else '-'}",
    ]


def segment_time_ms(path: ToolPath, options: NCOptions) -> float:
    """Time per segment at the typical angle step and the spindle speed, ms."""
    return angle_step(path) / (360.0 * options.spindle_rpm / 60.0) * 1000.0


def write_program(path: ToolPath, dialect: NCDialect, out: Path, options: NCOptions) -> None:
    """Write ``path`` as a program of ``dialect`` to ``out``: temporary name, then rename."""
    with atomic_path(out) as tmp, open(tmp, "w", newline="\n") as stream:
        dialect.write(path, stream, options=options)
