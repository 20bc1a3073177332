"""The tool as measured: its cutting edge, as an arc fitted to measured points and the radius
error delta(phi) over the contact angle.

A diamond's edge deviates from its nominal radius by tens of nanometres (waviness). A tool
microscope or an interferometer gives either points on the edge in the rake plane, or the
radius error over the angle directly. Both read into a :class:`ToolEdge`: the nominal radius
(the fitted arc's, for points), the included angle, and delta(phi) as a smoothing spline.

Frame: the rake plane, x across the tool, z along its axis with the tip at the bottom;
phi = atan2(x - x_c, -(z - z_c)) is the angle from the tool axis (0 at the tip, positive
towards +x), and the edge point at phi is the centre + (r + delta(phi)) (sin phi, -cos phi).

Files (CSV; a header line is optional, ``#`` lines are comments, commas, semicolons, tabs or
spaces separate; with semicolons a comma is the decimal mark, as European spreadsheets write;
a byte-order mark is skipped):

- ``angle_deg, delta_nm``: the radius error over the angle (degrees from the tool axis, nm);
  the nominal radius and the included angle come from the caller;
- ``x_mm, z_mm``: measured edge points (mm), fitted by :func:`fit_arc`.

The arc fit is Kasa's algebraic circle (a linear least squares) refined by Gauss-Newton on
the geometric distances, with points farther than OUTLIER_SIGMAS robust standard deviations
(1.4826 x the median absolute residual) left out and the fit repeated until none changes
(reference: Chernov, Circular and Linear Regression, 2010, ch. 4-5).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ..errors import CloudFormatError, ToolpathParameterError

OUTLIER_SIGMAS = 4.0
MAX_ROUNDS = 20
GAUSS_NEWTON_STEPS = 12
SPLINE_SAMPLES = 400  # delta samples the smoothing spline takes at most (bin means)
# radial offsets of the nose profile the cutting simulation interpolates linearly: at 20001
# over a 0.5 mm nose's +-50 deg the chord error is below 0.002 nm
PROFILE_SAMPLES = 20001


@dataclass(frozen=True)
class ArcFit:
    """A fitted arc: centre (x, z) and radius in mm, the RMS of the kept points' distances
    from it (mm), and which points were kept."""

    centre: np.ndarray
    radius: float
    rms: float
    kept: np.ndarray


def fit_arc(points: np.ndarray) -> ArcFit:
    """The circle through edge points (M, 2) in the x-z plane, mm, outliers left out."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) < 3:
        raise ToolpathParameterError(f"an arc fit needs 3 or more (x, z) points, got "
                                     f"shape {points.shape}")
    kept = np.isfinite(points).all(axis=1)
    if not spans_an_arc(points[kept]):
        raise ToolpathParameterError(f"the {int(kept.sum())} finite edge point(s) do not span "
                                     "an arc: 3 or more distinct points, not on one line")
    centre, radius = _kasa(points[kept])
    for _ in range(MAX_ROUNDS):
        centre, radius = _gauss_newton(points[kept], centre, radius)
        residual = np.hypot(*(points - centre).T) - radius
        spread = 1.4826 * np.median(np.abs(residual[kept]))
        now = np.isfinite(residual) & (np.abs(residual) <= OUTLIER_SIGMAS * spread)
        if now.sum() < 3 or np.array_equal(now, kept):
            break
        kept = now
    residual = np.hypot(*(points[kept] - centre).T) - radius
    if not (np.all(np.isfinite(centre)) and np.isfinite(radius) and radius > 0):
        raise ToolpathParameterError("the edge points fit no circle")
    return ArcFit(centre, float(radius), float(np.sqrt(np.mean(residual ** 2))), kept)


def spans_an_arc(points: np.ndarray) -> bool:
    """3 or more distinct points whose spread has two directions (not all on one line)."""
    if len(points) < 3:
        return False
    spread = points - points.mean(axis=0)
    singular = np.linalg.svd(spread, compute_uv=False)
    return bool(singular[0] > 0 and singular[-1] > 1e-9 * singular[0])


def _kasa(points: np.ndarray) -> tuple[np.ndarray, float]:
    """x^2 + z^2 + D x + E z + F = 0 by linear least squares, about the points' mean."""
    mean = points.mean(axis=0)
    x, z = (points - mean).T
    design = np.column_stack([x, z, np.ones_like(x)])
    (d, e, f), *_ = np.linalg.lstsq(design, -(x * x + z * z), rcond=None)
    centre = np.array([-d / 2, -e / 2])
    return centre + mean, float(np.sqrt(max(centre @ centre - f, 0.0)))


