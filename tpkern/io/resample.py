"""A spiral probe scan (or any scattered cloud) resampled onto a Cartesian grid: what a
source does when the user asks for a height map (``tpkern ingest --resample``)."""
from __future__ import annotations

import numpy as np

from ..kernels import quadratic
from ..method.linear import covered_radius
from ..method.neighbours import build_cell_index
from ..surfaces.sampling import cartesian_disc
from ..types import Cloud

RESAMPLE_NEIGHBOURS = 16  # points per quadratic fit: 6 unknowns, well over-determined


def resample_to_grid(points: np.ndarray, spacing: float, radius: float | None = None):
    """Heights of a scattered cloud (a spiral scan) on a Cartesian disc grid.

    Parameters
    ----------
    points : ndarray (N, 3)
        Scan points, mm.
    spacing : float
        Grid spacing h, mm (the scan's dr is a natural choice).
    radius : float, optional
        Disc to fill, mm; default: the radius the scan covers in every direction
        (:func:`tpkern.method.linear.covered_radius`) less one spacing, so that no node is
        extrapolated (a scan's outline need not be a circle).

    Returns
    -------
    Cloud
        kind "grid", nodes (i h, j h) inside the disc, heights by local quadratic fits of the
        16 nearest scan points (:mod:`tpkern.kernels.quadratic`).
    """

    points = np.ascontiguousarray(points, dtype=np.float64)
    if radius is None:

        radius = covered_radius(points) - spacing
    xy, grid = cartesian_disc(radius, spacing=spacing)
    index = build_cell_index(points)
    z = np.empty(len(xy))
    quadratic.quadratic_heights(np.ascontiguousarray(xy), min(RESAMPLE_NEIGHBOURS, len(points)),
                               points, *index.kernel_args(), z)
    return Cloud(np.column_stack([xy, z]), kind="grid", grid=grid,
                 attrs={"resampled_from": "spiral scan", "spacing_mm": spacing})
