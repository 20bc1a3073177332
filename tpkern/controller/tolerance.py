"""Steps to a tolerance: the angle step, arc limit and decimals that keep the executed cut
within a budget.

The executed error of a program (tpkern.controller.trajectory) falls with the step h as h^p:
p = 2 for straight lines (G01) and the raw B-spline, p = 4 for the pre-compensated B-spline and C^2
PVT. From the error of each segment of a first path, the step every segment needs is
h_i (target / e_i)^(1/p); the angle step and the arc-length cap are chosen to give every
segment at most its step with the fewest points, the path is computed again, and its
executed error is evaluated densely (to the written decimals) until it fits. The user's
angle step and arc cap are upper bounds: a step is refined, never coarsened, so the path
between points stays as well sampled as asked.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable, Optional

import numpy as np

from ..errors import ToolpathParameterError
from ..types import Spiral, ToolPath
from .trajectory import error_kind, error_order, executed_errors, programmed_axes, segment_errors

TARGET_FRACTION = 0.7      # aim the model's error at this fraction of the budget
ROUNDING_FRACTION = 0.1    # half a unit of the last decimal stays below this fraction of it
MAX_ROUNDS = 5
MAX_PROGRAM_LINES = 10_000_000
SPLINE_DIALECTS = "power-pmac (pre-compensated spline) or power-pmac-pvt"


@dataclasses.dataclass
class ToleranceResult:
    path: ToolPath
    decimals: int
    predicted: dict          # e_max, e_mean (nm) of the executed cut, as written
    rounds: int


def decimals_for(tolerance_nm: float, at_least: int = 3) -> int:
    """Fewest decimals (of mm) whose half unit is below ROUNDING_FRACTION of the budget."""
    quantum_mm = 2.0 * ROUNDING_FRACTION * tolerance_nm * 1e-6
    needed = math.ceil(-math.log10(quantum_mm) - 1e-12)
    if needed > 9:
        raise ToolpathParameterError(
            f"a {tolerance_nm:g} nm budget needs more than 9 decimals; the finest is "
            f"{0.5e-3 / ROUNDING_FRACTION / 2:.3g} nm")
    return max(at_least, needed)


def estimated_points(path: ToolPath, angle_step: float, max_arc: Optional[float]) -> float:
    """Points of the spiral of ``path`` at another angle step and arc cap (from its segments)."""
    dtheta = np.abs(np.diff(path.c))
    rho = 0.5 * (path.X[1:] + path.X[:-1])
    step = np.full_like(rho, angle_step)
    if max_arc is not None:
        step = np.minimum(step, np.degrees(max_arc / np.maximum(rho, 1e-300)))
    return float(np.sum(dtheta / step)) + 1.0


def steps_for(path: ToolPath, errors_nm: np.ndarray, target_nm: float, order: int,
              angle_step: float, max_arc: Optional[float]) -> tuple[float, Optional[float]]:
    """Angle step and arc cap that give every segment the step it needs, fewest points."""
    dtheta = np.abs(np.diff(path.c))
    rho = np.maximum(0.5 * (path.X[1:] + path.X[:-1]), 1e-300)
    with np.errstate(divide="ignore"):
        need = dtheta * (target_nm / errors_nm) ** (1.0 / order)  # degrees, inf where e = 0
    need = np.minimum(need, angle_step)
    arcs = np.radians(need) * rho
    candidates = [max_arc] + sorted({float(np.quantile(arcs, q))
                                     for q in (0.0, 1e-4, 1e-3, 0.01, 0.05, 0.2, 0.5)})
    best = None
    for cap in candidates:
        if cap is not None and max_arc is not None:
            cap = min(cap, max_arc)
        capped = np.full_like(need, np.inf) if cap is None else np.degrees(cap / rho)
        short = capped > need * (1 + 1e-12)  # segments the cap leaves too long
        step = float(min(angle_step, need[short].min())) if short.any() else angle_step
        count = estimated_points(path, step, cap)
        if best is None or count < best[0]:
            best = (count, step, cap)
    assert best is not None  # the loop ran at least once
    return best[1], best[2]


def fit_to_tolerance(generate: Callable[[Spiral], ToolPath], spiral: Spiral, trajectory: str,
                     precompensation: str, tolerance_nm: float, decimals: int,
                     dialect_name: str = "") -> ToleranceResult:
    """The path, from ``generate(spiral)``, whose program executes within ``tolerance_nm``.

    ``trajectory``/``precompensation`` are the dialect's model and option; ``decimals`` is the
    least the user asked for (more are taken when the budget needs them).
    """
    if not tolerance_nm > 0:
        raise ToolpathParameterError(f"tolerance must be > 0 nm, got {tolerance_nm}")
    decimals = decimals_for(tolerance_nm, decimals)
    order = error_order(trajectory, precompensation)
    target = TARGET_FRACTION * tolerance_nm
    angle_step, max_arc = spiral.angle_step, spiral.max_arc_length
    path = generate(spiral)
    for rounds in range(1, MAX_ROUNDS + 1):
        program = programmed_axes(path, trajectory, 1.0, precompensation)
        errors = segment_errors(path, program, decimals=decimals)
        worst = float(errors.max()) if errors.size else 0.0
        if worst <= tolerance_nm:
            mean = executed_errors(path, program, decimals=decimals)["e_mean"]
            return ToleranceResult(path, decimals, {"e_max": worst, "e_mean": mean}, rounds)
        if rounds == MAX_ROUNDS:
            break
        angle_step, max_arc = steps_for(path, errors, target, order, angle_step, max_arc)
        count = estimated_points(path, angle_step, max_arc)
        if count > MAX_PROGRAM_LINES:
            raise ToolpathParameterError(
                f"{dialect_name or trajectory}: a {tolerance_nm:g} nm executed budget needs "
                f"~{count:.3g} program lines (angle step {angle_step:.3g} deg"
                f"{f', arc {max_arc * 1e3:.3g} um' if max_arc else ''}), beyond "
                f"{MAX_PROGRAM_LINES:.0e}: " + WHY[error_kind(trajectory, precompensation)])
        spiral = dataclasses.replace(spiral, angle_step=angle_step, max_arc_length=max_arc)
        path = generate(spiral)
        target *= 0.8  # a round that missed aims lower next time
    raise ToolpathParameterError(
        f"{dialect_name or trajectory}: the executed error stays {worst:.3g} nm > "
        f"{tolerance_nm:g} nm after {MAX_ROUNDS} refinements (angle step {angle_step:.3g} deg); "
        "is the surface smooth at the path's spacing?")


WHY = {"linear": "straight-line moves err by the chord of the path (h^2); "
                 f"{SPLINE_DIALECTS} reach it with far fewer points",
       "bspline-none": "a B-spline through the raw points cuts inside them by ~1/6 of their "
                       "second difference (h^2); exact pre-compensation removes that",
       "other": "the surface varies faster than the path's points can follow; check the "
                "cloud for noise (smooth_radius) or steps"}
