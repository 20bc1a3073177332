"""Exact contact solves on local polynomial fits (jets) of the surface, for any rake angle.

At a spiral point p the nose is the circle of radius r_T about the tool center in the rake
plane of the spindle angle that brings p under the tool; the tool-center height is the lowest
at which no point of that circle dips below the surface. Near the contact the surface is a
degree-4 least-squares polynomial of the 28 nearest points, centred on the contact estimate
(so the odd error terms cancel) and found by QR. :func:`global_contact_heights` takes the
**global** maximum: a scan of the whole lower half of the nose ranks the contacts, and the
best local maxima are refined (in the Taichi kernel :mod:`tpkern.kernels.contact`, with
:func:`contact_heights` its NumPy twin). The high-order mode uses it where the tool-center
cloud cannot serve: around the spindle axis, where a rake angle leaves a hole no
interpolation may bridge and a sloped surface folds the cloud and makes it singular.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .kernels import contact as contact_kernels
from .neighbours import build_cell_index, nearest_neighbours, typical_spacing
from .types import Tool

FIT_NEIGHBOURS = 28   # points per degree-4 fit (15 coefficients)
COARSE_SAMPLES = 64   # global search: nose angles scanned over the whole lower half circle
CANDIDATES = 2        # ... and the best local maxima of that scan refined
GLOBAL_REFITS = 1     # ... each by a degree-4 fit at the guess and one at the contact
WINDOW_SCALES = 3.0   # contact search: this many fit radii of arc either side of the estimate
DEGREE = 4
CHUNK = 40_000
POWERS = [(i, d - i) for d in range(DEGREE + 1) for i in range(d, -1, -1)]  # (px, py)


def nose_frame(query_xy: np.ndarray, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """The nose's plane at each query: the radial unit vector u and the XY of e2 =
    (-sin b sin t, sin b cos t, cos b), t the query's polar angle (0 on the axis)."""
    theta = np.where((query_xy[:, 0] == 0) & (query_xy[:, 1] == 0), 0.0,
                     np.arctan2(query_xy[:, 1], query_xy[:, 0]))
    u = np.column_stack([np.cos(theta), np.sin(theta)])
    return u, np.column_stack([-np.sin(beta) * np.sin(theta), np.sin(beta) * np.cos(theta)])


def _design(u, v):
    """Columns u^px v^py of the degree-4 fit, from powers built once (no pow calls)."""
    up = [np.ones_like(u), u]
    vp = [np.ones_like(v), v]
    for _ in range(DEGREE - 1):
        up.append(up[-1] * u)
        vp.append(vp[-1] * v)
    out = np.empty(u.shape + (len(POWERS),))
    for k, (px, py) in enumerate(POWERS):
        np.multiply(up[px], vp[py], out=out[..., k])
    return out


def _fit(points, index, centers):
    """Polynomial coefficients around each centre (M, 2): local coords over a scale."""
    idx, dist = nearest_neighbours(points, FIT_NEIGHBOURS, query=centers, index=index)
    scale = dist[:, -1:] + 1e-300
    nb = points[idx]
    u = (nb[:, :, 0] - centers[:, :1]) / scale
    v = (nb[:, :, 1] - centers[:, 1:2]) / scale
    z0 = nb[:, :1, 2]
    q, r = np.linalg.qr(_design(u, v))
    coef = np.linalg.solve(r, np.einsum("mki,mk->mi", q, nb[:, :, 2] - z0)[..., None])[..., 0]
    return coef, scale[:, 0], z0[:, 0]


def _eval(coef, scale, z0, centers, xy, direction):
    """f, df/ds and d2f/ds2 along ``direction`` at ``xy``."""
    u = (xy[:, 0] - centers[:, 0]) / scale
    v = (xy[:, 1] - centers[:, 1]) / scale
    dx, dy = direction[:, 0], direction[:, 1]
    f = np.zeros(len(xy))
    fs = np.zeros(len(xy))
    fss = np.zeros(len(xy))
    for k, (px, py) in enumerate(POWERS):
        c = coef[:, k]
        f += c * u ** px * v ** py
        gx = px * u ** (px - 1) * v ** py if px else 0.0
        gy = py * u ** px * v ** (py - 1) if py else 0.0
        fs += c * (gx * dx + gy * dy) / scale
        hxx = px * (px - 1) * u ** (px - 2) * v ** py if px > 1 else 0.0
        hyy = py * (py - 1) * u ** px * v ** (py - 2) if py > 1 else 0.0
        hxy = px * py * u ** (px - 1) * v ** (py - 1) if px and py else 0.0
        fss += c * (hxx * dx * dx + 2 * hxy * dx * dy + hyy * dy * dy) / scale ** 2
    return f + z0, fs, fss


def _value(coef, scale, z0, centers, xy):
    """The fit's height at ``xy`` (what the searches need: no derivatives)."""
    u = (xy[:, 0] - centers[:, 0]) / scale
    v = (xy[:, 1] - centers[:, 1]) / scale
    return np.einsum("mk,mk->m", _design(u, v), coef) + z0


