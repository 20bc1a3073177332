"""From a surface cloud to a steady-X tool path: the whole chain of the method."""
from __future__ import annotations

import time
from typing import Optional, Union

import numpy as np

from .errors import CloudGeometryError, ToolpathParameterError
from .highorder import high_order_heights
from .interpolation import INTERPOLATIONS, covered_radius, linear_weights
from .neighbours import build_cell_index, check_k
from .checks import check_cut
from .normals import estimate_normals
from .scan import triangulation_normals
from .progress import ProgressCallback
from .spiral import spiral_points, with_r_out
from .tool_center import tool_center_cloud
from .types import Cloud, Spiral, Tool, ToolPath

NORMAL_METHODS = ("plane-fit", "scan-triangulation")


def clean_points(points: np.ndarray) -> tuple[np.ndarray, int]:
    """Drop rows with NaN or inf (measurement dropouts); return the rest and how many went."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise CloudGeometryError(f"points must have shape (N, 3), got {points.shape}")
    finite = np.isfinite(points).all(axis=1)
    dropped = int(points.shape[0] - finite.sum())
    kept = points if dropped == 0 else points[finite]
    return np.ascontiguousarray(kept), dropped


def generate_toolpath(cloud: Union[Cloud, np.ndarray], tool: Tool = Tool(),
                      spiral: Spiral = Spiral(), interp: str = "linear", neighbors: int = 5,
                      normals: str = "plane-fit", check: bool = False,
                      clearance_angle: Optional[float] = None,
                      progress: Optional[ProgressCallback] = None) -> ToolPath:
    """Compute the steady-X tool path that cuts the surface a cloud samples.

    Steps: drop non-finite points, normals from k_n neighbours, tool-center cloud, spiral,
    interpolation of the tool-center height at every spiral point, contact points through the
    map v_i -> w_i.

    Parameters
    ----------
    cloud : Cloud or ndarray (N, 3)
        Surface points, mm. Rows with NaN or inf are dropped and counted.
    tool : Tool
        Nose radius (mm) and rake angle (degrees).
    spiral : Spiral
        Spiral parameters; ``r_out=None`` takes the largest radius the tool-center cloud
        covers.
    interp : {"linear", "high-order"}
        "linear": the tool-center cloud interpolated on its Delaunay triangulation (the seed's
        method). "high-order": a local degree-4 fit of the surface and an exact contact solve
        at every spiral point (:mod:`tpkern.highorder`; rake angle 0), far more accurate and
        about 40 s per 360,001 points on 2 cores.
    neighbors : int
        k_n for the normals, 3...32.
    normals : {"plane-fit", "scan-triangulation"}
        How normals are estimated: a plane fitted to the k_n nearest points, or, for a spiral
        probe scan in scan order, the angle-weighted face normals of the scan's own
        triangulation (:mod:`tpkern.scan`).
    check : bool
        Look for gouging (concave radius of curvature below the nose radius) and, with
        ``clearance_angle`` (degrees), for slopes beyond the tool's clearance; the findings go
        to ``stats["check"]`` (:mod:`tpkern.checks`).
    clearance_angle : float, optional
        The tool's clearance angle, degrees (implies ``check``).
    progress : callable, optional
        ``progress(step, done, total)``.

    Returns
    -------
    ToolPath
        ``stats`` holds points read and dropped, seconds per step, the resolved r_out.

    Examples
    --------
    >>> import numpy as np, tpkern
    >>> g = np.linspace(-1.2, 1.2, 61)
    >>> x, y = [a.ravel() for a in np.meshgrid(g, g)]
    >>> flat = np.column_stack([x, y, np.zeros_like(x)])
    >>> path = tpkern.generate_toolpath(flat, tool=tpkern.Tool(radius=0.5),
    ...                                 spiral=tpkern.Spiral(r_out=1.0, feed=0.1))
    >>> float(abs(path.Z).max()) < 1e-12, float(path.z[0])
    (True, 0.5)
    """
    if normals not in NORMAL_METHODS:
        raise ToolpathParameterError(
            f"normal method {normals!r} is not available; choose one of {NORMAL_METHODS}")
    if interp not in INTERPOLATIONS:
        raise ToolpathParameterError(
            f"interpolation {interp!r} is not available; choose one of {INTERPOLATIONS}")
    if interp == "high-order" and tool.rake_angle != 0:
        raise ToolpathParameterError("the high-order mode solves the contact for rake angle 0 "
                                     "only so far; use --interp linear")
    raw = cloud.points if isinstance(cloud, Cloud) else cloud
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    points, dropped = clean_points(raw)
    check_k(neighbors, points.shape[0])

    t = time.perf_counter()
    if normals == "scan-triangulation":
        if dropped:
            raise CloudGeometryError("scan-triangulation normals need the scan complete and in "
                                     f"order; {dropped} point(s) are NaN")
        normal = triangulation_normals(points)
    else:
        normal = estimate_normals(points, neighbors, index=build_cell_index(points),
                                  progress=progress)
    timings["normals"] = time.perf_counter() - t

    findings = None
    if check or clearance_angle is not None:
        t = time.perf_counter()
        findings = check_cut(points, normal, tool.radius, clearance_angle)
        timings["checks"] = time.perf_counter() - t

    t = time.perf_counter()
    centers = tool_center_cloud(points, normal, tool)
    timings["tool_center"] = time.perf_counter() - t

    t = time.perf_counter()
    covered = covered_radius(centers)
    spiral = with_r_out(spiral, covered)
    c, xy = spiral_points(spiral)
    timings["spiral"] = time.perf_counter() - t

    t = time.perf_counter()
    weights = linear_weights(centers, xy, progress=progress)
    z = weights.apply(centers[:, 2])
    contact = weights.apply(points)
    if interp == "high-order":
        # the linear contact points seed the local fits and the exact contact solve
        z, contact = high_order_heights(points, xy, tool.radius, contact)
    timings["interpolation"] = time.perf_counter() - t

    phi = (c - spiral.start_angle) * spiral.direction
    x_machine = spiral.r_out - spiral.feed * phi / 360.0
    stats = {
        "points_read": int(raw.shape[0]),
        "points_dropped": dropped,
        "points_used": int(points.shape[0]),
        "neighbors": neighbors,
        "normals": normals,
        "interp": interp,
        "covered_radius": covered,
        "spiral_points": int(c.shape[0]),
        "non_delaunay_points": int((weights.status != 0).sum()),
        "seconds": timings,
        "check": None if findings is None else {
            "gouge_points": int(len(findings.gouge)),
            "min_concave_radius_mm": findings.min_concave_radius,
            "steep_points": int(len(findings.steep)),
            "max_slope_deg": findings.max_slope_deg,
            "messages": findings.messages(tool.radius, clearance_angle)},
        "seconds_total": time.perf_counter() - t0,
    }
    return ToolPath(c=c, x=xy[:, 0].copy(), y=xy[:, 1].copy(), z=z, X=x_machine,
                    Z=z - tool.radius, cx=contact[:, 0].copy(), cy=contact[:, 1].copy(),
                    cz=contact[:, 2].copy(), tool=tool, spiral=spiral, stats=stats)
