"""Exact contact solves on local polynomial fits (jets) of the surface, for any rake angle.

At a spiral point p the nose is the circle of radius r_T about the tool center in the rake
plane of the spindle angle that brings p under the tool; the tool-center height is the lowest
at which no point of that circle dips below the surface. Near the contact the surface is a
degree-4 least-squares polynomial of the 28 nearest points, centred on the contact estimate
(so the odd error terms cancel) and found by QR. :func:`global_contact_heights` takes the
**global** maximum: a scan of the whole lower half of the nose ranks the contacts, and the
best local maxima are refined (in the Taichi kernel :mod:`tpkern.kernels.contact`, with
:func:`tpkern.testing.reference.contact_heights_numpy` its NumPy twin). The high-order mode
uses it where the tool-center cloud cannot serve: around the spindle axis, where a rake angle
leaves a hole no interpolation may bridge and a sloped surface folds the cloud and makes it
singular.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..kernels import contact as contact_kernels
from ..types import Tool
from .neighbours import build_cell_index, nearest_neighbours, typical_spacing

FIT_NEIGHBOURS = 28   # points per degree-4 fit (15 coefficients)
COARSE_SAMPLES = 64   # global search: nose angles scanned over the whole lower half circle
CANDIDATES = 2        # ... and the best local maxima of that scan refined
GLOBAL_REFITS = 1     # ... each by a degree-4 fit at the guess and one at the contact
WINDOW_SCALES = 3.0   # contact search: this many fit radii of arc either side of the estimate
DEGREE = 4
CHUNK = 40_000


def nose_frame(query_xy: np.ndarray, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """The nose's plane at each query: the radial unit vector u and the XY of e2 =
    (-sin b sin t, sin b cos t, cos b), t the query's polar angle (0 on the axis)."""
    theta = np.where((query_xy[:, 0] == 0) & (query_xy[:, 1] == 0), 0.0,
                     np.arctan2(query_xy[:, 1], query_xy[:, 0]))
    u = np.column_stack([np.cos(theta), np.sin(theta)])
    return u, np.column_stack([-np.sin(beta) * np.sin(theta), np.sin(beta) * np.cos(theta)])