def contact_heights(points: np.ndarray, query_xy: np.ndarray, tool: Tool,
                    contact_guess: Optional[np.ndarray] = None, index=None,
                    refits: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Tool-center heights at ``query_xy`` by an exact contact solve on local surface fits.

    The nose is the circle of radius r_T about (p, z_c) in the rake plane of C = -theta(p),
    spanned by the radial unit vector u and e2 = (-sin b sin t, sin b cos t, cos b); z_c is
    the largest g(phi) = f(p + r cos(phi) u + r sin(phi) e2_xy) - r sin(phi) cos(b) over the
    lower half circle, f the degree-4 fit of the 28 surface points nearest the contact
    estimate. The maximum is bracketed on a grid of angles and refined by golden-section
    search; the fit is re-centred on the contact and the solve repeated ``refits`` times.
    With ``contact_guess`` (XY of an estimate of each contact) the search keeps to
    WINDOW_SCALES fit radii of arc around it: a local fit extrapolated along the whole nose
    (noisy data make its top coefficients noisy) must not be searched far from its points.
    Returns the heights and the contact points.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    index = index or build_cell_index(points)
    r, beta = tool.radius, np.radians(tool.rake_angle)
    u, e2 = nose_frame(query_xy, beta)
    grid = np.linspace(-np.pi, 0.0, 91)
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    heights = np.empty(len(query_xy))
    contact = np.empty((len(query_xy), 3))
    for start in range(0, len(query_xy), CHUNK):
        part = slice(start, start + CHUNK)
        p, uu, ee = query_xy[part], u[part], e2[part]

        def at(phi):
            return p + r * (np.cos(phi)[:, None] * uu + np.sin(phi)[:, None] * ee)

        if contact_guess is None:
            centre, phi = p.copy(), None
        else:
            centre = np.asarray(contact_guess[part, :2], dtype=np.float64)
            radial = np.clip(np.einsum("ij,ij->i", centre - p, uu) / r, -1.0, 1.0)
            phi = -np.arccos(radial)
        for attempt in range(refits + 1):
            fit_at = centre
            coef, scale, z0 = _fit(points, index, fit_at)

            def g(phi):
                return _value(coef, scale, z0, fit_at, at(phi)) - r * np.sin(phi) * np.cos(beta)

            if phi is None:  # no estimate: search the whole lower half of the nose
                angles = np.broadcast_to(grid, (len(p), grid.size))
            else:
                half = np.maximum(WINDOW_SCALES * scale / r, 0.02)
                angles = np.clip(phi[:, None] + half[:, None] * np.linspace(-1, 1, 17),
                                 -np.pi, 0.0)
            values = np.stack([g(angles[:, j]) for j in range(angles.shape[1])], axis=1)
            pick = values.argmax(axis=1)
            best = angles[np.arange(len(p)), pick]
            step = np.abs(angles[:, 1] - angles[:, 0]) + 1e-15
            lo = np.maximum(best - step, -np.pi)
            hi = np.minimum(best + step, 0.0)
            # golden section, one evaluation a step: (0.618)^24 of the bracket, ~1e-7 rad
            # (~1e-14 mm of height at the maximum); 12 steps where the fit is only re-centred
            a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
            ga, gb = g(a), g(b)
            for _ in range(24 if attempt == refits else 12):
                left = ga > gb  # the maximum lies in [lo, b]: b becomes a's old place
                hi = np.where(left, b, hi)
                lo = np.where(left, lo, a)
                a_next = np.where(left, hi - ratio * (hi - lo), b)
                b_next = np.where(left, a, lo + ratio * (hi - lo))
                fresh = g(np.where(left, a_next, b_next))
                ga, gb = np.where(left, fresh, gb), np.where(left, ga, fresh)
                a, b = a_next, b_next
            phi = 0.5 * (lo + hi)
            centre = at(phi)  # the contact's XY: the next fit is centred there
        heights[part] = g(phi)
        f, _, _ = _eval(coef, scale, z0, fit_at, centre, uu)
        contact[part] = np.column_stack([centre, f])
    return heights, contact


def contact_heights_kernel(points: np.ndarray, query_xy: np.ndarray, tool: Tool,
                           contact_guess: np.ndarray, index=None,
                           refits: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """:func:`contact_heights` with a contact estimate, the fits and searches in the Taichi
    kernel :func:`tpkern.kernels.contact.fit_and_search` (the NumPy function is its twin)."""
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
    for attempt in range(refits + 1):
        idx, dist = nearest_neighbours(points, FIT_NEIGHBOURS, query=centre, index=index)
        half = np.maximum(WINDOW_SCALES * (dist[:, -1] + 1e-300) / r, 0.02)
        out_phi = np.empty(m)
        contact_kernels.fit_and_search(points, idx, dist, centre, query_xy,
                                       np.ascontiguousarray(phi), half, float(r), beta,
                                       24 if attempt == refits else 12, out_phi, heights,
                                       contact)
        phi = out_phi
        centre = np.ascontiguousarray(contact[:, :2])
    return heights, contact


def global_contact_heights(points: np.ndarray, normals: np.ndarray, query_xy: np.ndarray,
                           tool: Tool, index=None,
                           spacing: Optional[float] = None) -> tuple[np.ndarray, np.ndarray]:
    """Tool-center heights at ``query_xy`` by the **global** contact over the whole nose.

    The lower half of the nose circle (in the rake plane of C = -theta(p)) is scanned at
    COARSE_SAMPLES angles, the surface under each sample taken from the tangent plane of the
    nearest cloud point (its normal): a few nm off, enough to rank the contacts. The
    CANDIDATES best local maxima of that scan (distinct ones: a sloped surface can touch
    both ends of the nose) are each refined by :func:`contact_heights_kernel` on degree-4
    fits centred there, and the highest wins: the tool may not dip below the surface anywhere
    along its edge, so a local search that starts at the wrong end would gouge.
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
        f = q[:, 2] - (n[:, 0] * (flat[:, 0] - q[:, 0]) + n[:, 1] * (flat[:, 1] - q[:, 1])) / n[:, 2]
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
        z, contact = contact_heights_kernel(points, query_xy[which], tool, guess, index=index,
                                            refits=GLOBAL_REFITS)
        better = z > best_z[which]
        best_z[which[better]] = z[better]
        best_contact[which[better]] = contact[better]
    return best_z, best_contact
