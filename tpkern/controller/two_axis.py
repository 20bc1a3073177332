"""Two-axis (X-Z) programs: a rotationally symmetric part needs no C axis.

Where the tool-center heights vary around every ring by less than the path's tolerance, the
spiral's Z is a function of the radius alone: the spindle can run in velocity mode (constant
rpm, or constant surface speed with an rpm cap) and the program moves X and Z through the
radial profile, with the feed per revolution of the spiral. The spindle's own turning makes
the spiral.

- :func:`azimuthal_variation` measures the tool-center heights' variation around each ring:
  the path's Z minus the spline through its revolutions' mean heights at their mean radii.
- :func:`radial_profile` samples the profile where the spiral passes each radius (the path's
  8-point Lagrange interpolant at that spindle angle), at the radial step whose chord (the
  controller's straight line between two profile points) stays within the tolerance, from
  the curvature of the profile (|Z''| step^2 / 8), checked densely.
- :func:`cycle_time` integrates dr / (feed n(r) / 60) with n(r) = min(cap, 1000 v_c /
  (2 pi r)) under constant surface speed, or n = cap.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..errors import ToolpathParameterError
from ..types import ToolPath
from .trajectory import path_between_points

CHORD_FRACTION = 0.5  # the profile's chord error aims at this fraction of the tolerance
DENSE = 16            # samples per profile segment where the chord error is measured
MAX_STEP_MM = 1.0     # the longest radial step of a profile
MAX_HALVINGS = 40     # rounds of halving the segments whose chord passes the tolerance


@dataclass(frozen=True)
class RadialProfile:
    """The X-Z program's points and facts.

    Attributes
    ----------
    X, Z : ndarray
        Tool-center radius and Z (the path's Z reference: the tool tip), from the outer
        radius to the inner one.
    feed : float
        Radial feed per revolution, mm/rev.
    chord_nm : float
        Largest distance, nm, between the straight lines through the points and the profile.
    variation : dict
        :func:`azimuthal_variation` of the path it came from.
    """

    X: np.ndarray
    Z: np.ndarray
    feed: float
    chord_nm: float
    variation: dict


def azimuthal_variation(path: ToolPath) -> dict:
    """How far the tool-center heights stray around the rings from one radial profile:
    max |Z - g(rho)|, nm, with g the cubic spline through each whole revolution's mean
    height at its mean radius; where it is largest (radius, mm; spindle angle, deg)."""
    from scipy.interpolate import CubicSpline

    c = np.asarray(path.c, dtype=np.float64)
    s = np.abs(c - c[0])
    turn = np.floor(s / 360.0).astype(np.int64)
    whole = turn < turn[-1] if turn[-1] > 0 else np.ones_like(turn, dtype=bool)
    counts = np.bincount(turn[whole])
    keep = counts > 0
    rho = np.bincount(turn[whole], weights=path.X[whole])[keep] / counts[keep]
    z = np.bincount(turn[whole], weights=path.Z[whole])[keep] / counts[keep]
    if rho.shape[0] < 4:
        raise ToolpathParameterError("a path of fewer than 4 revolutions has no radial profile "
                                     "to judge its symmetry by")
    order = np.argsort(rho)
    profile = CubicSpline(rho[order], z[order])
    inside = (path.X >= rho.min()) & (path.X <= rho.max())
    deviation = np.where(inside, np.abs(path.Z - profile(np.clip(path.X, rho.min(),
                                                                   rho.max()))), 0.0)
    worst = int(np.argmax(deviation))
    return {"max_nm": float(deviation[worst] * 1e6), "radius_mm": float(path.X[worst]),
            "angle_deg": float(path.c[worst]), "rings": int(rho.shape[0])}


def radial_profile(path: ToolPath, tolerance_nm: float) -> RadialProfile:
    """The X-Z points of a rotationally symmetric path, chord within ``tolerance_nm``."""
    variation = azimuthal_variation(path)
    c, X = np.asarray(path.c, float), np.asarray(path.X, float)
    feed = path.spiral.feed
    # X falls along the path: the spindle angle where the spiral passes radius r
    def at_radius(r):
        return np.interp(-np.asarray(r, float), -X, c)

    def height(r):
        return path_between_points(c, path.Z, at_radius(r))

    r_out, r_in = float(X[0]), float(X[-1])
    probe = np.linspace(r_out, r_in, max(64, int((r_out - r_in) / feed) + 1))
    z = height(probe)
    curvature = np.abs(np.gradient(np.gradient(z, probe), probe))
    target = CHORD_FRACTION * tolerance_nm * 1e-6
    # local step from |Z''| step^2 / 8 <= target, at most MAX_STEP_MM; the smallest within a
    # longest step either side, so no step jumps over a sharp bend
    step = np.clip(np.sqrt(8.0 * target / np.maximum(curvature, 1e-12)), feed / 10.0,
                   MAX_STEP_MM)
    spacing = abs(probe[1] - probe[0]) if probe.shape[0] > 1 else MAX_STEP_MM
    from scipy.ndimage import minimum_filter1d

    step = minimum_filter1d(step, 2 * int(math.ceil(MAX_STEP_MM / max(spacing, 1e-12))) + 1,
                            mode="nearest")
    walked = [r_out]
    while walked[-1] > r_in + 1e-12:
        walked.append(max(r_in, walked[-1] - float(np.interp(-walked[-1], -probe, step))))
    radii = np.asarray(walked)
    # then halve every segment whose chord still passes the tolerance (a kink, a step)
    for _ in range(MAX_HALVINGS):
        values = height(radii)
        errors = segment_chords(radii, values, height)
        bad = np.flatnonzero(errors > tolerance_nm * 1e-6)
        if bad.size == 0:
            break
        radii = np.sort(np.concatenate([radii, 0.5 * (radii[bad] + radii[bad + 1])]))[::-1]
    else:
        raise ToolpathParameterError(f"no radial step keeps the X-Z program's chord within "
                                     f"{tolerance_nm:g} nm")
    chord = float(errors.max(initial=0.0))
    return RadialProfile(X=radii, Z=values, feed=feed, chord_nm=float(chord * 1e6),
                         variation=variation)


def segment_chords(radii: np.ndarray, values: np.ndarray, height) -> np.ndarray:
    """Per segment, the largest |straight line between its points - the profile|, mm (DENSE
    samples a segment)."""
    f = np.arange(1, DENSE) / DENSE
    r = radii[:-1, None] + f[None, :] * np.diff(radii)[:, None]
    line = values[:-1, None] + f[None, :] * np.diff(values)[:, None]
    return np.abs(line - height(r.ravel()).reshape(r.shape)).max(axis=1)


# the spindle speed of an X-Z program given neither --spindle-rpm nor a profile's rpm_max: a
# diamond-turning lathe finishes at 1000-3000 rpm; the lowest of them keeps the cut's X speed
# (feed x rpm / 60: 0.17 mm/s at 0.01 mm/rev) within any slide's reach
DEFAULT_XZ_RPM = 1000.0


def spindle_rpm(radius: np.ndarray, rpm_cap: float,
                cutting_speed: Optional[float] = None) -> np.ndarray:
    """The spindle's speed at ``radius`` (mm): constant surface speed (m/min) under the cap,
    or the cap."""
    if cutting_speed is None:
        return np.full_like(np.asarray(radius, float), rpm_cap)
    with np.errstate(divide="ignore"):
        css = 1000.0 * cutting_speed / (2.0 * math.pi * np.asarray(radius, float))
    return np.minimum(rpm_cap, css)


def cycle_time(profile: RadialProfile, rpm_cap: float,
               cutting_speed: Optional[float] = None) -> float:
    """Seconds from the outer radius to the inner one at feed per revolution."""
    from scipy.integrate import trapezoid  # numpy's name changed at 2.0; scipy's did not

    r = np.linspace(profile.X[-1], profile.X[0], 20001)
    rate = profile.feed * spindle_rpm(r, rpm_cap, cutting_speed) / 60.0  # mm/s of X
    return float(trapezoid(1.0 / rate, r))


def check_symmetric(variation: dict, tolerance_nm: float) -> None:
    """Refuse a two-axis program for a surface that is not rotationally symmetric."""
    if variation["max_nm"] > tolerance_nm:
        raise ToolpathParameterError(
            f"--axes xz needs a rotationally symmetric surface: the tool-center heights vary "
            f"by up to {variation['max_nm']:.4g} nm around the ring at radius "
            f"{variation['radius_mm']:.4f} mm (C {variation['angle_deg']:.2f} deg), over the "
            f"{tolerance_nm:g} nm tolerance; write a three-axis program (--axes xzc)")
