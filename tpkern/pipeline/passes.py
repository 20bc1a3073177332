"""A program with every pass from a blank: the roughing passes on their own spiral, then the
finishing pass, each timed by its own schedule (tpkern.controller.passes has the plan)."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..controller.passes import describe_passes, plan_passes, stock_heights
from ..errors import ToolpathParameterError
from ..types import Spiral, ToolPath

SAFE_MM = 1.0  # between passes the tool rises this far above the highest point it reaches
ROUGH_TOLERANCE_NM = 1000.0  # a roughing pass's X-Z profile follows its levels this closely


@dataclasses.dataclass(frozen=True)
class PassOptions:
    """What ``--stock`` and its companions ask."""

    stock: object                 # a Z height (float), a cloud (N, 3) or a surface
    depth_of_cut: float = 0.05    # mm
    finish_depth: float = 0.01    # mm: what the finishing pass takes off
    rough_feed: Optional[float] = None  # mm/rev (default: 5x the finishing feed)
    program_per_pass: bool = False
    stock_name: str = ""


def read_stock(text: str, placement=None):
    """``--stock``: a number (a Z height, mm), a surface ``NAME:KEY=VALUE,...`` (as ``tpkern
    surface`` takes them), or a cloud file."""
    from ..io.files import open_cloud
    from ..surfaces.examples import make_surface

    try:
        return float(text)
    except ValueError:
        pass
    if ":" in text and not Path(text).exists():
        name, _, params = text.partition(":")
        pairs = dict(item.split("=", 1) for item in params.split(",") if "=" in item)
        return make_surface(name.strip(), pairs)
    cloud = open_cloud(Path(text))
    if placement is not None:
        cloud = placement.apply(cloud)
    return cloud.points


def with_shift(path: ToolPath, degrees: float) -> ToolPath:
    """``path`` with C moved by ``degrees`` (a multiple of 360: the same azimuths)."""
    return dataclasses.replace(path, c=path.c + degrees)


def passes_program(finish: ToolPath, generate: Callable[[Spiral], ToolPath], writer, out: Path,
                   options, passes: PassOptions, program_for, write_text) -> dict:
    """Plan and write the passes; returns their report (one line a pass, totals)."""
    from ..io.atomic import atomic_path
    from ..io.nc import join_programs

    rough_feed = passes.rough_feed or 5.0 * finish.spiral.feed
    if not rough_feed > 0:
        raise ToolpathParameterError(f"the roughing feed must be > 0 mm/rev, got {rough_feed}")
    rough_spiral = dataclasses.replace(finish.spiral, feed=rough_feed)
    rough = generate(rough_spiral) if rough_feed != finish.spiral.feed else finish
    plans = plan_passes(finish, rough, stock_heights(passes.stock, finish, finish.tool.radius),
                        stock_heights(passes.stock, rough, finish.tool.radius),
                        passes.depth_of_cut, passes.finish_depth)
    sense = 1.0 if finish.c[-1] >= finish.c[0] else -1.0
    texts, times, end_c, written = [], [], None, []
    for plan in plans:
        path = plan.path
        program = program_for(path, writer, options, plan.kind)
        first, last = float(program.C[0]), float(program.C[-1])
        if end_c is not None:  # start this pass a whole number of turns after the last
            behind = sense * (end_c - first)
            shift = sense * 360.0 * math.ceil(max(behind, 0.0) / 360.0 + 1e-12)
            path = with_shift(path, shift)
            last += shift
        end_c = last
        times.append(program.timing["section_s"] if program.timing else program.cycle_s)
        written.append(path)
        texts.append(write_text(path, plan.kind))
    safe = max(float(np.max(p.Z)) for p in written) + options.z_offset + SAFE_MM
    if options.z_reference == "center":
        safe += finish.tool.radius
    titles = [f"{plan.kind}, {plan.removed_mm3:.4g} mm^3, deepest {plan.deepest_mm * 1e3:.2f} "
              f"um, {time:.1f} s" for plan, time in zip(plans, times)]
    files = []
    if passes.program_per_pass:
        for i, text in enumerate(texts):
            name = out.with_name(f"{out.stem}_pass{i + 1:02d}{out.suffix}")
            with atomic_path(name) as tmp:
                Path(tmp).write_text(text)
            files.append(name)
    else:
        joined = join_programs(texts, writer.comment_prefix, safe, options.decimals, titles)
        with atomic_path(out) as tmp:
            Path(tmp).write_text(joined)
        files.append(out)
    return {"passes": [{"kind": p.kind, "removed_mm3": p.removed_mm3,
                        "deepest_mm": p.deepest_mm, "seconds": t,
                        "r_out": float(p.path.X[0]), "r_in": float(p.path.X[-1]),
                        "feed": p.path.spiral.feed} for p, t in zip(plans, times)],
            "lines": describe_passes(plans, times), "files": [str(f) for f in files],
            "total_s": float(sum(times)),
            "removed_mm3": float(sum(p.removed_mm3 for p in plans))}
