"""Where the tool-center cloud folds or tears: the surface is not smooth at the nose's scale.

Offsetting every point along its normal assumes a smooth surface whose concave radius exceeds
r_T. At a concave slope kink (between lenslets, at the foot of a step, in a dig) the offsets
of the two flanks cross: the tool-center cloud folds over itself (a swallow-tail) and an
interpolation of it mixes the two sheets, below their upper envelope: the tool gouges. At a
convex kink (a ridge, a step's edge) the offsets of the two flanks tear apart: the nose rolls
over the edge on an arc the cloud does not sample, and an interpolation bridges it below.

Both are found locally from each point's k nearest neighbours in XY, in memory and in a tile
alike (the same neighbours as the normals, inside the same halo):

- **crossing**: a neighbour's tool center lies on the other side of the point's own, seen
  along the line between the two surface points ((v_j - v_i) . (w_j - w_i) < 0 in XY);
- **tearing**: neighbouring tool centers lie more than ``TEAR_RATIO`` times farther apart in
  XY than their surface points (a smooth convex face of radius R spreads them by 1 + r_T / R
  only: 1.25 for r_T = 0.5 mm, R = 2 mm);
- **sharp**: the normal turns between neighbours faster than ``SHARP_CONCAVE`` / r_T per mm
  the concave way or ``SHARP_CONVEX`` / r_T the convex way (a smooth face of curvature 1/R
  turns it by less than 1/R; a step or a slope kink too small to fold the cloud, which the
  normals' fits round off, turns it by about its height / 2 h^2 or its kink / 2 h: a 1 um
  step at the seed's 1E6 spacing by 1.1/mm).

Where any is found, the default mode finds the path by the envelope of the nose over the
surface's one-sided fits (:mod:`tpkern.method.envelope`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .neighbours import build_cell_index

FOLD_NEIGHBOURS = 9   # the point and its 8 neighbours on a grid
TEAR_RATIO = 3.0      # tool centers this many times farther apart than their points: a tear
SHARP_CONCAVE = 0.5   # a normal turning faster than this over r_T, per mm (concave) ...
SHARP_CONVEX = 1.0    # ... or than this (convex): a kink or a step


@dataclass
class Folds:
    """Points whose tool centers cross a neighbour's (``crossed``) or tear from it (``torn``)
    and where the normal turns sharply (``sharp``), as boolean masks over the cloud; ``kept``:
    which points have a tool center (None: all); ``envelope``: what the envelope found
    (spiral points it gave, their contacts' kinds), set by the run."""

    crossed: np.ndarray
    torn: np.ndarray
    sharp: Optional[np.ndarray] = None
    kept: Optional[np.ndarray] = None
    envelope: Optional[dict] = None

    @property
    def any(self) -> np.ndarray:
        out = self.crossed | self.torn
        return out if self.sharp is None else out | self.sharp

    def as_stats(self, points: np.ndarray) -> dict:
        """Counts and the first point found (in the cloud's order), as a run records them."""
        where = np.flatnonzero(self.any)
        first = points[where[0], :2].tolist() if where.size else None
        sharp = 0 if self.sharp is None else int(self.sharp.sum())
        return {"crossed_points": int(self.crossed.sum()), "torn_points": int(self.torn.sum()),
                "sharp_points": sharp, "first_xy_mm": first, **(self.envelope or {})}


def fold_messages(stats: Optional[dict]) -> list[str]:
    """The warning a run's fold statistics call for (none where none was found)."""
    if not stats or not (stats["crossed_points"] or stats["torn_points"]):
        return []
    x, y = stats["first_xy_mm"]
    total = stats["crossed_points"] + stats["torn_points"]
    return [f"{total:,} point(s) where the surface is not smooth at the nose's scale (slope "
            f"kinks or steps: {stats['crossed_points']:,} whose tool centers cross a "
            f"neighbour's, {stats['torn_points']:,} where they tear apart), first at "
            f"x = {x:.4f}, y = {y:.4f} mm; the path there follows the tool-center cloud, not "
            "the no-gouge envelope, and may cut into the neighbouring flank by up to the "
            "kink's depth"]


def find_folds(points: np.ndarray, normals: np.ndarray, centers: np.ndarray, tool,
               index=None, k: int = FOLD_NEIGHBOURS) -> Folds:
    """Crossing and tearing of the tool centers ``centers`` (one per point of ``points``;
    NaN: none), in the Taichi kernel :func:`tpkern.kernels.folds.fold_flags`.

    Points near the spindle axis are left out, each by its own rule (so that a tile decides
    as the whole cloud does): within r_T (|sin beta| + its slope) + 2 neighbour distances of
    the axis, a rake angle's hole and centers carried across the axis fold the cloud of any
    surface; the axis zone's exact solve answers there.
    """
    from ..kernels import folds as fold_kernels

    points = np.ascontiguousarray(points, dtype=np.float64)
    index = index or build_cell_index(points)
    flags = np.zeros(points.shape[0], dtype=np.int32)
    fold_kernels.fold_flags(points, np.ascontiguousarray(normals, dtype=np.float64),
                            np.ascontiguousarray(centers, dtype=np.float64),
                            min(k, points.shape[0]), *index.kernel_args(), float(tool.radius),
                            float(np.sin(np.radians(tool.rake_angle))), TEAR_RATIO,
                            SHARP_CONCAVE / tool.radius, SHARP_CONVEX / tool.radius, flags)
    return Folds((flags & 1) > 0, (flags & 2) > 0, (flags & 4) > 0)