def _gauss_newton(points: np.ndarray, centre: np.ndarray, radius: float):
    """Geometric refinement: least squares of |p - c| - r over (c, r)."""
    for _ in range(GAUSS_NEWTON_STEPS):
        offset = points - centre
        distance = np.hypot(*offset.T)
        unit = offset / distance[:, None]
        jacobian = np.column_stack([-unit, -np.ones(len(points))])
        step, *_ = np.linalg.lstsq(jacobian, -(distance - radius), rcond=None)
        centre, radius = centre + step[:2], radius + step[2]
        if np.abs(step).max() < 1e-15:
            break
    return centre, float(radius)


@dataclass(frozen=True)
class ToolEdge:
    """The measured edge: nominal radius (mm), included angle (degrees, symmetric about the
    tool axis; None: the measured span) and the radius error delta(phi) (mm) as a smoothing
    spline of its samples."""

    radius: float
    included_angle: Optional[float]
    angles: np.ndarray   # the samples' contact angles, radians, increasing
    deltas: np.ndarray   # their radius errors, mm
    spline: Any = None   # scipy's BSpline of delta(phi)
    source: str = ""     # the file it was read from: errors about the edge name it

    @classmethod
    def from_samples(cls, radius: float, included_angle: Optional[float], angles_rad, deltas_mm,
                     smoothing: Optional[float] = None) -> "ToolEdge":
        """The edge from delta samples; ``smoothing`` the spline's lambda (None: by
        generalised cross-validation, scipy.interpolate.make_smoothing_spline)."""
        from scipy.interpolate import make_smoothing_spline

        angles = np.asarray(angles_rad, dtype=np.float64)
        deltas = np.asarray(deltas_mm, dtype=np.float64)
        keep = np.isfinite(angles) & np.isfinite(deltas)
        order = np.argsort(angles[keep], kind="stable")
        angles, deltas = angles[keep][order], deltas[keep][order]
        if len(angles) < 5 or np.any(np.diff(angles) <= 0):
            raise ToolpathParameterError("a tool edge needs 5 or more samples at distinct "
                                         "angles")
        if included_angle is not None and not 0 < included_angle <= 180:
            raise ToolpathParameterError(f"the included angle must lie in (0, 180] degrees, "
                                         f"got {included_angle}")
        spline = make_smoothing_spline(*_binned(angles, deltas), lam=smoothing)
        return cls(float(radius), None if included_angle is None else float(included_angle),
                   angles, deltas, spline)

    @classmethod
    def from_points(cls, points_xz: np.ndarray, included_angle: Optional[float] = None,
                    smoothing: Optional[float] = None) -> tuple["ToolEdge", ArcFit]:
        """The edge from measured points: the fitted arc's radius is the nominal one, the
        kept points' distances from its centre less it are delta."""
        fit = fit_arc(points_xz)
        offset = np.asarray(points_xz, dtype=np.float64)[fit.kept] - fit.centre
        angles = np.arctan2(offset[:, 0], -offset[:, 1])
        return cls.from_samples(fit.radius, included_angle, angles,
                                np.hypot(*offset.T) - fit.radius, smoothing), fit

    @property
    def half_angle(self) -> float:
        """Half the included angle, radians: the largest contact angle the edge reaches
        (without an included angle, the smaller side of the measured span)."""
        if self.included_angle is None:
            return float(min(-self.angles[0], self.angles[-1]))
        return float(np.radians(self.included_angle) / 2)

    @property
    def reach(self) -> tuple[float, float]:
        """The contact angles the edge can cut with, radians: within the included angle and
        the measured span."""
        return (max(-self.half_angle, float(self.angles[0])),
                min(self.half_angle, float(self.angles[-1])))

    def profile(self, samples: int = PROFILE_SAMPLES) -> tuple[float, float, np.ndarray]:
        """The nose's lower boundary for the cutting simulation: (first offset, step, heights)
        with heights[i] the edge's height below the centre at the radial offset
        first + i * step, mm, over the edge's reach. Each offset's contact angle is solved
        by Newton's method on (r + delta(phi)) sin(phi) = offset."""
        low, high = self.reach
        ends = np.array([low, high])
        d_low, d_high = self.radius_at(ends) * np.sin(ends)
        offsets = np.linspace(d_low, d_high, samples)
        phi = np.arcsin(np.clip(offsets / self.radius, -1.0, 1.0))
        slope = self.spline.derivative()
        for _ in range(8):
            r = self.radius_at(np.clip(phi, low, high))
            phi = phi - (r * np.sin(phi) - offsets) / (r * np.cos(phi) + slope(phi) * np.sin(phi))
        if np.any(np.diff(phi) <= 0):
            raise ToolpathParameterError("the edge folds over: its radial offset does not grow "
                                         "with the contact angle")
        phi = np.clip(phi, low, high)
        return float(offsets[0]), float(offsets[1] - offsets[0]), \
            -self.radius_at(phi) * np.cos(phi)

    def delta(self, phi) -> np.ndarray:
        """delta(phi), mm, at contact angles phi (radians); NaN beyond the measured span."""
        phi = np.asarray(phi, dtype=np.float64)
        inside = (phi >= self.angles[0]) & (phi <= self.angles[-1])
        return np.where(inside, self.spline(np.clip(phi, self.angles[0], self.angles[-1])),
                        np.nan)

    def radius_at(self, phi) -> np.ndarray:
        """The edge's radius r + delta(phi), mm."""
        return self.radius + self.delta(phi)


