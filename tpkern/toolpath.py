"""From a surface cloud to a steady-X tool path: the whole chain of the method."""
from __future__ import annotations

import time
from typing import Optional, Union

import numpy as np

from .errors import CloudGeometryError, ToolpathParameterError
from .cubic import cubic_weights, fitted_heights
from .highorder import global_contact_heights
from .interpolation import (INTERPOLATIONS, check_r_out, covered_radius, linear_weights,
                            sector_count)
from .neighbours import build_cell_index, check_k, typical_spacing
from .checks import check_cut
from .normals import QUADRATIC_NEIGHBOURS, estimate_normals, quadratic_fit_normals
from .scan import triangulation_normals
from .progress import ProgressCallback
from .smoothing import smooth_heights
from .spiral import spiral_points, with_r_out
from .tool_center import tool_center_cloud
from .types import Cloud, Spiral, Tool, ToolPath

NORMAL_METHODS = ("plane-fit", "quadratic-fit", "scan-triangulation")
DEFAULT_NEIGHBOURS = {"plane-fit": 5, "quadratic-fit": QUADRATIC_NEIGHBOURS,
                      "scan-triangulation": 5}
AXIS_ZONE_SPACINGS = 12.0    # high-order: margin of the axis zone's contact solve, spacings
AXIS_TOLERANCE_MM = 1e-8     # ... sized so the cubic fit outside it errs by < ~0.01 nm
AXIS_FIT_POINTS = 12         # points of the quadratic that gives the slope on the axis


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
                      spiral: Spiral = Spiral(), interp: str = "high-order",
                      neighbors: Optional[int] = None, normals: Optional[str] = None,
                      check: bool = False,
                      clearance_angle: Optional[float] = None,
                      smooth_radius: Optional[float] = None,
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
    interp : {"linear", "cubic", "high-order"}
        "linear": the tool-center cloud interpolated on its Delaunay triangulation (the seed's
        method). "cubic": a local cubic least-squares fit of the tool-center cloud at every
        spiral point (:mod:`tpkern.cubic`), accurate up to the cloud's edge. "high-order":
        quadratic-fit normals, every tool center offset in its own rake plane, the cubic fit,
        and, for a rake angle, an exact contact solve on local surface fits near the spindle
        axis (:mod:`tpkern.highorder`); sub-0.01 nm on smooth surfaces at 1E6 points. The
        default: it is the most accurate on every case measured, at ~4x linear's time.
    neighbors : int, optional
        k_n for the normals, 3...32 (default 5 for plane fits, 9 for quadratic fits).
    normals : {"plane-fit", "quadratic-fit", "scan-triangulation"}, optional
        How normals are estimated: a plane fitted to the k_n nearest points (the seed's, the
        default for linear), the gradient of a quadratic fitted to them (the default for cubic
        and high-order: O(h^2) accurate up to the edge, where a plane fit's one-sided normals
        are off by O(h) and cost a cubic path r_T d^2 / 2), or, for a spiral probe scan in scan
        order, the angle-weighted face normals of the scan's own triangulation
        (:mod:`tpkern.scan`).
    check : bool
        Look for gouging (concave radius of curvature below the nose radius) and, with
        ``clearance_angle`` (degrees), for slopes beyond the tool's clearance; the findings go
        to ``stats["check"]`` (:mod:`tpkern.checks`).
    clearance_angle : float, optional
        The tool's clearance angle, degrees (implies ``check``).
    smooth_radius : float, optional
        Smooth measured height noise first: each height becomes a local quadratic regression
        over this radius, mm (:mod:`tpkern.smoothing`, which states its bias).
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
    >>> float(abs(path.Z).max()) < 1e-12, round(float(path.z[0]), 12)
    (True, 0.5)
    """
    normals, neighbors = resolve_methods(interp, normals, neighbors)
    raw = cloud.points if isinstance(cloud, Cloud) else cloud
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    points, dropped = clean_points(raw)
    check_k(neighbors, points.shape[0])
    if smooth_radius:
        t = time.perf_counter()
        points = smooth_heights(points, smooth_radius)
        timings["smoothing"] = time.perf_counter() - t

    t = time.perf_counter()
    if normals == "scan-triangulation":
        if dropped:
            raise CloudGeometryError("scan-triangulation normals need the scan complete and in "
                                     f"order; {dropped} point(s) are NaN")
        normal = triangulation_normals(points)
    elif normals == "quadratic-fit":
        normal = quadratic_fit_normals(points, neighbors)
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
    surface = points  # the contact solves work on the surface itself
    if interp == "high-order":
        centers, own_plane = tool_center_cloud(points, normal, tool, center_rake_plane=True,
                                               with_own_plane=True)
        if not own_plane.all():  # the rake angle's hole: centers that are none
            points, centers = points[own_plane], centers[own_plane]
    else:
        centers = tool_center_cloud(points, normal, tool)
    timings["tool_center"] = time.perf_counter() - t

    t = time.perf_counter()
    covered = covered_radius(centers, surface.shape[0])
    check_r_out(spiral.r_out, covered, sector_count(surface.shape[0]))
    spiral = with_r_out(spiral, covered)
    c, xy = spiral_points(spiral)
    timings["spiral"] = time.perf_counter() - t

    t = time.perf_counter()
    if interp == "linear":
        weights = linear_weights(centers, xy, progress=progress)
        non_delaunay = int((weights.status != 0).sum())
    else:
        weights = cubic_weights(centers, xy, covered=covered)
        non_delaunay = 0
    if interp == "linear":
        z = weights.apply(centers[:, 2])
        contact = weights.apply(points)  # the seed's: the same triangle on the surface points
    else:
        z, contact = fitted_heights(weights, centers, points, xy, tool)
    axis_zone, zone_radius = 0, 0.0
    if interp == "high-order":
        index = build_cell_index(surface)
        spacing = typical_spacing(surface)

        def solve(query):
            return global_contact_heights(surface, normal, query, tool, index=index,
                                          spacing=spacing)

        rho = np.hypot(xy[:, 0], xy[:, 1])
        solved = SolvedRows(solve, xy)
        zone_radius, _ = grown_zone(rho, z, solved.heights,
                                    axis_zone_radius(surface, centers, tool, points),
                                    spacing, spiral.r_out)
        near = np.flatnonzero(rho < zone_radius)
        if near.size:
            z[near], contact[near] = solved(near)
        axis_zone = int(near.size)
    timings["interpolation"] = time.perf_counter() - t

    phi = (c - spiral.start_angle) * spiral.direction
    x_machine = spiral.r_out - spiral.feed * phi / 360.0
    stats = {
        "points_read": int(raw.shape[0]),
        "points_dropped": dropped,
        "points_used": int(surface.shape[0]),
        "neighbors": neighbors,
        "normals": normals,
        "interp": interp,
        "smooth_radius": smooth_radius,
        "covered_radius": covered,
        "spiral_points": int(c.shape[0]),
        "non_delaunay_points": non_delaunay,
        "axis_contact_points": axis_zone,
        "axis_zone_radius": zone_radius,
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


def resolve_methods(interp: str, normals: Optional[str], neighbors: Optional[int],
                    available: tuple = NORMAL_METHODS) -> tuple[str, int]:
    """Check the interpolation and normal method and fill in the defaults: plane fits for
    linear, quadratic fits for the others, and their k_n."""
    if interp not in INTERPOLATIONS:
        raise ToolpathParameterError(
            f"interpolation {interp!r} is not available; choose one of {INTERPOLATIONS}")
    normals = normals or ("plane-fit" if interp == "linear" else "quadratic-fit")
    if normals not in available:
        raise ToolpathParameterError(
            f"normal method {normals!r} is not available here; choose one of {available}")
    return normals, neighbors or DEFAULT_NEIGHBOURS[normals]


ZONE_TOLERANCE_NM = 0.02   # the cubic fit may differ from the exact solve by this much
ZONE_NOISE_FACTOR = 5.0    # ... or by this many times the two estimates' noise
ZONE_STRIDE = 3            # ring checks solve every 3rd spiral point of the ring
ZONE_CLEAN_RINGS = 2       # ... and stop after this many clean rings in a row


class SolvedRows:
    """Exact contact solves of spiral points by row, each point solved once: the zone's ring
    checks solve some of the points the zone then holds (a point's solve does not depend on
    the others solved with it)."""

    def __init__(self, solve, xy: np.ndarray):
        self.solve, self.xy = solve, xy
        self.z = np.full(len(xy), np.nan)
        self.contact = np.full((len(xy), 3), np.nan)
        self.done = np.zeros(len(xy), dtype=bool)

    def __call__(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        todo = rows[~self.done[rows]]
        if todo.size:
            self.z[todo], self.contact[todo] = self.solve(self.xy[todo])
            self.done[todo] = True
        return self.z[rows], self.contact[rows]

    def heights(self, rows: np.ndarray) -> np.ndarray:
        return self(rows)[0]


def grown_zone(rho: np.ndarray, z_fit: np.ndarray, solve, start: float, spacing: float,
               outer: float) -> tuple[float, float]:
    """Radius about the axis inside which the exact contact solve replaces the cubic fit.

    ``start`` is the radius its known causes give (:func:`axis_zone_radius`; 0: none, no
    zone); ``rho`` and ``z_fit`` are the spiral points' radii (in path order, the path ending
    at the axis) and cubic-fit heights, ``solve(rows)`` the exact global contact heights of
    those spiral points. The zone grows ring by ring while the cubic fit differs from the
    exact solve on the ring's points (every ZONE_STRIDE-th) by more than ZONE_TOLERANCE_NM
    or ZONE_NOISE_FACTOR times the two estimates' point-to-point noise there (a measured
    cloud's noise makes the two fits differ by that much, and must not inflate the zone); it stops
    after ZONE_CLEAN_RINGS clean rings in a row. Measured on the cloud, this catches what a
    formula of the causes misses: the hole a rake angle leaves, folds of the tool-center
    cloud, the band where its height field is singular near the axis. ``outer`` is the
    spiral's r_out (the rings stop at half of it). Returns the zone's radius and the radius
    up to which it read spiral points (a tiled run reads that far around the axis).
    """
    if start <= 0.0:
        return 0.0, 0.0
    from .trajectory import path_noise_nm

    radius, clean, settled = start, 0, start
    while clean < ZONE_CLEAN_RINGS and radius < 0.5 * outer:
        width = max(0.25 * radius, 16.0 * spacing)
        members = np.flatnonzero((rho >= radius) & (rho < radius + width))
        ring = members[::ZONE_STRIDE]
        bad = np.zeros(0, dtype=bool)
        if ring.size:
            exact = solve(ring)
            # the two estimates' own noise (the fit's along the path, the solve's along the
            # ring's points): their difference spreads by the root sum of squares
            noise = np.hypot(path_noise_nm(z_fit[members]), path_noise_nm(exact)) * 1e-6
            threshold = max(ZONE_TOLERANCE_NM * 1e-6, ZONE_NOISE_FACTOR * noise)
            bad = np.abs(exact - z_fit[ring]) > threshold
        if bad.any():
            clean = 0
            radius = float(rho[ring[bad]].max()) + width
        else:
            if clean == 0:
                settled = radius
            clean += 1
            radius += width
    return (settled if clean else radius), radius


def axis_zone_radius(points: np.ndarray, centers: np.ndarray, tool: Tool,
                     center_points: Optional[np.ndarray] = None) -> float:
    """Radius about the spindle axis where the tool-center cloud cannot be interpolated.

    Three things spoil it there. A surface sloped at the axis (slope sine s) folds the cloud
    (tool centers carried across the axis overlap the others) and makes the tool-center
    surface singular on the axis: its height has a term r_T s^2 cos^2(theta) / 2, which a
    cubic fit of spacing h follows to about A (h / rho)^4 with A = r_T s^2 / 2, so the zone
    reaches rho = h (A / AXIS_TOLERANCE_MM)^(1/4). A rake angle moves every tool center about
    r_T sin(beta) off the axis (a hole). Zero when none applies; else the largest of the three
    plus ``AXIS_ZONE_SPACINGS`` point spacings.
    """
    sources = points if center_points is None else center_points  # each center's point
    return axis_zone_from(folded_reach(sources, centers), axis_slope2(points),
                          typical_spacing(points), tool)


def folded_reach(points: np.ndarray, centers: np.ndarray) -> float:
    """How far from the axis tool centers carried across it reach (0 when none is)."""
    crossed = np.einsum("ij,ij->i", centers[:, :2], points[:, :2]) < 0
    return float(np.hypot(*centers[crossed, :2].T).max()) if crossed.any() else 0.0


def axis_slope2(points: np.ndarray) -> float:
    """Squared slope of the surface on the axis: the gradient at (0, 0) of a quadratic fitted
    to the AXIS_FIT_POINTS nearest points (their mean normal would take a curved surface's
    slope around the axis for a tilt, and open a needless zone)."""
    nearest = np.argsort(np.hypot(points[:, 0], points[:, 1]), kind="stable")[:AXIS_FIT_POINTS]
    x, y, z = points[nearest].T
    scale = float(np.hypot(x, y).max()) or 1.0
    u, v = x / scale, y / scale
    design = np.column_stack([np.ones_like(u), u, v, u * u, u * v, v * v])
    coef = np.linalg.lstsq(design, z - z.mean(), rcond=None)[0]
    slope = coef[1:3] / scale
    return float(slope @ slope)


def axis_zone_from(fold: float, slope2: float, spacing: float, tool: Tool) -> float:
    """The axis zone's radius from its three causes (see :func:`axis_zone_radius`)."""
    hole = tool.radius * abs(np.sin(np.radians(tool.rake_angle)))
    singular = spacing * (0.5 * tool.radius * slope2 / AXIS_TOLERANCE_MM) ** 0.25
    if max(fold, hole) == 0.0 and slope2 < 1e-12:
        return 0.0
    return max(fold, hole, singular) + AXIS_ZONE_SPACINGS * spacing
