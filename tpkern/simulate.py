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


EXECUTED_SUBSAMPLES = 8  # executed positions per program segment fed to the cut


def executed_toolpath(path: ToolPath, program, subsamples: int = EXECUTED_SUBSAMPLES) -> ToolPath:
    """The tool path as the controller moves it: the executed X, Z, C of ``program``
    (tpkern.trajectory) over the cut, ``subsamples`` per segment. Straight lines between
    these samples differ from the executed cubics by < (1 / subsamples)^2 of the path's own
    chord error."""
    from .trajectory import cut_knots, executed

    knots = cut_knots(program, subsamples)
    X, Z, C = (executed(program, knots, axis) for axis in ("X", "Z", "C"))
    theta = -np.radians(C)
    x, y, z = X * np.cos(theta), X * np.sin(theta), Z + path.tool.radius
    nan = np.full_like(X, np.nan)
    return ToolPath(c=C, x=x, y=y, z=z, X=X, Z=Z, cx=nan, cy=nan, cz=nan, tool=path.tool,
                    spiral=path.spiral, stats={"executed_from": program.trajectory})


def ideal_toolpath(path: ToolPath, subsamples: int = EXECUTED_SUBSAMPLES) -> ToolPath:
    """The path itself between its points, ``subsamples`` per segment: X and C along the
    spiral (X is affine in C), Z the degree-7 polynomial through the 8 path points around
    (tpkern.trajectory.path_between_points): the motion the points promise."""
    from .trajectory import path_between_points

    f = np.arange(subsamples) / subsamples
    C = np.concatenate([(path.c[:-1, None] + f * np.diff(path.c)[:, None]).ravel(), path.c[-1:]])
    X = np.concatenate([(path.X[:-1, None] + f * np.diff(path.X)[:, None]).ravel(), path.X[-1:]])
    Z = path_between_points(path.c, path.Z, C)
    theta = -np.radians(C)
    nan = np.full_like(X, np.nan)
    return ToolPath(c=C, x=X * np.cos(theta), y=X * np.sin(theta), z=Z + path.tool.radius, X=X,
                    Z=Z, cx=nan, cy=nan, cz=nan, tool=path.tool, spiral=path.spiral,
                    stats={"executed_from": "path"})


def executed_deviation(path: ToolPath, program, xy: np.ndarray) -> np.ndarray:
    """What the controller's motion adds to the cut surface at ``xy``, mm: the surface the
    executed motion cuts minus the one the path itself (between its points) would cut."""
    with np.errstate(invalid="ignore"):  # inf - inf beyond the path: NaN, no cut there
        return (simulate_cut(executed_toolpath(path, program), xy)
                - simulate_cut(ideal_toolpath(path), xy))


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
