"""The axis zone: where the exact contact solve replaces the interpolation (high-order).

Near the spindle axis the tool-center cloud cannot be interpolated to the method's accuracy:
a rake angle leaves a hole there, a surface sloped at the axis folds the cloud and makes the
tool-center height singular on the axis. The zone's radius starts from those causes
(:func:`axis_zone_from`) and grows ring by ring while the interpolation differs from the exact
solve (:func:`grown_zone`); inside it every spiral point takes the exact solve
(:func:`tpkern.method.contact.global_contact_heights`). The in-memory and the tiled run both call
:func:`solve_axis_zone`.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..controller.trajectory import path_noise_nm
from ..types import Tool
from .contact import global_contact_heights
from .neighbours import build_cell_index, typical_spacing

AXIS_ZONE_SPACINGS = 12.0    # margin of the axis zone's contact solve, spacings
AXIS_TOLERANCE_MM = 1e-8     # ... sized so the cubic fit outside it errs by < ~0.01 nm
AXIS_FIT_POINTS = 12         # points of the quadratic that gives the slope on the axis
SLOPE_SIGMAS = 4.0           # a slope within this many of its standard errors is noise
MAX_FIT_RESIDUAL_MM = 50e-6  # an exact solve whose degree-4 fit leaves more straddles a kink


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
               outer: float, skip: Optional[np.ndarray] = None) -> tuple[float, float]:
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
    spiral's r_out (the rings stop at half of it); ``skip`` (bool, per spiral point) the
    points another solve answers (the envelope's, over a kink), which no ring checks. Returns
    the zone's radius and the radius up to which it read spiral points (a tiled run reads that
    far around the axis).
    """
    if start <= 0.0:
        return 0.0, 0.0
    radius, clean, settled = start, 0, start
    while clean < ZONE_CLEAN_RINGS and radius < 0.5 * outer:
        width = max(0.25 * radius, 16.0 * spacing)
        ringed = (rho >= radius) & (rho < radius + width)
        members = np.flatnonzero(ringed if skip is None else ringed & ~skip)
        ring = members[::ZONE_STRIDE]
        bad = np.zeros(0, dtype=bool)
        if ring.size:
            exact = solve(ring)
            # the two estimates' own noise (the fit's along the path, the solve's along the
            # ring's points): their difference spreads by the root sum of squares
            noise = np.hypot(path_noise_nm(z_fit[members]),
                             path_noise_nm(exact[np.isfinite(exact)])) * 1e-6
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
    r_T sin(beta) off the axis (a hole). Zero when none applies, or when the slope alone
    applies and its singular radius is under one spacing (A below the tolerance: a smoothed
    cloud's slope of a few 1e-6 opened a 0.3 mm zone of exact solves that changed its path by
    0.002 nm); else the largest of the three plus ``AXIS_ZONE_SPACINGS`` point spacings.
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
    slope around the axis for a tilt, and open a needless zone); 0 where it lies within
    SLOPE_SIGMAS standard errors of zero (the fit's residual over its 6 degrees of freedom).
    A measured cloud's height noise gives the fit a slope of its own: taken for real, it
    opened a zone of 0.3-0.6 mm on z1 with 2 nm of noise. A slope s the fit cannot tell from
    noise leaves the interpolation an error below r_T s^2 / 2 (h / rho)^4, less than the
    noise puts into the path by itself."""
    nearest = nearest_to_axis(points, AXIS_FIT_POINTS)
    x, y, z = points[nearest].T
    scale = float(np.hypot(x, y).max()) or 1.0
    u, v = x / scale, y / scale
    design = np.column_stack([np.ones_like(u), u, v, u * u, u * v, v * v])
    coef = np.linalg.lstsq(design, z - z.mean(), rcond=None)[0]
    slope = coef[1:3] / scale
    residual = z - z.mean() - design @ coef
    variance = residual @ residual / max(len(z) - design.shape[1], 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        spread = np.diag(np.linalg.pinv(design.T @ design))[1:3].sum() * variance / scale ** 2
    slope2 = float(slope @ slope)
    return slope2 if slope2 > SLOPE_SIGMAS ** 2 * spread else 0.0


def nearest_to_axis(points: np.ndarray, count: int) -> np.ndarray:
    """The ``count`` points nearest the axis, nearest first, ties by index (a stable sort of
    the radii, without sorting them all: the candidates within the count-th radius)."""
    rho = np.hypot(points[:, 0], points[:, 1])
    if rho.size <= count:
        return np.argsort(rho, kind="stable")
    bound = np.partition(rho, count - 1)[count - 1]
    candidates = np.flatnonzero(rho <= bound)
    return candidates[np.argsort(rho[candidates], kind="stable")][:count]


def axis_zone_from(fold: float, slope2: float, spacing: float, tool: Tool) -> float:
    """The axis zone's radius from its three causes (see :func:`axis_zone_radius`)."""
    hole = tool.radius * abs(np.sin(np.radians(tool.rake_angle)))
    singular = spacing * (0.5 * tool.radius * slope2 / AXIS_TOLERANCE_MM) ** 0.25
    if max(fold, hole) == 0.0 and singular < spacing:
        return 0.0  # a slope whose error reaches the tolerance only inside the first spacing
    return max(fold, hole, singular) + AXIS_ZONE_SPACINGS * spacing


@dataclass(frozen=True)
class AxisZone:
    """The spiral points the exact solve took: their rows, values (z, cx, cy, cz), the zone's
    radius, and the radius up to which its ring checks read spiral points."""

    rows: np.ndarray
    values: np.ndarray
    radius: float
    reach: float


def solve_axis_zone(surface: np.ndarray, normals: np.ndarray, xy: np.ndarray,
                    z_fit: np.ndarray, tool: Tool, start: float, spacing: float, outer: float,
                    *, index=None, lock=None, skip: Optional[np.ndarray] = None) -> AxisZone:
    """Grow the zone from ``start`` (mm) over the spiral points ``xy`` (path order, their
    interpolated heights ``z_fit``) and solve the points inside it exactly on ``surface``
    with its ``normals``. ``lock`` guards the kernel calls (a tiled run's threads); ``skip``
    marks spiral points another solve answers (see :func:`grown_zone`), left out here.

    A solve whose local fit straddles a slope kink or a step (RMS residual above
    MAX_FIT_RESIDUAL_MM) answers nothing: it neither grows the zone nor replaces the
    interpolation (a smooth surface's fits stay far below it, noise included)."""
    lock = lock or contextlib.nullcontext()
    with lock:
        index = index or build_cell_index(surface)

    def solve(query):
        with lock:
            return global_contact_heights(surface, normals, query, tool, index=index,
                                          spacing=spacing, max_residual=MAX_FIT_RESIDUAL_MM)

    rho = np.hypot(xy[:, 0], xy[:, 1])
    solved = SolvedRows(solve, xy)
    radius, reach = grown_zone(rho, z_fit, solved.heights, start, spacing, outer, skip)
    rows = np.flatnonzero(rho < radius if skip is None else (rho < radius) & ~skip)
    values = np.empty((rows.size, 4))
    if rows.size:
        values[:, 0], values[:, 1:] = solved(rows)
    answered = np.isfinite(values[:, 0])
    return AxisZone(rows[answered], values[answered], radius, reach)
