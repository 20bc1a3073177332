"""``envelope_heights``: the nose's no-gouge height at every query, one query a thread.

At query p the nose is the circle of radius r about the tool center in the rake plane of
C = -theta(p) (u the radial unit vector, e2 = (-sin b sin t, sin b cos t, cos b)); its height
is the largest g(phi) = f(p + r cos(phi) u + r sin(phi) e2_xy) - r sin(phi) cos(b) over the
samples of the lower half circle the nose can touch [first_sample, last_sample]. Pass 1
(:func:`flanks_under_samples`): the surface under a sample is the fit of the nearest smooth
point (:mod:`.flank_maps`); a sample farther than ``gap`` from it lies in a kink's gap and
also takes the nearest smooth point of each other flank. Candidates
(:func:`sample_candidates`): one flank, its fit; a ridge (every pair of flanks one), the
lowest fit, so its corner is exact; a valley, each fit (the highest is the surface); a step,
the flank the cloud's own nearest points lie on, or every fit where they are split (the tool
stays above both levels: material may stay within a spacing of the wall, it never gouges).
The best candidate and the best on another flank are refined by golden-section search, then
again on each flank's fit nearest the contact, made exact at a ridge's corner
(:func:`refined`, :func:`.corners.polished`); two within ``contact_tol`` on two flanks are a
bridging position (:func:`write_result`). NumPy twin:
:func:`tpkern.testing.envelope_twin.envelope_heights_numpy`.
"""
import math

import taichi as ti

from ..offset import nose_frame
from .corners import KINK_RIDGE, KINK_STEP, kink_of, polished, side_of
from .cubic_terms import jet_height
from .flank_maps import (
    FLANKS,
    OTHER_FLANKS,
    nearest_of_flanks,
    sample_flanks,
)
from .nose import golden_on, nose_on, nose_xy

MAX_SAMPLES = 512   # nose angles per query (the scratch rows' length)
GAP_SLOT = OTHER_FLANKS + 1  # scratch: nearest smooth point, other flanks, in a gap (1) or not
FIRST_GOLDEN_STEPS = 10  # the first refinement's: the contact to 1 % of its bracket
KIND_SMOOTH, KIND_CORNER, KIND_STEP, KIND_BRIDGE = 0, 1, 2, 3   # where the contact lies


@ti.func
def add_flank(label: ti.template(), scratch: ti.template(), q, j, t):
    """t into sample j's first free flank slot (1...OTHER_FLANKS) when its flank (label) is
    new there."""
    new = True
    free = -1
    for slot in range(OTHER_FLANKS + 1):
        u = scratch[q, j, slot]
        if u < 0:
            if free < 0:
                free = slot
        elif label[u] == label[t]:
            new = False
    if new and free > 0:
        scratch[q, j, free] = t


@ti.func
def candidate_of(g, phi, flanks, lo, hi, ridge, kind):
    return ti.Vector([g, phi, flanks[0], flanks[1], flanks[2], flanks[3], lo, hi, ridge, kind],
                     dt=ti.f64)


@ti.func
def keep_best(label: ti.template(), first, second, candidate):
    """The best candidate (by its first entry) and the best on another flank than its own
    (the flank of entry 2's smooth point): the two contacts of a bridging position."""
    if first[0] == -ti.math.inf or label[ti.cast(candidate[2], ti.i32)] == label[
            ti.cast(first[2], ti.i32)]:
        if candidate[0] > first[0]:
            first = candidate
    elif candidate[0] > first[0]:
        second = first
        first = candidate
    elif candidate[0] > second[0]:
        second = candidate
    return first, second


