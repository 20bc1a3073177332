"""Where flanks meet: what kind of kink two fits make (ridge, valley or step), the side of a
step the cloud's own points lie on, and a ridge's corner made exact where the golden-section
search converges only linearly (the two fits' crossing by the Illinois method)."""
import taichi as ti

from ..hashgrid import nearest_neighbours
from .cubic_terms import jet_height
from .flank_maps import FLANKS
from .nose import lowest_fit, nose_on, nose_xy

RAW_NEIGHBOURS = 4   # cloud points that tell a step's side
CROSSING_STEPS = 4   # Illinois steps to a ridge's corner, from a bracket of ~1e-5 mm
KINK_VALLEY, KINK_RIDGE, KINK_STEP = 0, 1, 2


@ti.func
def polished(smooth_xyz: ti.template(), jet: ti.template(), flanks, ridge, px, py, ux, uy,
             ex, ey, ez, r, phi, g, lo, hi, left, right):
    """The golden-section result (phi, g) made exact where the search converges only
    linearly: at a ridge's corner, where the lowest fit at the bracket's ends [left, right]
    differs, the two fits' crossing by the Illinois method; at an end of the searched
    interval [lo, hi] that the bracket still touches, that end. Either only replaces (phi, g)
    where g rises (every candidate lies on the nose: none can gouge). Loops, not unrolled:
    each fit is written out once (the kernel's compile time grows with its length)."""
    ends = ti.Vector([left, right])
    lowest = ti.Vector([flanks[0], flanks[0]])
    for e in range(2):
        x, y = nose_xy(px, py, ux, uy, ex, ey, r, ends[e])
        lowest[e], _z = lowest_fit(smooth_xyz, jet, flanks, x, y)
    tries = ti.Vector([ti.math.nan, lo, hi])  # the corner, then the ends it touches
    if left != lo:
        tries[1] = ti.math.nan
    if right != hi:
        tries[2] = ti.math.nan
    if ridge != 0 and lowest[0] != lowest[1]:
        a = lowest[0]
        b = lowest[1]
        da = 0.0
        db = 0.0
        t = left
        side = 0
        for step in range(CROSSING_STEPS + 2):  # d = fit a - fit b at left, right, then steps
            if step == 1:
                t = right
            elif step > 1:
                t = 0.5 * (left + right)
                if db != da:
                    t = (left * db - right * da) / (db - da)
            x, y = nose_xy(px, py, ux, uy, ex, ey, r, t)
            d = jet_height(smooth_xyz, jet, a, x, y) - jet_height(smooth_xyz, jet, b, x, y)
            if step == 0:
                da = d
            elif step == 1:
                db = d
            elif d * db > 0.0:
                right = t
                db = d
                if side == 1:
                    da *= 0.5
                side = 1
            else:
                left = t
                da = d
                if side == -1:
                    db *= 0.5
                side = -1
        tries[0] = t
    for k in range(3):
        if not ti.math.isnan(tries[k]):
            gk = nose_on(smooth_xyz, jet, flanks, ridge, px, py, ux, uy, ex, ey, ez, r,
                         tries[k])
            if gk > g:
                phi = tries[k]
                g = gk
    return phi, g


@ti.func
def kink_kind(smooth_xyz: ti.template(), jet: ti.template(), a, b):
    """KINK_RIDGE where each flank's fit passes above the other flank's point, KINK_VALLEY
    where below, KINK_STEP where one above and one below (two parallel levels)."""
    above_b = jet_height(smooth_xyz, jet, a, smooth_xyz[b, 0], smooth_xyz[b, 1]) - smooth_xyz[b, 2]
    above_a = jet_height(smooth_xyz, jet, b, smooth_xyz[a, 0], smooth_xyz[a, 1]) - smooth_xyz[a, 2]
    kind = KINK_STEP
    if above_a > 0.0 and above_b > 0.0:
        kind = KINK_RIDGE
    elif above_a < 0.0 and above_b < 0.0:
        kind = KINK_VALLEY
    return kind


@ti.func
def kink_of(smooth_xyz: ti.template(), jet: ti.template(), flanks, count):
    """The kink the flanks meet in: KINK_RIDGE where every pair is a ridge, KINK_STEP where
    a pair is a step, else KINK_VALLEY (valleys, or a junction of valleys and ridges: the
    highest fit keeps the tool above every flank)."""
    ridges = 0
    pairs = 0
    for k in range(FLANKS):
        for m in range(k + 1, FLANKS):
            if k < count and m < count:
                pairs += 1
                kink = kink_kind(smooth_xyz, jet, flanks[k], flanks[m])
                if kink == KINK_RIDGE:
                    ridges += 1
                elif kink == KINK_STEP:
                    ridges -= 1000
    result = KINK_VALLEY
    if count > 1 and ridges == pairs:
        result = KINK_RIDGE
    elif ridges < 0:
        result = KINK_STEP
    return result


@ti.func
def side_of(smooth_xyz: ti.template(), jet: ti.template(), flanks, count, x, y,
            raw_xyz: ti.template(), raw_cell_xy: ti.template(), raw_cell_start: ti.template(),
            raw_cell_point: ti.template(), raw_x, raw_y, raw_size, raw_nx, raw_ny):
    """The flank slot (0...count-1) whose fit all RAW_NEIGHBOURS cloud points nearest (x, y)
    lie on (each nearest that fit of the ``count`` flanks), or -1 where they are split."""
    near, _d2, n = nearest_neighbours(x, y, RAW_NEIGHBOURS, raw_cell_xy, raw_cell_start,
                                      raw_cell_point, raw_x, raw_y, raw_size, raw_nx, raw_ny)
    side = -2
    for m in range(n):
        w = near[m]
        best = 0
        best_e = ti.math.inf
        for k in range(FLANKS):
            if k < count:
                e = ti.abs(raw_xyz[w, 2] - jet_height(smooth_xyz, jet, flanks[k],
                                                      raw_xyz[w, 0], raw_xyz[w, 1]))
                if e < best_e:
                    best_e = e
                    best = k
        if side == -2:
            side = best
        elif side != best:
            side = -1
    return ti.max(side, -1)
