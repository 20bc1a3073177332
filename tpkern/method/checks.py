"""Checks a machinist wants before cutting: can the nose follow the surface, can it clear it?

- **Gouging**: in the radial section the tool meets (rake angle 0), a concave stretch whose
  radius of curvature is below the nose radius cannot be cut without the nose cutting into
  it. The section's curvature comes from a local quadratic fit of the 16 nearest points:
  kappa = f_rr / (1 + f_r^2)^(3/2), f_r and f_rr the first and second derivatives along the
  radius; concave where kappa > 0 (the surface curves up, towards the tool).
- **Clearance**: where the surface slope exceeds the tool's clearance angle, the flank rubs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels import quadratic
from .neighbours import build_cell_index, typical_spacing

JET_NEIGHBOURS = 16


@dataclass
class CutCheck:
    """Where the tool cannot cut the surface as asked (positions in mm)."""

    gouge: np.ndarray          # (n, 3) points whose concave radius is below r_T
    min_concave_radius: float  # smallest concave radius of curvature in the radial section, mm
    steep: np.ndarray          # (m, 2) XY of points steeper than the clearance angle
    max_slope_deg: float
    bridged: bool = False      # the path bridges those corners (the envelope): no gouge
    notes: tuple = ()          # what the envelope leaves there (:func:`corner_notes`)

    def messages(self, tool_radius: float, clearance_deg: float | None) -> list[str]:
        lines = []
        if len(self.gouge) and not self.bridged:
            x, y = self.gouge[0, :2]
            lines.append(f"{len(self.gouge):,} point(s) are concave with a radius of curvature "
                         f"below the nose radius {tool_radius} mm (smallest "
                         f"{self.min_concave_radius:.4f} mm), the tool would gouge there; "
                         f"first at x = {x:.4f}, y = {y:.4f} mm")
        if clearance_deg is not None and len(self.steep):
            x, y = self.steep[0]
            lines.append(f"{len(self.steep):,} point(s) are steeper than the clearance angle "
                         f"{clearance_deg} deg (steepest {self.max_slope_deg:.2f} deg); first at "
                         f"x = {x:.4f}, y = {y:.4f} mm")
        return lines

    def as_stats(self, tool_radius: float, clearance_deg: float | None) -> dict:
        """The findings as a run's statistics record them."""
        return {"gouge_points": 0 if self.bridged else int(len(self.gouge)),
                "corner_points": int(len(self.gouge)) if self.bridged else 0,
                "min_concave_radius_mm": self.min_concave_radius,
                "steep_points": int(len(self.steep)), "max_slope_deg": self.max_slope_deg,
                "messages": self.messages(tool_radius, clearance_deg),
                "notes": list(self.notes)}


def check_cut(points: np.ndarray, normals: np.ndarray, tool_radius: float,
              clearance_deg: float | None = None) -> CutCheck:
    """Gouging and clearance of a surface cloud for a tool (rake angle 0)."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    index = build_cell_index(points)
    jet = np.empty((len(points), 6))
    quadratic.quadratic_jets(points, min(JET_NEIGHBOURS, len(points)), *index.kernel_args(), jet)
    rho = np.hypot(points[:, 0], points[:, 1])
    safe = np.where(rho > 0, rho, 1.0)
    ux = np.where(rho > 0, points[:, 0] / safe, 1.0)
    uy = np.where(rho > 0, points[:, 1] / safe, 0.0)
    f_r = jet[:, 0] * ux + jet[:, 1] * uy
    f_rr = jet[:, 2] * ux * ux + 2 * jet[:, 3] * ux * uy + jet[:, 4] * uy * uy
    kappa = f_rr / (1.0 + f_r ** 2) ** 1.5
    gouge = kappa > 1.0 / tool_radius
    concave = kappa > 0
    min_radius = float(1.0 / kappa[concave].max()) if concave.any() else float("inf")
    slope = np.degrees(np.arccos(np.clip(normals[:, 2], -1, 1)))
    steep = slope > clearance_deg if clearance_deg is not None else np.zeros(len(points), bool)
    return CutCheck(points[gouge], min_radius, points[steep, :2], float(slope.max()))


def corner_notes(path, check: CutCheck, points: np.ndarray) -> list[str]:
    """Where the path bridges concave corners the nose cannot reach (the envelope, over
    kinks and steps), what it leaves: the simulated cut (rake 0) over those points less their
    height, the highest and where, and the width across the highest corner (its cloud points
    within half a spacing of the radial line there, where the cut stays > 1 nm above)."""
    from .cutting import simulate_cut

    corners = check.gouge
    head = (f"{len(corners):,} point(s) are concave with a radius of curvature below the nose "
            f"radius {path.tool.radius} mm (smallest {check.min_concave_radius:.4f} mm): the "
            "nose cannot reach into those corners, and the path bridges them")
    if path.tool.rake_angle != 0:
        return [head + " (the cutting simulation, rake 0 only, does not say what stays)"]
    stays = simulate_cut(path, corners[:, :2]) - corners[:, 2]
    reached = np.isfinite(stays)
    if not reached.any():
        return [head]
    top = int(np.argmax(np.where(reached, stays, -np.inf)))
    x, y = corners[top, :2]
    rho = np.hypot(x, y) or 1.0
    u = np.array([x, y]) / rho
    along = points[:, :2] @ u - rho
    across = np.abs(points[:, :2] @ np.array([-u[1], u[0]]))
    spacing = typical_spacing(points)
    line = points[(across < 0.5 * spacing) & (np.abs(along) < path.tool.radius)]
    left = simulate_cut(path, line[:, :2]) - line[:, 2] > 1e-6
    width = float(np.ptp(line[left, :2] @ u)) if left.sum() > 1 else 0.0
    return [f"{head}; material stays there, up to {stays[top] * 1e6:,.1f} nm high, at "
            f"x = {x:.4f}, y = {y:.4f} mm, over {width * 1e3:.1f} um across "
            "(tpkern simulate draws the cut)"]
