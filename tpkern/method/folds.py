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

from .neighbours import nearest_neighbours, own_index

FOLD_NEIGHBOURS = 9   # the point and its 8 neighbours on a grid
TEAR_RATIO = 3.0      # tool centers this many times farther apart than their points: a tear
SHARP_CONCAVE = 0.5   # a normal turning faster than this over r_T, per mm (concave) ...
SHARP_CONVEX = 1.0    # ... or than this (convex): a kink or a step
ROUGH_FLOOR_MM = 1e-6  # a normal's fit leaving more than 1 nm ...
ROUGH_FACTOR = 30.0   # ... and this many times its quietest neighbours': a kink
ROUGH_NEIGHBOURS = 25
ROUGH_QUANTILE = 0.25


@dataclass
class Folds:
    """Points whose tool centers cross a neighbour's (``crossed``) or tear from it (``torn``)
    and where the normal turns sharply (``sharp``), as boolean masks over the cloud; ``kept``:
    which points have a tool center (None: all); ``envelope``: what the envelope found
    (spiral points it gave, their contacts' kinds), set by the run."""

    crossed: np.ndarray
    torn: np.ndarray
    sharp: Optional[np.ndarray] = None
    rough: Optional[np.ndarray] = None
    kept: Optional[np.ndarray] = None
    envelope: Optional[dict] = None

    @property
    def any(self) -> np.ndarray:
        out = self.crossed | self.torn
        for extra in (self.sharp, self.rough):
            if extra is not None:
                out = out | extra
        return out

    def as_stats(self, points: np.ndarray) -> dict:
        """Counts and the first point found (in the cloud's order), as a run records them."""
        where = np.flatnonzero(self.any)
        first = points[where[0], :2].tolist() if where.size else None
        sharp = 0 if self.sharp is None else int(self.sharp.sum())
        rough = 0 if self.rough is None else int(self.rough.sum())
        return {"crossed_points": int(self.crossed.sum()), "torn_points": int(self.torn.sum()),
                "sharp_points": sharp, "rough_points": rough, "first_xy_mm": first,
                **(self.envelope or {})}


def fold_messages(stats: Optional[dict]) -> list[str]:
    """What a run's fold statistics call for: a finding (``--strict`` refuses) where the
    path follows the tool-center cloud across them (the linear and cubic modes), none where
    the envelope answered there (see :func:`fold_notes`) or nothing was found."""
    if not stats or "envelope_points" in stats or not _found(stats):
        return []
    x, y = stats["first_xy_mm"]
    cure = "the default mode, high-order, finds it"
    return [f"{_count(stats)} point(s) where the surface is not smooth at the nose's scale "
            f"({_kinds(stats)}), first at x = {x:.4f}, y = {y:.4f} mm; the path there follows "
            "the tool-center cloud, not the no-gouge envelope, and may cut into the "
            f"neighbouring flank by up to the kink's depth ({cure})"]


def fold_notes(stats: Optional[dict]) -> list[str]:
    """A note where the envelope gave the path over kinks and steps (the default mode)."""
    if not stats or "envelope_points" not in stats or not _found(stats):
        return []
    x, y = stats["first_xy_mm"]
    return [f"{_count(stats)} point(s) where the surface is not smooth at the nose's scale "
            f"({_kinds(stats)}), first at x = {x:.4f}, y = {y:.4f} mm: "
            f"{stats['envelope_points']:,} spiral points take the no-gouge envelope over "
            f"{stats['flanks']:,} flank(s) ({stats['corner_contacts']:,} touch a ridge's "
            f"corner, {stats['step_contacts']:,} a step's edge, {stats['bridge_contacts']:,} "
            "bridge a valley)"]


FLAG_COUNTS = ("crossed_points", "torn_points", "sharp_points", "rough_points")


def _found(stats: dict) -> bool:
    return any(stats.get(kind) for kind in FLAG_COUNTS)


def _count(stats: dict) -> str:
    return f"{sum(stats.get(kind, 0) for kind in FLAG_COUNTS):,}"