@ti.func
def flanks_under_samples(q, px, py, ux, uy, ex, ey, ez, r, first_sample, last_sample,
                         cos_t: ti.template(), sin_t: ti.template(), gap,
                         smooth_xyz: ti.template(), jet: ti.template(), label: ti.template(),
                         scratch: ti.template(), g_own: ti.template(), cell_xy: ti.template(),
                         cell_start: ti.template(), cell_point: ti.template(), origin_x,
                         origin_y, cell_size, nx, ny, map_x, map_y, map_step, map_i0, map_j0,
                         near_map: ti.template(), gap_map: ti.template()):
    """Pass 1 of query q: the nearest smooth point under every sample and its g (scratch,
    g_own); a sample in a kink's gap (:func:`sample_flanks`) takes the nearest smooth point
    of each other flank (another label) too, and then those its neighbouring samples saw:
    where the flanks meet (a ridge's corner, a valley's bottom) the nearest other flank may
    lie beyond the search, and a refinement between samples must know every flank it may
    run onto. Returns how many samples saw more than one flank before that."""
    n_kinked = 0
    for j in range(first_sample, last_sample + 1):
        x = px + r * (cos_t[j] * ux + sin_t[j] * ex)
        y = py + r * (cos_t[j] * uy + sin_t[j] * ey)
        s, in_gap, others = sample_flanks(x, y, gap, smooth_xyz, label, cell_xy, cell_start,
                                          cell_point, origin_x, origin_y, cell_size, nx, ny,
                                          map_x, map_y, map_step, map_i0, map_j0, near_map,
                                          gap_map)
        scratch[q, j, 0] = s
        g_own[q, j] = jet_height(smooth_xyz, jet, s, x, y) - r * sin_t[j] * ez
        for slot in ti.static(range(OTHER_FLANKS)):
            scratch[q, j, slot + 1] = others[slot]
        scratch[q, j, GAP_SLOT] = in_gap
        if others[0] >= 0:
            n_kinked += 1
    for j in range(first_sample, last_sample + 1):
        if scratch[q, j, GAP_SLOT] == 1:
            for side in ti.static(range(2)):
                n = j - 1 if side == 0 else j + 1
                if first_sample <= n <= last_sample:
                    for slot in ti.static(range(OTHER_FLANKS + 1)):
                        t = scratch[q, n, slot]
                        if t >= 0:
                            add_flank(label, scratch, q, j, t)
    return n_kinked


