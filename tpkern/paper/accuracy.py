"""Accuracy figures as the seed paper reports them, and the exact paths of its test surfaces."""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..surfaces.analytic import CosineSurface, TiltedPlane, inverse_offset
from ..surfaces.sampling import cartesian_disc

NM_PER_MM = 1e6


def path_errors(z: np.ndarray, z_exact: np.ndarray,
                mask: Optional[np.ndarray] = None) -> dict[str, float]:
    """e_max, e_mean and sigma of |z - z_exact| in nm (inputs in mm), over ``mask``."""
    e = np.abs(np.asarray(z) - np.asarray(z_exact)) * NM_PER_MM
    if mask is not None:
        e = e[mask]
    return {"e_max": float(e.max()), "e_mean": float(e.mean()), "sigma": float(e.std()),
            "points": int(e.size)}


def z0_tool_center_height(x, y, alpha: float, tool_radius: float) -> np.ndarray:
    """Exact tool-center height over the tilted plane z0 (seed Eq. 13), rake angle 0."""
    a = math.tan(math.radians(alpha))
    r2 = np.asarray(x) ** 2 + np.asarray(y) ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        radial = np.where(r2 > 0, np.asarray(x) ** 2 / r2, 1.0)  # axis: theta = 0
    return a * np.asarray(x) + tool_radius * np.sqrt(1.0 + a * a * radial)


def z0_cloud(alpha: float, n_points: float, radius: float = 12.0) -> np.ndarray:
    """The seed's Test A cloud: a Cartesian disc grid on the tilted plane z0."""
    xy, _ = cartesian_disc(radius, n_points=n_points)
    return TiltedPlane(alpha).sample(xy)


def z1_cloud(b: float, n_points: float, tool_radius: float = 1.0,
             radius: float = 12.0) -> np.ndarray:
    """The seed's Test B cloud: z1 is the tool-center surface on a Cartesian disc grid, and
    the surface to cut is its exact inverse offset w = v - r_T n_tilde(v) (rake angle 0)."""
    xy, _ = cartesian_disc(radius, n_points=n_points)
    return inverse_offset(CosineSurface(b), xy, tool_radius)


