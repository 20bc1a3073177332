"""Predict what a tool path cuts before spending a day on the machine."""
from __future__ import annotations

import numpy as np

from . import runtime
from .errors import ToolpathParameterError
from .kernels import cutting
from .types import ToolPath


def simulate_cut(path: ToolPath, xy: np.ndarray) -> np.ndarray:
    """Height of the surface ``path`` cuts at the positions ``xy`` (M, 2), mm.

    The lower envelope of the round nose over every pass of the path (rake angle 0), feed
    marks included; +inf where the nose never reaches (beyond the path).
    """
    if path.tool.rake_angle != 0:
        raise ToolpathParameterError("the cutting simulation models rake angle 0 only")
    runtime.ensure_initialized()
    c = np.asarray(path.c, float)
    order = slice(None) if c[-1] >= c[0] else slice(None, None, -1)  # C must grow
    if np.any(np.diff(c[order]) <= 0):
        raise ToolpathParameterError("the path's C must be strictly monotonic")
    z = np.empty(len(xy))
    cutting.cut_heights(np.ascontiguousarray(xy, dtype=np.float64),
                        np.ascontiguousarray(c[order]), np.ascontiguousarray(path.X[order]),
                        np.ascontiguousarray(path.z[order]), float(path.tool.radius), z)
    return z


def scallop_height(feed: float, tool_radius: float, surface_radius: float = np.inf,
                   slope_deg: float = 0.0) -> float:
    """Theoretical feed-mark height, mm.

    On a flat: r - sqrt(r^2 - f^2 / 4) (~ f^2 / (8 r)). On a surface of radius R in the radial
    section (R > 0 concave) and slope s, the marks are f / cos(s) apart along the surface and
    the nose meets a curved face: h ~ (f / cos s)^2 / 8 * (1 / r + 1 / R).
    """
    if np.isinf(surface_radius) and slope_deg == 0.0:
        return tool_radius - np.sqrt(tool_radius ** 2 - feed ** 2 / 4.0)
    spacing = feed / np.cos(np.radians(slope_deg))
    return spacing ** 2 / 8.0 * (1.0 / tool_radius + 1.0 / surface_radius)
