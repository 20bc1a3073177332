"""Exact contact solves on local polynomial fits (jets) of the surface, for any rake angle.

At a spiral point p the nose is the circle of radius r_T about the tool center in the rake
plane of the spindle angle that brings p under the tool; the tool-center height is the lowest
at which no point of that circle dips below the surface. Near the contact the surface is a
degree-4 least-squares polynomial of the 28 nearest points, centred on the contact estimate
(so the odd error terms cancel) and found by QR. The high-order mode uses this where the
tool-center cloud cannot serve: within a few r_T sin(beta) of the spindle axis a nonzero rake
angle moves every tool center off the axis, leaving a hole no interpolation may bridge.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .neighbours import build_cell_index, nearest_neighbours
from .types import Tool

FIT_NEIGHBOURS = 28   # points per degree-4 fit (15 coefficients)
WINDOW_SCALES = 3.0   # contact search: this many fit radii of arc either side of the estimate
DEGREE = 4
CHUNK = 40_000
POWERS = [(i, d - i) for d in range(DEGREE + 1) for i in range(d, -1, -1)]  # (px, py)


def _design(u, v):
    return np.stack([u ** px * v ** py for px, py in POWERS], axis=-1)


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
    theta = np.where((query_xy[:, 0] == 0) & (query_xy[:, 1] == 0), 0.0,
                     np.arctan2(query_xy[:, 1], query_xy[:, 0]))
    u = np.column_stack([np.cos(theta), np.sin(theta)])
    e2 = np.column_stack([-np.sin(beta) * np.sin(theta), np.sin(beta) * np.cos(theta)])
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
        for _ in range(refits + 1):
            fit_at = centre
            coef, scale, z0 = _fit(points, index, fit_at)

            def g(phi):
                f, _, _ = _eval(coef, scale, z0, fit_at, at(phi), uu)
                return f - r * np.sin(phi) * np.cos(beta)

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
            for _ in range(32):  # (0.618)^32 of the bracket: ~1e-9 rad, ~1e-18 mm of height
                a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
                left = g(a) > g(b)
                hi = np.where(left, b, hi)
                lo = np.where(left, lo, a)
            phi = 0.5 * (lo + hi)
            centre = at(phi)  # the contact's XY: the next fit is centred there
        heights[part] = g(phi)
        f, _, _ = _eval(coef, scale, z0, fit_at, centre, uu)
        contact[part] = np.column_stack([centre, f])
    return heights, contact
