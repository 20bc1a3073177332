"""Exact contact of the nose with a local degree-4 surface fit, one query per thread.

For query q: the k nearest surface points around the fit centre c, at offsets (u, v) over
the k-th distance, give the least-squares degree-4 polynomial (15 coefficients) of z - z_0
by Householder QR of the k x 15 design (the reflections applied to the heights as they are
made, then back substitution). The nose is the circle of radius r about (p, z_c) in the rake
plane of C = -theta(p), spanned by u_r = (cos t, sin t, 0) and e2 = (-sin b sin t,
sin b cos t, cos b); z_c is the largest g(phi) = f(p + r cos(phi) u_r + r sin(phi) e2_xy)
- r sin(phi) cos(b) over a window phi_start +- half (17 samples, inside [-pi, 0]), refined by
golden-section steps (one evaluation each) around the best sample. Reference: Golub & Van
Loan, Matrix Computations, 5.2 (QR least squares); the NumPy twin is
:func:`tpkern.testing.reference.contact_heights_numpy` (numpy.linalg.qr).
"""
import math

import taichi as ti

from .hashgrid import KMAX
from .householder import reflect_column
from .offset import nose_frame

TERMS = 15  # degree 4 in u, v
WINDOW_SAMPLES = 17


@ti.func
def degree4_row(u: ti.f64, v: ti.f64):
    """u^px v^py in the order of tpkern.method.contact.POWERS (by degree, x powers falling)."""
    u2 = u * u
    v2 = v * v
    return ti.Vector([1.0, u, v, u2, u * v, v2, u2 * u, u2 * v, u * v2, v2 * v,
                      u2 * u2, u2 * u * v, u2 * v2, u * v2 * v, v2 * v2])


@ti.func
def nose_height(coef, z0: ti.f64, cx: ti.f64, cy: ti.f64, scale: ti.f64, px: ti.f64, py: ti.f64,
                ux: ti.f64, uy: ti.f64, ex: ti.f64, ey: ti.f64, ez: ti.f64, r: ti.f64,
                phi: ti.f64):
    x = px + r * (ti.cos(phi) * ux + ti.sin(phi) * ex)
    y = py + r * (ti.cos(phi) * uy + ti.sin(phi) * ey)
    row = degree4_row((x - cx) / scale, (y - cy) / scale)
    return z0 + coef.dot(row) - r * ti.sin(phi) * ez


@ti.func
def degree4_fit(point_xyz: ti.template(), neighbour: ti.template(), q, k, cx, cy, scale, z0):
    """Coefficients of the degree-4 least-squares fit of query q's k neighbours about
    (cx, cy) over ``scale``, heights taken from z0: Householder QR with the reflections
    applied to the right-hand side as well, then back substitution."""
    d = ti.Matrix.zero(ti.f64, KMAX, TERMS)
    b = ti.Vector.zero(ti.f64, KMAX)
    for i in range(k):
        j = neighbour[q, i]
        row = degree4_row((point_xyz[j, 0] - cx) / scale, (point_xyz[j, 1] - cy) / scale)
        for c in ti.static(range(TERMS)):
            d[i, c] = row[c]
        b[i] = point_xyz[j, 2] - z0
    diag = ti.Vector.zero(ti.f64, TERMS)
    for j in range(TERMS):
        alpha, vv = reflect_column(d, j, k, TERMS)
        diag[j] = alpha
        s = 0.0
        for i in range(j, k):
            s += d[i, j] * b[i]
        f = 2.0 * s / vv
        for i in range(j, k):
            b[i] -= f * d[i, j]
    coef = ti.Vector.zero(ti.f64, TERMS)  # R coef = (Q^T b)[:15]
    for step in range(TERMS):
        c = TERMS - 1 - step
        s = b[c]
        for i in range(c + 1, TERMS):
            s -= d[c, i] * coef[i]
        coef[c] = s / diag[c]
    rest = 0.0  # the residual: (Q^T b)[15:] is what no coefficient explains
    for i in range(TERMS, k):
        rest += b[i] * b[i]
    return coef, ti.sqrt(rest / k)