def contact_heights_kernel(points: np.ndarray, query_xy: np.ndarray, tool: Tool,
                           contact_guess: np.ndarray, index=None, refits: int = 2,
                           residual: Optional[np.ndarray] = None,
                           window: float = WINDOW_SCALES) -> tuple[np.ndarray, np.ndarray]:
    """The exact contact solve (:func:`tpkern.testing.reference.contact_heights_numpy`)
    with a contact estimate, the fits and searches in the Taichi
    kernel :func:`tpkern.kernels.contact.fit_and_search` (the NumPy function is its twin).
    ``residual`` (M,), if given, receives the RMS residual of the last fit, mm: large where
    the fit's points straddle a slope kink or a step, and the fit is no surface at all."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    query_xy = np.ascontiguousarray(query_xy, dtype=np.float64)
    index = index or build_cell_index(points)
    r, beta = tool.radius, float(np.radians(tool.rake_angle))
    m = query_xy.shape[0]
    heights, contact = np.empty(m), np.empty((m, 3))
    if m == 0:
        return heights, contact
    uu, _ = nose_frame(query_xy, beta)
    centre = np.ascontiguousarray(contact_guess[:, :2], dtype=np.float64)
    radial = np.clip(np.einsum("ij,ij->i", centre - query_xy, uu) / r, -1.0, 1.0)
    phi = -np.arccos(radial)
    rms = np.empty(m) if residual is None else residual
    for attempt in range(refits + 1):
        idx, dist = nearest_neighbours(points, FIT_NEIGHBOURS, query=centre, index=index)
        half = np.maximum(window * (dist[:, -1] + 1e-300) / r, 0.02)
        out_phi = np.empty(m)
        contact_kernels.fit_and_search(points, idx, dist, centre, query_xy,
                                       np.ascontiguousarray(phi), half, float(r), beta,
                                       24 if attempt == refits else 12, out_phi, heights,
                                       contact, rms)
        phi = out_phi
        centre = np.ascontiguousarray(contact[:, :2])
    return heights, contact


def global_contact_heights(points: np.ndarray, normals: np.ndarray, query_xy: np.ndarray,
                           tool: Tool, index=None, spacing: Optional[float] = None,
                           max_residual: Optional[float] = None,
                           window: float = WINDOW_SCALES) -> tuple[np.ndarray, np.ndarray]:
    """Tool-center heights at ``query_xy`` by the **global** contact over the whole nose.

    The lower half of the nose circle (in the rake plane of C = -theta(p)) is scanned at
    COARSE_SAMPLES angles, the surface under each sample taken from the tangent plane of the
    nearest cloud point (its normal): a few nm off, enough to rank the contacts. The
    CANDIDATES best local maxima of that scan (distinct ones: a sloped surface can touch
    both ends of the nose) are each refined by :func:`contact_heights_kernel` on degree-4
    fits centred there, and the highest wins: the tool may not dip below the surface anywhere
    along its edge, so a local search that starts at the wrong end would gouge. With
    ``max_residual`` (mm) a candidate whose fit leaves a larger RMS residual (its points
    straddle a slope kink or a step) is no answer; where no candidate is left the height and
    contact are NaN.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    query_xy = np.ascontiguousarray(query_xy, dtype=np.float64)
    index = index or build_cell_index(points)
    r, beta = tool.radius, np.radians(tool.rake_angle)
    u, e2 = nose_frame(query_xy, beta)
    grid = np.linspace(-np.pi, 0.0, COARSE_SAMPLES)
    # ``spacing``: the whole cloud's (a window of it, as tiles read, has its own)
    margin = (typical_spacing(points) if spacing is None else spacing) ** 2 + 1e-9
    m = len(query_xy)
    best_z = np.full(m, -np.inf)
    best_contact = np.empty((m, 3))
    guesses = np.empty((CANDIDATES, m, 2))
    valid = np.zeros((CANDIDATES, m), dtype=bool)
    for start in range(0, m, CHUNK // 4):
        part = slice(start, start + CHUNK // 4)
        p, uu, ee = query_xy[part], u[part], e2[part]
        arc = (p[:, None, :] + r * (np.cos(grid)[None, :, None] * uu[:, None, :]
                                    + np.sin(grid)[None, :, None] * ee[:, None, :]))
        flat = arc.reshape(-1, 2)
        near, _ = nearest_neighbours(points, 3, query=flat, index=index)
        q, n = points[near[:, 0]], normals[near[:, 0]]
        tangent = n[:, 0] * (flat[:, 0] - q[:, 0]) + n[:, 1] * (flat[:, 1] - q[:, 1])
        f = q[:, 2] - tangent / n[:, 2]
        g = f.reshape(arc.shape[:2]) - r * np.sin(grid)[None, :] * np.cos(beta)
        padded = np.pad(g, ((0, 0), (1, 1)), constant_values=-np.inf)
        peak = (g >= padded[:, :-2]) & (g >= padded[:, 2:])
        ranked = np.argsort(np.where(peak, -g, np.inf), axis=1, kind="stable")[:, :CANDIDATES]
        rows = np.arange(g.shape[0])
        top = g[rows, ranked[:, 0]]
        for c in range(CANDIDATES):
            # a lower peak is refined only when the scan's error could hide the order:
            # tangent planes err by ~h^2 / 2 per unit curvature; margin = h^2 allows twice
            # that at a curvature of 1/mm
            close = g[rows, ranked[:, c]] >= top - margin
            valid[c, part] = peak[rows, ranked[:, c]] & close
            guesses[c, part] = arc[rows, ranked[:, c]]
    for c in range(CANDIDATES):
        which = np.flatnonzero(valid[c])
        if not which.size:
            continue
        guess = np.column_stack([guesses[c, which], np.zeros(which.size)])
        # one refit: the scan's guess lies within a sample of the contact already
        rms = np.empty(which.size)
        z, contact = contact_heights_kernel(points, query_xy[which], tool, guess, index=index,
                                            refits=GLOBAL_REFITS, residual=rms, window=window)
        better = z > best_z[which]
        if max_residual is not None:
            better &= rms <= max_residual
        best_z[which[better]] = z[better]
        best_contact[which[better]] = contact[better]
    unanswered = ~np.isfinite(best_z)
    best_z[unanswered] = np.nan
    best_contact[unanswered] = np.nan
    return best_z, best_contact
