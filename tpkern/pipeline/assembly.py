"""One assembly of a tool path from its spiral points and their heights, for every pipeline."""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..types import RunStats, Spiral, Tool, ToolPath


def assemble_path(c: np.ndarray, xy: np.ndarray, values: np.ndarray, tool: Tool,
                  spiral: Spiral, stats: Optional[RunStats] = None,
                  given_xy: bool = False) -> ToolPath:
    """The tool path of spiral points (C, XY) with rows ``values`` = (z, cx, cy, cz).

    X is the steady-X radius r_out - feed * phi / 360 (phi the swept angle, so X falls by
    exactly one feed a revolution even where the arc cap shortens the steps), or the radius
    of positions not on the spiral (``given_xy``); Z is the tool tip, the tool center's
    height less r_T.
    """
    phi = (c - spiral.start_angle) * spiral.direction
    z = values[:, 0].copy()
    return ToolPath(c=c, x=xy[:, 0].copy(), y=xy[:, 1].copy(), z=z,
                    X=np.hypot(xy[:, 0], xy[:, 1]) if given_xy
                    else spiral.r_out - spiral.feed * phi / 360.0,
                    Z=z - tool.radius,
                    cx=values[:, 1].copy(), cy=values[:, 2].copy(), cz=values[:, 3].copy(),
                    tool=tool, spiral=spiral, stats=stats if stats is not None else RunStats())
