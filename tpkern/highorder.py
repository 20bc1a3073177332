"""High-order tool paths: a local polynomial (jet) of the surface and an exact contact solve.

No tool-center cloud is interpolated. At each spiral point p (tool-center XY) the nose, an arc
of radius r_T in the radial plane through p (rake angle 0), touches the surface where
g(s) = f(p + s u) + sqrt(r_T^2 - s^2) is largest, u the radial unit vector; that maximum is
the tool-center height. f near the contact is a degree-4 least-squares polynomial of the
nearest surface points, centred on the contact estimate (so the odd error terms cancel), found
by QR; s* by Newton's method on g'(s) = 0, refitting once the contact has moved off the fit's
centre. The error falls like h^4 or faster (the project's design note: 0.0044 nm on z1 b = 3 at
1E6 points).
"""
from __future__ import annotations

import numpy as np

from .neighbours import build_cell_index, nearest_neighbours

FIT_NEIGHBOURS = 28   # points per degree-4 fit (15 coefficients)
DEGREE = 4
NEWTON_STEPS = 6
REFITS = 2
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


def high_order_heights(points: np.ndarray, query_xy: np.ndarray, tool_radius: float,
                       contact_guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool-center heights at ``query_xy`` and the contact points (rake angle 0)."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    index = build_cell_index(points)
    z_center = np.empty(len(query_xy))
    contact = np.empty((len(query_xy), 3))
    for start in range(0, len(query_xy), CHUNK):
        p = query_xy[start:start + CHUNK]
        rho = np.hypot(p[:, 0], p[:, 1])
        safe = np.where(rho > 0, rho, 1.0)
        direction = np.column_stack([np.where(rho > 0, p[:, 0] / safe, 1.0),
                                     np.where(rho > 0, p[:, 1] / safe, 0.0)])
        s = np.einsum("ij,ij->i", contact_guess[start:start + CHUNK, :2] - p, direction)
        for _ in range(REFITS + 1):
            centers = p + s[:, None] * direction
            coef, scale, z0 = _fit(points, index, centers)
            for _ in range(NEWTON_STEPS):
                q = p + s[:, None] * direction
                _, fs, fss = _eval(coef, scale, z0, centers, q, direction)
                root = np.sqrt(np.maximum(tool_radius ** 2 - s * s, 1e-300))
                g1 = fs - s / root
                g2 = fss - tool_radius ** 2 / root ** 3
                s = np.clip(s - g1 / g2, -0.999999 * tool_radius, 0.999999 * tool_radius)
        q = p + s[:, None] * direction
        f, _, _ = _eval(coef, scale, z0, centers, q, direction)
        z_center[start:start + CHUNK] = f + np.sqrt(tool_radius ** 2 - s * s)
        contact[start:start + CHUNK] = np.column_stack([q, f])
    return z_center, contact