def _kinds(stats: dict) -> str:
    return (f"slope kinks or steps: {stats['crossed_points']:,} whose tool centers cross a "
            f"neighbour's, {stats['torn_points']:,} where they tear apart, "
            f"{stats.get('sharp_points', 0):,} where the normal turns sharply, "
            f"{stats.get('rough_points', 0):,} whose fits leave a kink's residual")


def find_folds(points: np.ndarray, normals: np.ndarray, centers: np.ndarray, tool,
               index=None, k: int = FOLD_NEIGHBOURS,
               roughness: Optional[np.ndarray] = None,
               neighbour_index: Optional[np.ndarray] = None) -> Folds:
    """Crossing and tearing of the tool centers ``centers`` (one per point of ``points``;
    NaN: none), in the Taichi kernels of :mod:`tpkern.kernels.folds`.

    ``neighbour_index`` (N, k): each point's k nearest, nearest first, as the normals found
    them (else they are searched again). With ``roughness`` (the normals' quadratic fits'
    RMS residuals) the points whose fit
    leaves a kink's residual are ``rough`` (:func:`rough_points`): a kink too gentle to fold
    the cloud or turn the normal sharply (a dig's rim), which the interpolation would still
    round off by tens of nm.

    Points near the spindle axis are left out of the crossings and tears, each by its own
    rule (so that a tile decides
    as the whole cloud does): within r_T (|sin beta| + its slope) + 2 neighbour distances of
    the axis, a rake angle's hole and centers carried across the axis fold the cloud of any
    surface; the axis zone's exact solve answers there.
    """
    from ..kernels import folds as fold_kernels

    points = np.ascontiguousarray(points, dtype=np.float64)
    index = own_index(points, index)
    flags = np.zeros(points.shape[0], dtype=np.int32)
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    centers = np.ascontiguousarray(centers, dtype=np.float64)
    k = min(k, points.shape[0])
    rule = (float(tool.radius), float(np.sin(np.radians(tool.rake_angle))), TEAR_RATIO,
            SHARP_CONCAVE / tool.radius, SHARP_CONVEX / tool.radius)
    if neighbour_index is not None and neighbour_index.shape[1] >= k:
        fold_kernels.fold_flags_listed(points, normals, centers, k, *rule, neighbour_index,
                                       flags)
    else:
        fold_kernels.fold_flags_searched(points, normals, centers, k, *index.kernel_args(),
                                         *rule, flags)
    folds = Folds((flags & 1) > 0, (flags & 2) > 0, (flags & 4) > 0)
    if roughness is not None and len(roughness):
        folds.rough = rough_points(points, roughness, index)
    return folds


def rough_points(points: np.ndarray, roughness: np.ndarray, index) -> np.ndarray:
    """Points whose normal's fit leaves a kink's residual: above ROUGH_FLOOR_MM and
    ROUGH_FACTOR times what the quietest quarter of its ROUGH_NEIGHBOURS nearest leave (a
    smooth surface's residual, however large its higher derivatives, changes little over a
    few spacings, and noise's spreads by a few times; a kink's falls to nothing a fit radius
    away, and fewer than half of the neighbours straddle it). The rule is local, so a tile
    decides as the whole cloud does."""
    from ..kernels import folds as fold_kernels

    rough = np.zeros(len(points), dtype=bool)
    candidates = np.flatnonzero(roughness > ROUGH_FLOOR_MM)
    k = min(ROUGH_NEIGHBOURS, len(points))
    if candidates.size:
        # a noisy cloud's residuals all pass the floor: first drop, without a search, the
        # points below ROUGH_FACTOR times a lower bound of their neighbours' (NaN counts as
        # none, as it lowers no quantile the rule could fire on)
        by_slot = np.nan_to_num(roughness[index.cell_point], nan=np.inf)
        floor = np.empty(candidates.size)
        fold_kernels.quiet_floor(points[candidates], k, by_slot, index.cell_start,
                                 *index.kernel_args()[3:], floor)
        candidates = candidates[roughness[candidates] > ROUGH_FACTOR * floor]
    if candidates.size:
        near, _ = nearest_neighbours(points, k, query=points[candidates], index=index)
        quiet = np.quantile(roughness[near], ROUGH_QUANTILE, axis=1)
        rough[candidates] = roughness[candidates] > ROUGH_FACTOR * quiet
    return rough
