"""The nose's height over the fits: g(phi), the nose circle's point at angle phi lifted to the
fit under it, and its maximum in a bracket by golden-section search."""
import taichi as ti

from .cubic_terms import jet_height
from .flank_maps import FLANKS


@ti.func
def nose_xy(px, py, ux, uy, ex, ey, r, phi):
    return (px + r * (ti.cos(phi) * ux + ti.sin(phi) * ex),
            py + r * (ti.cos(phi) * uy + ti.sin(phi) * ey))


@ti.func
def nose_on(smooth_xyz: ti.template(), jet: ti.template(), flanks, ridge, px, py, ux, uy, ex,
            ey, ez, r, phi):
    """g(phi) on the fit of smooth point flanks[0]; at a ridge (ridge != 0) on the lowest of
    the fits of all four (past its corner each flank's fit runs above the other flanks)."""
    x, y = nose_xy(px, py, ux, uy, ex, ey, r, phi)
    z = jet_height(smooth_xyz, jet, flanks[0], x, y)
    if ridge != 0:
        for k in range(1, FLANKS):
            z = ti.min(z, jet_height(smooth_xyz, jet, flanks[k], x, y))
    return z - r * ti.sin(phi) * ez


@ti.func
def golden_on(smooth_xyz: ti.template(), jet: ti.template(), flanks, ridge, px, py, ux, uy,
              ex, ey, ez, r, lo, hi, steps):
    """The maximum of g in [lo, hi] by golden-section search: (phi, g) and the bracket left."""
    ratio = (ti.sqrt(5.0) - 1.0) / 2.0
    a = hi - ratio * (hi - lo)
    bb = lo + ratio * (hi - lo)
    ga = nose_on(smooth_xyz, jet, flanks, ridge, px, py, ux, uy, ex, ey, ez, r, a)
    gb = nose_on(smooth_xyz, jet, flanks, ridge, px, py, ux, uy, ex, ey, ez, r, bb)
    for _ in range(steps):
        if ga > gb:
            hi = bb
            bb = a
            gb = ga
            a = hi - ratio * (hi - lo)
            ga = nose_on(smooth_xyz, jet, flanks, ridge, px, py, ux, uy, ex, ey, ez, r, a)
        else:
            lo = a
            a = bb
            ga = gb
            bb = lo + ratio * (hi - lo)
            gb = nose_on(smooth_xyz, jet, flanks, ridge, px, py, ux, uy, ex, ey, ez, r, bb)
    phi = 0.5 * (lo + hi)
    return (phi, nose_on(smooth_xyz, jet, flanks, ridge, px, py, ux, uy, ex, ey, ez, r, phi),
            lo, hi)


@ti.func
def lowest_fit(smooth_xyz: ti.template(), jet: ti.template(), flanks, x, y):
    """The smooth point among ``flanks`` whose fit lies lowest at (x, y), and its height."""
    s = flanks[0]
    low = jet_height(smooth_xyz, jet, flanks[0], x, y)
    for k in range(1, FLANKS):
        z = jet_height(smooth_xyz, jet, flanks[k], x, y)
        if z < low:
            low = z
            s = flanks[k]
    return s, low
