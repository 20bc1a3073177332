"""Placing a measurement on the spindle axis: centre, clear aperture, height sign, units.

Vendor files come with their origin at a corner of the map (a Zygo .dat spans x = 0 ...
0.70 mm); a tool path needs the part's axis at x = y = 0 and a form error needs the
measurement in the nominal's frame. :func:`place` moves a cloud there and records what it did
in ``cloud.attrs["placement"]``, so a later command knows.
"""
from __future__ import annotations

import dataclasses
from typing import Optional, Sequence, Union

import numpy as np

from ..errors import CloudGeometryError, ToolpathParameterError
from ..types import Cloud

UNITS_TO_MM = {"mm": 1.0, "um": 1e-3, "nm": 1e-6, "m": 1e3, "in": 25.4}

Center = Union[None, str, Sequence[float]]


def parse_center(text: Optional[str]) -> Center:
    """The center option: "auto", "X,Y" (mm) or None."""
    if text is None or text == "auto":
        return text
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise ToolpathParameterError(f"center {text!r}: expected auto or X,Y in mm "
                                     "(e.g. 0.35,0.36)") from None
    return (x, y)


def enclosing_circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """The smallest circle holding every point (Welzl's algorithm on the convex hull, in a
    fixed shuffled order so the result does not depend on the points' order)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):
        hull = xy
    hull = hull[np.random.default_rng(0).permutation(len(hull))]

    def circle_of(points):
        if len(points) == 0:
            return np.zeros(2), -1.0
        if len(points) == 1:
            return points[0].copy(), 0.0
        if len(points) == 2:
            centre = 0.5 * (points[0] + points[1])
            return centre, float(np.linalg.norm(points[0] - centre))
        (ax, ay), (bx, by), (cx, cy) = points
        d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
        if abs(d) < 1e-300:  # collinear: the circle of the farthest pair
            pairs = [(points[i], points[j]) for i in range(3) for j in range(i + 1, 3)]
            a, b = max(pairs, key=lambda p: np.linalg.norm(p[0] - p[1]))
            return circle_of([a, b])
        ux = ((ax * ax + ay * ay) * (by - cy) + (bx * bx + by * by) * (cy - ay)
              + (cx * cx + cy * cy) * (ay - by)) / d
        uy = ((ax * ax + ay * ay) * (cx - bx) + (bx * bx + by * by) * (ax - cx)
              + (cx * cx + cy * cy) * (bx - ax)) / d
        centre = np.array([ux, uy])
        return centre, float(np.linalg.norm(points[0] - centre))

    def inside(centre, radius, p):
        return np.linalg.norm(p - centre) <= radius * (1 + 1e-12) + 1e-15

    centre, radius = circle_of([])
    for i, p in enumerate(hull):
        if radius >= 0 and inside(centre, radius, p):
            continue
        centre, radius = p.copy(), 0.0
        for j in range(i):
            q = hull[j]
            if inside(centre, radius, q):
                continue
            centre, radius = circle_of([p, q])
            for k in range(j):
                s = hull[k]
                if not inside(centre, radius, s):
                    centre, radius = circle_of([p, q, s])
    return centre, radius


def place(cloud: Cloud, center: Center = None, aperture: Optional[float] = None,
          flip_z: bool = False, units: Optional[str] = None) -> Cloud:
    """The cloud moved onto the spindle axis.

    ``units``: the file's length unit where it states none (mm, um, nm, m, in): every
    coordinate scaled to mm first. ``flip_z``: z -> -z (a departure map against a height
    map). ``center``: "auto" (the centre of the smallest circle enclosing the valid points),
    (X, Y) in mm, or None; the cloud is shifted so that it lies at x = y = 0. ``aperture``:
    points beyond this radius (after centring) become NaN, the clear aperture kept.
    """
    if center is None and aperture is None and not flip_z and units is None:
        return cloud
    points = cloud.points.copy()
    grid = cloud.grid
    done: dict = {}
    if units is not None:
        if units not in UNITS_TO_MM:
            raise ToolpathParameterError(f"units {units!r}: expected one of "
                                         f"{', '.join(UNITS_TO_MM)}")
        scale = UNITS_TO_MM[units]
        points *= scale
        if grid is not None:
            (ox, oy), (sx, sy) = grid.origin, grid.spacing
            grid = dataclasses.replace(grid, origin=(scale * ox, scale * oy),
                                       spacing=(scale * sx, scale * sy))
        done["units"] = units
    if flip_z:
        points[:, 2] = -points[:, 2]
        done["flip_z"] = True
    valid = np.isfinite(points).all(axis=1)
    if center is not None:
        if not valid.any():
            raise CloudGeometryError("the cloud has no valid point to centre")
        if isinstance(center, str):
            centre, radius = enclosing_circle(points[valid, :2])
            done["enclosing_radius_mm"] = radius
        else:
            centre = np.asarray(center, dtype=float)
        points[:, :2] -= centre
        if grid is not None:
            grid = dataclasses.replace(grid, origin=(grid.origin[0] - centre[0],
                                                     grid.origin[1] - centre[1]))
        done["center_mm"] = [float(centre[0]), float(centre[1])]
        done["center"] = center if isinstance(center, str) else "given"
    if aperture is not None:
        if not aperture > 0:
            raise ToolpathParameterError(f"aperture must be > 0 mm, got {aperture}")
        outside = np.hypot(points[:, 0], points[:, 1]) > aperture
        points[outside, 2] = np.nan
        done["aperture_mm"] = float(aperture)
        done["outside_aperture"] = int((outside & valid).sum())
    attrs = dict(cloud.attrs, placement=done)
    return Cloud(points, kind=cloud.kind, grid=grid, attrs=attrs)


def describe(cloud: Cloud) -> Optional[str]:
    """A summary line of a placement, or None."""
    done = cloud.attrs.get("placement")
    if not done:
        return None
    parts = []
    if "center_mm" in done:
        x, y = done["center_mm"]
        how = "the valid region's enclosing circle" if done.get("center") == "auto" else "given"
        parts.append(f"centred: ({x:.6f}, {y:.6f}) mm moved to the axis ({how})")
    if "aperture_mm" in done:
        parts.append(f"aperture {done['aperture_mm']:g} mm ({done['outside_aperture']:,} "
                     "points outside set to NaN)")
    if done.get("flip_z"):
        parts.append("z flipped")
    if "units" in done:
        parts.append(f"units {done['units']} -> mm")
    return "placement: " + "; ".join(parts)


@dataclasses.dataclass(frozen=True)
class Placement:
    """The placement options of a command: ``center`` ("auto", "X,Y" or None), ``aperture``
    (mm), ``flip_z``, ``units`` (see :func:`place`)."""

    center: Optional[str] = None
    aperture: Optional[float] = None
    flip_z: bool = False
    units: Optional[str] = None

    @property
    def given(self) -> bool:
        return (self.center is not None or self.aperture is not None or self.flip_z
                or self.units is not None)

    def apply(self, cloud: Cloud) -> Cloud:
        return place(cloud, parse_center(self.center), self.aperture, self.flip_z, self.units)
