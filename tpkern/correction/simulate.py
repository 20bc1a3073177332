"""Predict what a tool path cuts before spending a day on the machine."""
from __future__ import annotations

from typing import Any

import numpy as np

from ..method.cutting import simulate_cut
from ..types import ToolPath

__all__ = ["simulate_cut", "executed_toolpath", "ideal_toolpath", "executed_deviation",
           "scallop_height", "simulate_file"]


EXECUTED_SUBSAMPLES = 8  # executed positions per program segment fed to the cut


def executed_toolpath(path: ToolPath, program, subsamples: int = EXECUTED_SUBSAMPLES) -> ToolPath:
    """The tool path as the controller moves it: the executed X, Z, C of ``program``
    (tpkern.controller.trajectory) over the cut, ``subsamples`` per segment. Straight lines between
    these samples differ from the executed cubics by < (1 / subsamples)^2 of the path's own
    chord error."""
    from ..controller.trajectory import cut_knots, executed

    knots = cut_knots(program, subsamples)
    X, Z, C = (executed(program, knots, axis) for axis in ("X", "Z", "C"))
    theta = -np.radians(C)
    x, y, z = X * np.cos(theta), X * np.sin(theta), Z + path.tool.radius
    nan = np.full_like(X, np.nan)
    return ToolPath(c=C, x=x, y=y, z=z, X=X, Z=Z, cx=nan, cy=nan, cz=nan, tool=path.tool,
                    spiral=path.spiral)


def ideal_toolpath(path: ToolPath, subsamples: int = EXECUTED_SUBSAMPLES) -> ToolPath:
    """The path itself between its points, ``subsamples`` per segment: X and C along the
    spiral (X is affine in C), Z the degree-7 polynomial through the 8 path points around
    (tpkern.controller.trajectory.path_between_points): the motion the points promise."""
    from ..controller.trajectory import path_between_points

    f = np.arange(subsamples) / subsamples
    C = np.concatenate([(path.c[:-1, None] + f * np.diff(path.c)[:, None]).ravel(), path.c[-1:]])
    X = np.concatenate([(path.X[:-1, None] + f * np.diff(path.X)[:, None]).ravel(), path.X[-1:]])
    Z = path_between_points(path.c, path.Z, C)
    theta = -np.radians(C)
    nan = np.full_like(X, np.nan)
    return ToolPath(c=C, x=X * np.cos(theta), y=X * np.sin(theta), z=Z + path.tool.radius, X=X,
                    Z=Z, cx=nan, cy=nan, cz=nan, tool=path.tool, spiral=path.spiral)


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


def simulate_file(toolpath, *, nominal=None, spacing: float = 0.05, dialect=None,
                  precompensate=None, decimals=None, tool_radius=None, rake_angle=None,
                  picture=None, tool_edge=None, with_map: bool = False):
    """Cut a tool-path file in simulation on a grid of ``spacing`` mm; the report (nm)
    (``with_map``: and the grid's XY and the cut minus the nominal, mm, or None).

    With a dialect (given, or recorded in a .zarr tool path by an export) the tool moves as
    that controller moves it: ``form_error`` is then the executed cut, ``form_error_points``
    the cut of the path itself between its points, ``executed_minus_points`` what the
    controller adds. With a ``nominal`` cloud both are compared with it, outside 0.5 mm of
    the axis; ``picture``: a PNG of the cut minus the nominal. ``tool_edge``: a measured
    edge's file (:func:`tpkern.tool.edge.read_edge`, its radius the path's) cuts instead of the
    nominal circle.
    """
    from pathlib import Path

    from ..io.files import open_cloud, read_toolpath
    from ..io.store import recorded_program
    from ..surfaces.sampling import cartesian_disc
    from .form_error import AXIS_EXCLUSION_MM, measured_at, pv_rms

    toolpath = Path(toolpath)
    path = read_toolpath(toolpath, tool_radius, rake_angle)
    edge = None
    if tool_edge is not None:
        from ..tool.edge import read_edge

        edge = read_edge(tool_edge, radius=path.tool.radius)
    record = (recorded_program(toolpath) if toolpath.suffix.lower() == ".zarr" else None) or {}
    name = dialect or record.get("dialect")
    xy, _ = cartesian_disc(0.98 * float(np.max(path.X)), spacing=spacing)
    # without a dialect: straight lines through the points; with one, the path itself
    # between its points is the reference the executed cut is held to
    cut = simulate_cut(path if name is None else ideal_toolpath(path), xy, edge)
    report: dict[str, Any] = {"points": len(xy),
              "scallop_flat_nm": scallop_height(path.spiral.feed, path.tool.radius) * 1e6}
    outside_axis = np.hypot(*xy.T) >= AXIS_EXCLUSION_MM
    reference = measured_at(open_cloud(nominal).points, xy) if nominal else None
    if edge is not None:
        report["tool_edge"] = {"file": str(tool_edge), "radius_mm": edge.radius}
    if reference is not None:
        report["form_error" if name is None else "form_error_points"] = pv_rms(
            cut - reference, outside_axis)
    shown = cut
    if name is not None:
        shown = _executed_cut(path, name, record.get("options", {}), precompensate, decimals,
                              xy, cut, outside_axis, report, given=dialect is not None,
                              edge=edge)
        if reference is not None:
            report["form_error"] = pv_rms(shown - reference, outside_axis)
    if picture and reference is not None:
        from ..plots import plot_form_error

        plot_form_error(xy, shown - reference, picture, title="Simulated cut - nominal"
                        + (f" ({name})" if name else ""))
    if with_map:
        return report, xy, (None if reference is None else shown - reference)
    return report


def _executed_cut(path, name, recorded, precompensate, decimals, xy, cut, outside_axis,
                  report, given: bool, edge=None) -> np.ndarray:
    """The cut of ``name``'s executed motion; its facts and what it adds go to ``report``."""
    from ..controller.trajectory import rounded
    from ..io.nc import program_for
    from ..plugin.dialects import NCOptions
    from ..plugin.registry import get_registry
    from .form_error import pv_rms

    writer = get_registry().dialect(name)
    options = NCOptions(decimals=decimals if decimals is not None else recorded.get("decimals", 6),
                        spindle_rpm=recorded.get("spindle_rpm", 20.0),
                        precompensate=precompensate or recorded.get("precompensate", "exact"))
    program = rounded(program_for(path, writer, options), options.decimals)
    executed_cut = simulate_cut(executed_toolpath(path, program), xy, edge)
    report["dialect"] = {"name": name, "trajectory": writer.trajectory,
                         "precompensate": program.precompensate, "decimals": options.decimals,
                         "from": "given" if given else "recorded by export"}
    added = (executed_cut - cut)[outside_axis & np.isfinite(cut)]
    report["executed_minus_points"] = {**pv_rms(executed_cut - cut, outside_axis),
                                       "max_abs_nm": float(np.abs(added).max() * 1e6)}
    return executed_cut
