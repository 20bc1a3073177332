"""Point sets inside a circular aperture: Cartesian grid, Halton set, spiral scan."""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..errors import ToolpathParameterError
from ..types import GridInfo, Spiral


def seed_spacing(n_points: float, radius: float) -> float:
    """Grid spacing h that puts about ``n_points`` nodes in a disc: h = sqrt(pi R^2 / N).

    The seed paper's "N points" for its Tables 2-5 fill a disc of radius 12 mm:
    h = 42.54, 21.27, 10.635, 5.317 um for 2.5E5, 1E6, 4E6, 16E6.
    """
    return math.sqrt(math.pi * radius * radius / n_points)


def cartesian_disc(radius: float, spacing: Optional[float] = None,
                   n_points: Optional[float] = None) -> tuple[np.ndarray, GridInfo]:
    """Nodes (i h, j h) with x^2 + y^2 <= R^2, a node on the axis; row-major in (j, i).

    Give either the spacing h (mm) or the seed's N (h = sqrt(pi R^2 / N)).
    """
    if (spacing is None) == (n_points is None):
        raise ToolpathParameterError("give exactly one of spacing and n_points")
    if spacing is not None:
        h = spacing
    elif n_points is not None and n_points > 0:
        h = seed_spacing(n_points, radius)
    else:
        raise ToolpathParameterError(f"the number of points must be > 0, got {n_points}")
    if not h > 0:
        raise ToolpathParameterError(f"grid spacing must be > 0 mm, got {h}")
    m = int(math.floor(radius / h))
    ticks = np.arange(-m, m + 1) * h
    x, y = np.meshgrid(ticks, ticks)
    inside = x * x + y * y <= radius * radius * (1 + 1e-12)
    xy = np.column_stack([x[inside], y[inside]])
    return xy, GridInfo(origin=(-m * h, -m * h), spacing=(h, h), shape=(2 * m + 1, 2 * m + 1))


def halton_disc(radius: float, n_points: int) -> np.ndarray:
    """The first ``n_points`` of the 2-D Halton sequence (bases 2, 3) on [-R, R]^2 that fall
    inside the disc, unscrambled, in sequence order."""
    from scipy.stats import qmc

    sampler = qmc.Halton(d=2, scramble=False)
    sampler.fast_forward(1)  # skip the corner (0, 0) -> (-R, -R)
    picked = []
    have = 0
    while have < n_points:
        batch = int((n_points - have) * 4 / math.pi * 1.05) + 16
        xy = (sampler.random(batch) * 2.0 - 1.0) * radius
        xy = xy[(xy ** 2).sum(axis=1) <= radius * radius]
        picked.append(xy)
        have += len(xy)
    return np.concatenate(picked)[:n_points]


def spiral_scan(radius: float, dr: float, ds: float, max_angle_step: float = 10.0) -> np.ndarray:
    """Points of an on-machine spiral probe scan: radial pitch dr per turn, arc spacing ds,
    at most ``max_angle_step`` degrees apart, from the rim to the axis (scan order)."""
    from ..method.spiral import spiral_points

    _, xy = spiral_points(Spiral(r_out=radius, feed=dr, angle_step=max_angle_step,
                                 max_arc_length=ds))
    return xy