@ti.func
def sample_candidates(q, px, py, ux, uy, ex, ey, ez, r, dphi, first_sample, last_sample, gap,
                      smooth_xyz: ti.template(), jet: ti.template(), label: ti.template(),
                      scratch: ti.template(), g_own: ti.template(), raw_xyz: ti.template(),
                      raw_cell_xy: ti.template(), raw_cell_start: ti.template(),
                      raw_cell_point: ti.template(), raw_x, raw_y, raw_size, raw_nx, raw_ny):
    """The candidates of every sample (g, phi, four flanks, bracket lo, hi, ridge, kind):
    the best, and the best on another flank."""
    first = ti.Vector([-ti.math.inf, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    second = first
    for j in range(first_sample, last_sample + 1):
        phi = -math.pi + j * dphi
        # a sample off every gap refines on its one fit within one gap width of arc (no
        # farther: a ridge may lie beyond), a gap's sample over its whole interval
        half = dphi
        if scratch[q, j, GAP_SLOT] == 0:
            half = ti.min(dphi, gap / r)
        lo = ti.max(phi - half, -math.pi)
        hi = ti.min(phi + half, 0.0)
        if scratch[q, j, 1] < 0:  # one flank under the sample
            one = ti.Vector([scratch[q, j, 0]] * FLANKS)
            first, second = keep_best(label, first, second, candidate_of(
                g_own[q, j], phi, one, lo, hi, 0, KIND_SMOOTH))
            continue
        flanks = ti.Vector.zero(ti.i32, FLANKS)
        count = 0
        for k in ti.static(range(FLANKS)):
            flanks[k] = scratch[q, j, 0]
            if scratch[q, j, k] >= 0:
                flanks[k] = scratch[q, j, k]
                count += 1
        kink = kink_of(smooth_xyz, jet, flanks, count)
        if kink == KINK_RIDGE:  # the lowest fit: the corner where they cross
            g = nose_on(smooth_xyz, jet, flanks, 1, px, py, ux, uy, ex, ey, ez, r, phi)
            first, second = keep_best(label, first, second, candidate_of(
                g, phi, flanks, lo, hi, 1, KIND_CORNER))
        else:
            kind = KIND_STEP if kink == KINK_STEP else KIND_SMOOTH
            # at a step the cloud's own points near the sample tell its side: where the
            # RAW_NEIGHBOURS nearest all lie on one flank, that flank alone; else all
            only = -1
            if kind == KIND_STEP:
                x, y = nose_xy(px, py, ux, uy, ex, ey, r, phi)
                only = side_of(smooth_xyz, jet, flanks, count, x, y, raw_xyz, raw_cell_xy,
                               raw_cell_start, raw_cell_point, raw_x, raw_y, raw_size, raw_nx,
                               raw_ny)
            for k in range(FLANKS):
                if k < count and (only < 0 or only == k):
                    one = ti.Vector([flanks[k]] * FLANKS)
                    g = nose_on(smooth_xyz, jet, one, 0, px, py, ux, uy, ex, ey, ez, r, phi)
                    first, second = keep_best(label, first, second, candidate_of(
                        g, phi, one, lo, hi, 0, kind))
    return first, second


@ti.func
def refined(c, px, py, ux, uy, ex, ey, ez, r, dphi, golden_steps, contact_tol,
            smooth_xyz: ti.template(), jet: ti.template(), label: ti.template(),
            cell_xy: ti.template(), cell_start: ti.template(), cell_point: ti.template(),
            origin_x, origin_y, cell_size, nx, ny, map_x, map_y, map_step, map_i0, map_j0,
            near_map: ti.template(), gap_map: ti.template()):
    """A candidate refined: golden-section search in its bracket (FIRST_GOLDEN_STEPS: it only
    finds the flanks' points nearest the contact), then again with each flank's fit from
    those points, ``golden_steps``; (g, phi, contact's point, kind)."""
    flanks = ti.Vector([ti.cast(c[2 + k], ti.i32) for k in range(FLANKS)])
    ridge = ti.cast(c[8], ti.i32)
    kind = ti.cast(c[9], ti.i32)
    lo = c[6]
    hi = c[7]
    phi = c[1]
    g = c[0]
    x = 0.0
    y = 0.0
    for attempt in range(2):
        steps = FIRST_GOLDEN_STEPS if attempt == 0 else golden_steps
        phi, g, left, right = golden_on(smooth_xyz, jet, flanks, ridge, px, py, ux, uy, ex, ey,
                                        ez, r, lo, hi, steps)
        if attempt == 1:
            phi, g = polished(smooth_xyz, jet, flanks, ridge, px, py, ux, uy, ex, ey, ez, r,
                              phi, g, lo, hi, left, right)
        x, y = nose_xy(px, py, ux, uy, ex, ey, r, phi)
        if attempt == 0:
            flanks = nearest_of_flanks(flanks, ridge, x, y, label, cell_xy, cell_start,
                                       cell_point, origin_x, origin_y, cell_size, nx, ny,
                                       map_x, map_y, map_step, map_i0, map_j0, near_map,
                                       gap_map)
            lo = ti.max(phi - 0.5 * dphi, lo)
            hi = ti.min(phi + 0.5 * dphi, hi)
    s = flanks[0]
    if ridge != 0:
        # the contact on the lowest fit; at the corner two flanks meet, elsewhere the max
        # lies on one flank
        low = ti.math.inf
        second_low = ti.math.inf
        for k in range(FLANKS):
            z = jet_height(smooth_xyz, jet, flanks[k], x, y)
            if z < low:
                if flanks[k] != s or low == ti.math.inf:
                    second_low = low
                low = z
                s = flanks[k]
            elif z < second_low and flanks[k] != s:
                second_low = z
        if second_low - low > contact_tol:
            kind = KIND_SMOOTH
    return g, phi, s, kind


@ti.func
def write_result(q, best, other, px, py, ux, uy, ex, ey, r, contact_tol,
                 smooth_xyz: ti.template(), jet: ti.template(), label: ti.template(),
                 out_height: ti.template(), out_contact: ti.template(),
                 out_kind: ti.template(), out_second: ti.template()):
    """Query q's height, contact and kind; a bridging position (the nose on two flanks at
    once within ``contact_tol``, a valley's two contacts) takes its second contact too."""
    s = ti.cast(best[2], ti.i32)
    x, y = nose_xy(px, py, ux, uy, ex, ey, r, best[1])
    out_height[q] = best[0]
    out_contact[q, 0] = x
    out_contact[q, 1] = y
    out_contact[q, 2] = jet_height(smooth_xyz, jet, s, x, y)
    out_kind[q] = ti.cast(best[3], ti.i32)
    out_second[q, 0] = ti.math.nan
    out_second[q, 1] = ti.math.nan
    out_second[q, 2] = ti.math.nan
    t = ti.cast(other[2], ti.i32)
    if (best[3] == KIND_SMOOTH and best[0] - other[0] <= contact_tol
            and label[t] != label[s]):
        out_kind[q] = KIND_BRIDGE
        x2, y2 = nose_xy(px, py, ux, uy, ex, ey, r, other[1])
        out_second[q, 0] = x2
        out_second[q, 1] = y2
        out_second[q, 2] = jet_height(smooth_xyz, jet, t, x2, y2)


@ti.kernel
def envelope_heights(query_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     smooth_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     jet: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     label: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     raw_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     raw_cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     raw_cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     raw_cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     raw_x: ti.f64, raw_y: ti.f64, raw_size: ti.f64, raw_nx: ti.i32,
                     raw_ny: ti.i32,
                     cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64,
                     nx: ti.i32, ny: ti.i32, map_x: ti.f64, map_y: ti.f64, map_step: ti.f64,
                     map_i0: ti.i32, map_j0: ti.i32,
                     near_map: ti.types.ndarray(dtype=ti.i32, ndim=2),
                     gap_map: ti.types.ndarray(dtype=ti.i32, ndim=3),
                     tool_radius: ti.f64, rake_angle_rad: ti.f64,
                     samples: ti.i32, first_sample: ti.i32, last_sample: ti.i32, gap: ti.f64,
                     contact_tol: ti.f64,
                     golden_steps: ti.i32,
                     cos_t: ti.types.ndarray(dtype=ti.f64, ndim=1),
                     sin_t: ti.types.ndarray(dtype=ti.f64, ndim=1),
                     scratch: ti.types.ndarray(dtype=ti.i32, ndim=3),
                     g_own: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     out_height: ti.types.ndarray(dtype=ti.f64, ndim=1),
                     out_contact: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     out_kind: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     out_second: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     out_kinked: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    r = tool_radius
    sin_b = ti.sin(rake_angle_rad)
    ez = ti.cos(rake_angle_rad)
    dphi = math.pi / (samples - 1)
    for q in range(query_xy.shape[0]):
        px = query_xy[q, 0]
        py = query_xy[q, 1]
        ux, uy, ex, ey = nose_frame(px, py, sin_b)
        n_kinked = flanks_under_samples(
            q, px, py, ux, uy, ex, ey, ez, r, first_sample, last_sample, cos_t, sin_t, gap,
            smooth_xyz, jet, label, scratch, g_own, cell_xy, cell_start, cell_point, origin_x,
            origin_y, cell_size, nx, ny, map_x, map_y, map_step, map_i0, map_j0, near_map,
            gap_map)
        first, second = sample_candidates(
            q, px, py, ux, uy, ex, ey, ez, r, dphi, first_sample, last_sample, gap, smooth_xyz,
            jet, label, scratch, g_own, raw_xyz, raw_cell_xy, raw_cell_start, raw_cell_point,
            raw_x, raw_y, raw_size, raw_nx, raw_ny)
        best = ti.Vector([-ti.math.inf, 0.0, 0.0, KIND_SMOOTH])  # g, phi, point, kind
        other = best
        for slot in range(2):
            c = first
            if slot == 1:
                c = second
            if c[0] > -ti.math.inf:
                g, phi, s, kind = refined(c, px, py, ux, uy, ex, ey, ez, r, dphi, golden_steps,
                                          contact_tol, smooth_xyz, jet, label, cell_xy,
                                          cell_start, cell_point, origin_x, origin_y,
                                          cell_size, nx, ny, map_x, map_y, map_step,
                                          map_i0, map_j0, near_map, gap_map)
                result = ti.Vector([g, phi, s, kind])
                if g > best[0]:
                    other = best
                    best = result
                else:
                    other = result
        write_result(q, best, other, px, py, ux, uy, ex, ey, r, contact_tol, smooth_xyz, jet,
                     label, out_height, out_contact, out_kind, out_second)
        out_kinked[q] = n_kinked


@ti.kernel
def kinked_rows(query_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                smooth_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                label: ti.types.ndarray(dtype=ti.i32, ndim=1),
                cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64,
                nx: ti.i32, ny: ti.i32, map_x: ti.f64, map_y: ti.f64, map_step: ti.f64,
                map_i0: ti.i32, map_j0: ti.i32,
                near_map: ti.types.ndarray(dtype=ti.i32, ndim=2),
                gap_map: ti.types.ndarray(dtype=ti.i32, ndim=3),
                tool_radius: ti.f64, rake_angle_rad: ti.f64,
                first_sample: ti.i32, last_sample: ti.i32, gap: ti.f64,
                cos_t: ti.types.ndarray(dtype=ti.f64, ndim=1),
                sin_t: ti.types.ndarray(dtype=ti.f64, ndim=1),
                out_kinked: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """1 where the nose arc of query q sees more than one flank, as pass 1 of
    :func:`envelope_heights` counts it (a sample in a kink's gap whose raster cell, or its
    own search, holds another flank than its nearest smooth point's: :func:`sample_flanks`),
    without the fits' heights and stopping at the first such sample: the rows that need no
    envelope are told cheaply."""
    r = tool_radius
    sin_b = ti.sin(rake_angle_rad)
    for q in range(query_xy.shape[0]):
        px = query_xy[q, 0]
        py = query_xy[q, 1]
        ux, uy, ex, ey = nose_frame(px, py, sin_b)
        kinked = 0
        j = first_sample
        while j <= last_sample and kinked == 0:
            x = px + r * (cos_t[j] * ux + sin_t[j] * ex)
            y = py + r * (cos_t[j] * uy + sin_t[j] * ey)
            _s, _in_gap, others = sample_flanks(x, y, gap, smooth_xyz, label, cell_xy,
                                                cell_start, cell_point, origin_x, origin_y,
                                                cell_size, nx, ny, map_x, map_y, map_step,
                                                map_i0, map_j0, near_map, gap_map)
            if others[0] >= 0:
                kinked = 1
            j += 1
        out_kinked[q] = kinked