@ti.func
def window_bracket(coef, z0, cx, cy, scale, px, py, ux, uy, ex, ey, cos_b, tool_radius,
                   phi_start, half):
    """The best of 17 samples of phi_start + half [-1, 1] (clamped to [-pi, 0]), bracketed
    by the samples' spacing: (lo, hi)."""
    best_phi = 0.0
    best_g = -ti.math.inf
    for s_i in range(WINDOW_SAMPLES):
        phi = phi_start + half * (-1.0 + 2.0 * s_i / (WINDOW_SAMPLES - 1))
        phi = ti.min(ti.max(phi, -math.pi), 0.0)
        g = nose_height(coef, z0, cx, cy, scale, px, py, ux, uy, ex, ey, cos_b, tool_radius,
                        phi)
        if g > best_g:
            best_g = g
            best_phi = phi
    p0 = ti.min(ti.max(phi_start - half, -math.pi), 0.0)
    p1 = ti.min(ti.max(phi_start - half * (1.0 - 2.0 / (WINDOW_SAMPLES - 1)), -math.pi), 0.0)
    spacing = ti.abs(p1 - p0) + 1e-15
    return ti.max(best_phi - spacing, -math.pi), ti.min(best_phi + spacing, 0.0)


@ti.func
def golden_maximum(coef, z0, cx, cy, scale, px, py, ux, uy, ex, ey, cos_b, tool_radius,
                   lo, hi, steps):
    """Golden-section search of the nose height's maximum in [lo, hi], one evaluation a
    step; the bracket's middle after ``steps`` steps."""
    ratio = (ti.sqrt(5.0) - 1.0) / 2.0
    a = hi - ratio * (hi - lo)
    bb = lo + ratio * (hi - lo)
    ga = nose_height(coef, z0, cx, cy, scale, px, py, ux, uy, ex, ey, cos_b, tool_radius, a)
    gb = nose_height(coef, z0, cx, cy, scale, px, py, ux, uy, ex, ey, cos_b, tool_radius, bb)
    for _ in range(steps):
        if ga > gb:  # the maximum lies in [lo, bb]
            hi = bb
            bb = a
            gb = ga
            a = hi - ratio * (hi - lo)
            ga = nose_height(coef, z0, cx, cy, scale, px, py, ux, uy, ex, ey, cos_b,
                             tool_radius, a)
        else:
            lo = a
            a = bb
            ga = gb
            bb = lo + ratio * (hi - lo)
            gb = nose_height(coef, z0, cx, cy, scale, px, py, ux, uy, ex, ey, cos_b,
                             tool_radius, bb)
    return 0.5 * (lo + hi)


@ti.kernel
def fit_and_search(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   neighbour: ti.types.ndarray(dtype=ti.i32, ndim=2),
                   neighbour_distance: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   fit_centre: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   query_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   phi_start: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   half_window: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   tool_radius: ti.f64, rake_angle_rad: ti.f64, golden_steps: ti.i32,
                   out_phi: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   out_height: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   out_contact: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   out_residual: ti.types.ndarray(dtype=ti.f64, ndim=1)):
    k = neighbour.shape[1]
    sin_b = ti.sin(rake_angle_rad)
    cos_b = ti.cos(rake_angle_rad)
    for q in range(query_xy.shape[0]):
        scale = neighbour_distance[q, k - 1] + 1e-300
        cx = fit_centre[q, 0]
        cy = fit_centre[q, 1]
        z0 = point_xyz[neighbour[q, 0], 2]
        coef, residual = degree4_fit(point_xyz, neighbour, q, k, cx, cy, scale, z0)
        out_residual[q] = residual
        px = query_xy[q, 0]
        py = query_xy[q, 1]
        ux, uy, ex, ey = nose_frame(px, py, sin_b)
        lo, hi = window_bracket(coef, z0, cx, cy, scale, px, py, ux, uy, ex, ey, cos_b,
                                tool_radius, phi_start[q], half_window[q])
        phi = golden_maximum(coef, z0, cx, cy, scale, px, py, ux, uy, ex, ey, cos_b,
                             tool_radius, lo, hi, golden_steps)
        out_phi[q] = phi
        out_height[q] = nose_height(coef, z0, cx, cy, scale, px, py, ux, uy, ex, ey, cos_b,
                                    tool_radius, phi)
        x = px + tool_radius * (ti.cos(phi) * ux + ti.sin(phi) * ex)
        y = py + tool_radius * (ti.cos(phi) * uy + ti.sin(phi) * ey)
        out_contact[q, 0] = x
        out_contact[q, 1] = y
        out_contact[q, 2] = z0 + coef.dot(degree4_row((x - cx) / scale, (y - cy) / scale))
