"""Passes from a blank: roughing down from the stock by at most a depth of cut, then the
finishing pass; and the feed marks' roughness.

Heights are tool-tip heights (the program's Z). At every spiral point with stock height S
and finished tool-tip height F, roughing pass k cuts to

    L_k = min(L_(k-1), max(F + finish_depth, S - k * depth_of_cut)),   L_0 = S,

so no pass cuts deeper than the depth of cut, none goes below the finishing offset, and a
point already at its level (the stock below it, or the surface reached) is cut in the air.
A pass keeps only the revolutions where it removes material (one more either side); a pass
that removes nothing anywhere is left out. The finishing pass takes the last level down to
F. The volume a pass removes is the integral over the XY plane of the height it takes off,
summed along its spiral with the area each point stands for (radius x feed x spindle
angle, the trapezoid rule in the angle): a steady-X spiral sweeps its annulus once.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..errors import ToolpathParameterError
from ..types import ToolPath

AIR_MM = 1e-9   # a point whose level drops by less than this is cut in the air


@dataclass(frozen=True)
class PassPlan:
    """One pass: its path, what it removes and how deep it cuts."""

    kind: str                 # "rough" or "finish"
    number: int               # 1, 2, ... in the order they are cut
    path: ToolPath
    removed_mm3: float
    deepest_mm: float


def roughness_nm(feed: float, radius: float, edge=None) -> float:
    """Theoretical peak-to-valley of the feed marks, nm: f^2 / (8 r_T) for a round nose;
    with a measured ``edge`` (tpkern.tool.edge.ToolEdge) the lower envelope of its shape placed
    every feed, over one feed."""
    if edge is None:
        return feed * feed / (8.0 * radius) * 1e6
    first, step, heights = edge.profile()
    offsets = first + step * np.arange(heights.shape[0])
    x = np.linspace(0.0, feed, 401)
    reach = int(math.ceil(max(abs(offsets[0]), abs(offsets[-1])) / feed)) + 1
    surface = np.full_like(x, np.inf)
    for k in range(-reach, reach + 1):
        local = x - k * feed
        inside = (local >= offsets[0]) & (local <= offsets[-1])
        height = np.interp(local, offsets, heights)
        surface = np.where(inside, np.minimum(surface, height), surface)
    if not np.all(np.isfinite(surface)):
        raise ToolpathParameterError(f"the edge's reach does not cover a feed of {feed:g} mm")
    return float((surface.max() - surface.min()) * 1e6)


def feed_for_roughness(roughness: float, radius: float) -> float:
    """The feed per revolution whose marks are ``roughness`` nm peak to valley."""
    if not roughness > 0:
        raise ToolpathParameterError(f"the roughness must be > 0 nm, got {roughness}")
    return math.sqrt(8.0 * radius * roughness * 1e-6)


def area_weights(path: ToolPath) -> np.ndarray:
    """mm^2 each spiral point stands for: radius x feed x its share of the spindle angle
    (radians, trapezoid), so the sum over a spiral is the annulus it sweeps."""
    dphi = np.radians(np.abs(np.diff(path.c)))
    share = np.zeros(path.c.shape[0])
    share[:-1] += 0.5 * dphi
    share[1:] += 0.5 * dphi
    return np.abs(path.X) * path.spiral.feed * share


def level(stock: np.ndarray, finished: np.ndarray, k: int, depth_of_cut: float,
          finish_depth: float) -> np.ndarray:
    """The tool-tip height after roughing pass k (k = 0: the stock)."""
    out = np.asarray(stock, dtype=np.float64).copy()
    for j in range(1, k + 1):
        out = np.minimum(out, np.maximum(finished + finish_depth, stock - j * depth_of_cut))
    return out


def rough_count(stock: np.ndarray, finished: np.ndarray, depth_of_cut: float,
                finish_depth: float) -> int:
    """Roughing passes needed to bring the stock down to the finishing offset."""
    excess = float(np.max(stock - finished - finish_depth, initial=0.0))
    return int(math.ceil(excess / depth_of_cut - 1e-12)) if excess > AIR_MM else 0


def check_passes(depth_of_cut: float, finish_depth: float) -> None:
    if not depth_of_cut > 0:
        raise ToolpathParameterError(f"the depth of cut must be > 0 mm, got {depth_of_cut}")
    if not 0 <= finish_depth <= depth_of_cut:
        raise ToolpathParameterError(f"the finishing depth must lie in [0, the depth of cut "
                                     f"{depth_of_cut:g}] mm, got {finish_depth}")


def plan_passes(finish: ToolPath, rough: ToolPath, stock_finish: np.ndarray,
                stock_rough: np.ndarray, depth_of_cut: float, finish_depth: float
                ) -> list[PassPlan]:
    """The roughing passes on ``rough``'s spiral and the finishing pass ``finish``;
    ``stock_*`` the stock's tool-tip height at each spiral's points."""
    check_passes(depth_of_cut, finish_depth)
    count = rough_count(stock_rough, rough.Z, depth_of_cut, finish_depth)
    weights = area_weights(rough)
    plans: list = []
    previous = np.asarray(stock_rough, dtype=np.float64)
    for k in range(1, count + 1):
        current = level(stock_rough, rough.Z, k, depth_of_cut, finish_depth)
        cut = previous - current
        if cut.max(initial=0.0) <= AIR_MM:
            continue
        kept = cutting_span(rough, cut > AIR_MM)
        path = with_heights(rough, current)
        plans.append(PassPlan("rough", len(plans) + 1, path.rows(kept.start, kept.stop),
                              float(np.sum(cut * weights)), float(cut.max())))
        previous = current
    last = level(stock_finish, finish.Z, count, depth_of_cut, finish_depth)
    cut = last - finish.Z
    plans.append(PassPlan("finish", len(plans) + 1, finish,
                          float(np.sum(np.maximum(cut, 0.0) * area_weights(finish))),
                          float(cut.max(initial=0.0))))
    return plans


def cutting_span(path: ToolPath, cutting: np.ndarray) -> slice:
    """The points from one revolution before the first that cuts to one after the last."""
    where = np.flatnonzero(cutting)
    swept = np.abs(path.c - path.c[0])
    first = int(np.searchsorted(swept, swept[where[0]] - 360.0))
    last = int(np.searchsorted(swept, swept[where[-1]] + 360.0, side="right"))
    return slice(first, min(last, len(path)))


def with_heights(path: ToolPath, tip: np.ndarray) -> ToolPath:
    """``path`` with its tool tip at ``tip`` (the center and contact points moved alike)."""
    import dataclasses

    lift = tip - path.Z
    return dataclasses.replace(path, Z=tip.copy(), z=path.z + lift, cz=path.cz + lift)


def stock_heights(stock, path: ToolPath, radius: float) -> np.ndarray:
    """The stock's tool-tip height at ``path``'s points: a plane at a given Z, or the
    heights of a cloud (N, 3) interpolated linearly at the tool centers' XY, or a surface
    (tpkern.surfaces.analytic) sampled there."""
    if isinstance(stock, (int, float)):
        return np.full(len(path), float(stock))
    xy = np.column_stack([path.x, path.y])
    if hasattr(stock, "height"):
        return np.asarray(stock.height(xy[:, 0], xy[:, 1]), dtype=np.float64)
    from scipy.interpolate import LinearNDInterpolator

    points = np.asarray(stock, dtype=np.float64)
    points = points[np.isfinite(points).all(axis=1)]
    heights = LinearNDInterpolator(points[:, :2], points[:, 2])(xy)
    if not np.all(np.isfinite(heights)):
        raise ToolpathParameterError("the stock cloud does not cover the spiral: "
                                     f"{int(np.sum(~np.isfinite(heights)))} point(s) outside it")
    return heights


def describe_passes(plans: list, times: Optional[list] = None) -> list[str]:
    """One line a pass: kind, radial span, deepest cut, removed volume and time."""
    lines = []
    for i, plan in enumerate(plans):
        path = plan.path
        line = (f"pass {plan.number} ({plan.kind}, feed {path.spiral.feed:g} mm/rev): radius "
                f"{path.X[0]:.3f} ... {path.X[-1]:.3f} mm, deepest cut "
                f"{plan.deepest_mm * 1e3:.2f} um, removed {plan.removed_mm3:.4g} mm^3")
        if times is not None and times[i] is not None:
            line += f", {times[i]:.1f} s"
        lines.append(line)
    return lines