def _binned(angles: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """At most SPLINE_SAMPLES means over equal angle bins: a microscope's thousands of edge
    points make the spline's cross-validation ill-conditioned, and their mean loses nothing
    a 20th of a degree resolves."""
    if len(angles) <= SPLINE_SAMPLES:
        return angles, deltas
    bins = np.minimum(((angles - angles[0]) / (angles[-1] - angles[0]) * SPLINE_SAMPLES)
                      .astype(int), SPLINE_SAMPLES - 1)
    count = np.bincount(bins, minlength=SPLINE_SAMPLES)
    full = count > 0
    return ((np.bincount(bins, angles, SPLINE_SAMPLES) / np.maximum(count, 1))[full],
            (np.bincount(bins, deltas, SPLINE_SAMPLES) / np.maximum(count, 1))[full])


def read_edge(path, radius: Optional[float] = None, included_angle: Optional[float] = None,
              smoothing: Optional[float] = None) -> ToolEdge:
    """A :class:`ToolEdge` from a CSV file of ``angle_deg, delta_nm`` (then ``radius`` is
    needed) or of ``x_mm, z_mm`` points (the header names the kind; without one, two columns
    with ``radius`` given are angles and errors, else points)."""
    path = Path(path)
    if not path.is_file():
        raise CloudFormatError(f"{path}: no such tool-edge file")
    header, rows = _read_rows(path)
    points = ("x" in header[0].lower()) if header else radius is None
    try:
        if points:
            edge, _ = ToolEdge.from_points(rows, included_angle, smoothing)
        elif radius is None:
            raise ToolpathParameterError("an angle_deg, delta_nm file needs the nominal tool "
                                         "radius")
        else:
            edge = ToolEdge.from_samples(radius, included_angle, np.radians(rows[:, 0]),
                                         rows[:, 1] * 1e-6, smoothing)
        return dataclasses.replace(edge, source=str(path))
    except ToolpathParameterError as exc:  # what is wrong with the edge, said of its file
        text = str(exc)
        raise ToolpathParameterError(text if text.startswith(str(path)) else
                                     f"{path}: {text}") from None


def _read_rows(path: Path) -> tuple[Optional[list], np.ndarray]:
    """(header fields or None, rows (M, 2)) of a two-column text file; a bad line is named."""
    header: Optional[list] = None
    rows: list[list[float]] = []
    # utf-8-sig: a spreadsheet's byte-order mark is no part of the first field
    text_all = path.read_text(encoding="utf-8-sig", errors="replace")
    for number, line in enumerate(text_all.splitlines(), start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        if ";" in text:  # a European export: semicolons part the fields, commas are decimal
            text = text.replace(",", ".")
        fields = text.replace(";", ",").replace("\t", ",").replace(" ", ",").split(",")
        fields = [f for f in fields if f]
        try:
            values = [float(f) for f in fields[:2]]
        except ValueError:
            if header is None and not rows:
                header = fields
                continue
            raise CloudFormatError(f"{path}: line {number}: {text!r} is not two numbers") \
                from None
        if len(values) < 2:
            raise CloudFormatError(f"{path}: line {number}: two columns expected, got "
                                   f"{len(fields)}")
        rows.append(values)
    if not rows:
        raise CloudFormatError(f"{path}: no rows of numbers")
    return header, np.array(rows)
