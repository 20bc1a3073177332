"""The nose's no-gouge envelope over one-sided local fits (a drop cutter), one query a thread.

``flank_jets``: at every point the cubic least-squares fit of its k nearest points in XY
(z - z_i a cubic in dx, dy about the point, its 10 coefficients in mm) and the fit's
RMS residual. A fit whose points straddle a slope kink or a step leaves a residual of the kink's
size; the points whose fits stay small are *smooth*, and each of their fits lies on one flank.
On a height map (a square lattice) a point's 21 nearest are the 5 x 5 stencil less its
corners, whose normal matrix G is one constant: such a point's fit is G^-1 R^T dz, its
neighbours checked one by one, with no moments and no solve.

``envelope_heights``: at query p the nose is the circle of radius r about the tool center in
the rake plane of C = -theta(p) (u the radial unit vector, e2 = (-sin b sin t, sin b cos t,
cos b)); its height is the largest g(phi) = f(p + r cos(phi) u + r sin(phi) e2_xy)
- r sin(phi) cos(b) over the samples of the lower half circle the nose can touch
[first_sample, last_sample]. Pass 1 (:func:`flanks_under_samples`): the surface under a
sample is the fit of the nearest smooth point (a raster looks it up); a sample farther than
``gap`` from it lies in a kink's gap and also takes the nearest smooth point of each other
flank (another label; up to four flanks, its neighbouring samples' included), which its
raster cell keeps (:func:`gap_flank_map`, searched once per cell near a gap). Candidates
(:func:`sample_candidates`): one flank, its fit; a ridge (every pair of flanks one), the
lowest fit, so its corner is exact; a valley, each fit (the highest is the surface); a step,
the flank the cloud's own nearest points lie on, or every fit where they are split (the tool
stays above both levels: material may stay within a spacing of the wall, it never gouges).
The best candidate and the best on another flank are refined by golden-section search, then
again on each flank's fit nearest the contact, made exact at a ridge's corner by the
Illinois method (:func:`refined`, :func:`polished`); two within ``contact_tol``
on two flanks are a bridging position (:func:`write_result`). NumPy twin:
:func:`tpkern.testing.reference.envelope_heights_numpy`.
"""
import functools
import math

import taichi as ti

from .hashgrid import (
    INDEX_NONE,
    KMAX,
    cell_coords,
    grown,
    nearest_neighbours,
    nearest_neighbours_after,
    nearest_side,
)
from .offset import nose_frame

MAX_SAMPLES = 512   # nose angles per query (the scratch rows' length)
GAP_NEIGHBOURS = 16  # smooth points a gap's sample searches for the other flanks
OTHER_FLANKS = 3     # ... keeping up to this many (four cells meet at a square lattice's corner)
FLANKS = OTHER_FLANKS + 1
RAW_NEIGHBOURS = 4   # cloud points that tell a step's side
MAP_RINGS = 8        # the raster's searches stop this many index cells out
GAP_SLOT = OTHER_FLANKS + 1  # scratch: nearest smooth point, other flanks, in a gap (1) or not
FIRST_GOLDEN_STEPS = 10  # the first refinement's: the contact to 1 % of its bracket
CROSSING_STEPS = 4   # Illinois steps to a ridge's corner, from a bracket of ~1e-5 mm
GAP_UNKNOWN = -2     # a raster cell far from every gap: its samples' other flanks not looked up
KIND_SMOOTH, KIND_CORNER, KIND_STEP, KIND_BRIDGE = 0, 1, 2, 3   # where the contact lies
KINK_VALLEY, KINK_RIDGE, KINK_STEP = 0, 1, 2
TERMS = 10           # cubic in dx, dy
DEGREE_OF = (0, 1, 1, 2, 2, 2, 3, 3, 3, 3)
POWERS = [(d - e, e) for d in range(4) for e in range(d + 1)]  # term t is u^a v^b
# normal matrix entry (s, t): the moment of u^(a_s + a_t) v^(b_s + b_t), the moments of
# degree D sitting from D (D + 1) / 2 on (as the terms)
MOMENT_OF = [[(a + c + b + d) * (a + c + b + d + 1) // 2 + b + d for c, d in POWERS]
             for a, b in POWERS]


# a square lattice's 21-point stencil (5 x 5 less its corners, offsets in spacings) and its
# cubic rows, exact integers
STENCIL = [(dx, dy) for dy in range(-2, 3) for dx in range(-2, 3) if abs(dx) + abs(dy) < 4]
STENCIL_ROWS = [[dx ** a * dy ** b for a, b in POWERS] for dx, dy in STENCIL]
STENCIL_POINTS = 21  # JET_NEIGHBOURS on a square lattice


@functools.cache
def stencil_gram_inverse() -> list:
    """The inverse of the cubic fit's normal matrix G over the stencil, exact in rationals
    and rounded once: a point whose 21 nearest are the stencil has the coefficients
    G^-1 R^T dz, with no moments and no solve. Computed when a kernel first needs it (9 ms),
    not at import."""
    from fractions import Fraction

    gram = [[Fraction(sum(r[s] * r[t] for r in STENCIL_ROWS)) for t in range(TERMS)]
            for s in range(TERMS)]
    inverse = [[Fraction(int(s == t)) for t in range(TERMS)] for s in range(TERMS)]
    for col in range(TERMS):  # Gauss-Jordan, exact (the Gram matrix is nonsingular)
        pivot = next(r for r in range(col, TERMS) if gram[r][col] != 0)
        gram[col], gram[pivot] = gram[pivot], gram[col]
        inverse[col], inverse[pivot] = inverse[pivot], inverse[col]
        scale = gram[col][col]
        gram[col] = [v / scale for v in gram[col]]
        inverse[col] = [v / scale for v in inverse[col]]
        for r in range(TERMS):
            if r != col and gram[r][col] != 0:
                f = gram[r][col]
                gram[r] = [a - f * b for a, b in zip(gram[r], gram[col])]
                inverse[r] = [a - f * b for a, b in zip(inverse[r], inverse[col])]
    return [[float(v) for v in row] for row in inverse]


LATTICE_TOL = 1e-9  # spacings: a neighbour farther off its node leaves the fit to the solve
SQRT5 = math.sqrt(5.0)  # the stencil's farthest offsets (1, 2) lie sqrt(5) spacings out


@ti.func
def cubic_row(u: ti.f64, v: ti.f64):
    return ti.Vector([1.0, u, v, u * u, u * v, v * v, u * u * u, u * u * v, u * v * v,
                      v * v * v])


@ti.func
def solve_terms(a, b):
    """x with a x = b for the symmetric positive definite TERMS x TERMS normal equations:
    Cholesky, unrolled (no pivoting needed: a is a Gram matrix of independent columns), each
    pivot's reciprocal taken once (a division costs several multiplications)."""
    low = ti.Matrix.zero(ti.f64, TERMS, TERMS)
    inv = ti.Vector.zero(ti.f64, TERMS)
    for j in ti.static(range(TERMS)):
        d = a[j, j]
        for k in ti.static(range(j)):
            d -= low[j, k] * low[j, k]
        low[j, j] = ti.sqrt(ti.max(d, 1e-300))
        inv[j] = 1.0 / low[j, j]
        for i in ti.static(range(j + 1, TERMS)):
            v = a[i, j]
            for k in ti.static(range(j)):
                v -= low[i, k] * low[j, k]
            low[i, j] = v * inv[j]
    y = ti.Vector.zero(ti.f64, TERMS)
    for i in ti.static(range(TERMS)):
        v = b[i]
        for k in ti.static(range(i)):
            v -= low[i, k] * y[k]
        y[i] = v * inv[i]
    x = ti.Vector.zero(ti.f64, TERMS)
    for step in ti.static(range(TERMS)):
        i = ti.static(TERMS - 1 - step)
        v = y[i]
        for k in ti.static(range(i + 1, TERMS)):
            v -= low[k, i] * x[k]
        x[i] = v * inv[i]
    return x


@ti.func
def stencil_slots_searched(idx, n, point_xyz: ti.template(), qx, qy, inv_scale):
    """Where a point's n nearest (as the search found them) lie on the 21-point stencil of
    a square lattice, the spacing the 21st distance / sqrt(5): each node's point, in a
    5 x 5 block (slot (v + 2) * 5 + u + 2), and whether all 21 nodes have one."""
    inv_h = SQRT5 * inv_scale
    on = n == STENCIL_POINTS
    seen = 0  # the nodes of the 5 x 5 block taken, a bit each
    node_point = ti.Vector.zero(ti.i32, 25)
    for m in range(n):
        if not on:
            break
        j = idx[m]
        u = ti.floor((point_xyz[j, 0] - qx) * inv_h + 0.5)  # floor: one instruction
        v = ti.floor((point_xyz[j, 1] - qy) * inv_h + 0.5)
        # written so that NaN fails, and the node is cast only once it is in the block
        if not (ti.abs(u) <= 2.0 and ti.abs(v) <= 2.0 and ti.abs(u) + ti.abs(v) <= 3.0):
            on = False
        else:
            slot = ti.cast(v, ti.i32) * 5 + ti.cast(u, ti.i32) + 12
            if seen & (1 << slot):
                on = False  # two points on one node
            else:
                seen |= 1 << slot
                node_point[slot] = j
    return on, node_point


@ti.func
def stencil_slots_gathered(qx, qy, cell_start: ti.template(), cell_point: ti.template(),
                           origin_x, origin_y, cell_size, nx, ny):
    """The same from a lattice's own cell index (a cell a node, see
    :func:`tpkern.method.neighbours.lattice_index`): the 21 stencil cells' points, read
    without a search, and whether every one of those cells holds exactly one point."""
    hx, hy = cell_coords(qx, qy, origin_x, origin_y, cell_size, nx, ny)
    on = hx >= 2 and hx < nx - 2 and hy >= 2 and hy < ny - 2
    node_point = ti.Vector.zero(ti.i32, 25)
    if on:
        for t in ti.static(range(STENCIL_POINTS)):
            du, dv = ti.static(STENCIL[t][0], STENCIL[t][1])
            c = (hy + dv) * nx + hx + du
            s = cell_start[c]
            if cell_start[c + 1] - s != 1:
                on = False  # a hole or a node twice (an empty cell's start may be N)
            else:
                node_point[(dv + 2) * 5 + du + 2] = cell_point[s]
    return on, node_point


@ti.func
def stencil_fit(node_point, point_xyz: ti.template(), qx, qy, z0):
    """The fit of a point from its 21 stencil nodes' points (``node_point``, from either
    function above), every one within LATTICE_TOL spacings of its node, the spacing the
    farthest one's distance / sqrt(5): (True, the coefficients in spacings, R^T dz,
    sum dz^2, the steepest chord squared, 1 / the farthest distance). Everything is taken
    from the points themselves, node by node in the stencil's order, in this one function,
    so the nodes read from a lattice's index and the nodes a tile searched give the same
    bits. (False, ...) where a point lies off its node: the caller solves its normal
    equations. The offsets are small integers, so R^T holds exact powers, and the
    coefficients are G^-1 R^T dz with the stencil's constant G^-1."""
    d2 = ti.Vector.zero(ti.f64, STENCIL_POINTS)
    farthest = 0.0
    for t in ti.static(range(STENCIL_POINTS)):
        j = node_point[ti.static((STENCIL[t][1] + 2) * 5 + STENCIL[t][0] + 2)]
        ex = point_xyz[j, 0] - qx
        ey = point_xyz[j, 1] - qy
        d2[t] = ex * ex + ey * ey
        farthest = ti.max(farthest, d2[t])
    inv_scale = reciprocal_root(farthest)
    inv_h = SQRT5 * inv_scale
    on = True
    b = ti.Vector.zero(ti.f64, TERMS)
    dz2 = 0.0
    steepest = 0.0
    for t in ti.static(range(STENCIL_POINTS)):
        du, dv = ti.static(STENCIL[t][0], STENCIL[t][1])
        j = node_point[ti.static((dv + 2) * 5 + du + 2)]
        if not (ti.abs((point_xyz[j, 0] - qx) * inv_h - du) <= LATTICE_TOL
                and ti.abs((point_xyz[j, 1] - qy) * inv_h - dv) <= LATTICE_TOL):
            on = False  # (NaN fails too)
        dz = point_xyz[j, 2] - z0
        for e in ti.static(range(TERMS)):
            if ti.static(STENCIL_ROWS[t][e] != 0):
                b[e] += STENCIL_ROWS[t][e] * dz
        dz2 += dz * dz
        if ti.static(du != 0 or dv != 0):
            steepest = ti.max(steepest, dz * dz / d2[t])
    c = ti.Vector.zero(ti.f64, TERMS)
    inverse = ti.static(stencil_gram_inverse())
    for t in ti.static(range(TERMS)):
        for e in ti.static(range(TERMS)):
            if ti.static(inverse[t][e] != 0.0):
                c[t] += inverse[t][e] * b[e]
    return on, c, b, dz2, steepest, inv_scale


@ti.func
def stencil_neighbours(node_point, point_xyz: ti.template(), qx, qy):
    """The stencil's points as a neighbour list for the solve (the point itself first)."""
    idx = ti.Vector([INDEX_NONE] * KMAX, dt=ti.i32)
    d2 = ti.Vector([0.0] * KMAX, dt=ti.f64)
    order = ti.static([t for t in range(STENCIL_POINTS) if STENCIL[t] == (0, 0)]
                      + [t for t in range(STENCIL_POINTS) if STENCIL[t] != (0, 0)])
    for m in ti.static(range(STENCIL_POINTS)):
        du, dv = ti.static(STENCIL[order[m]][0], STENCIL[order[m]][1])
        j = node_point[ti.static((dv + 2) * 5 + du + 2)]
        ex = point_xyz[j, 0] - qx
        ey = point_xyz[j, 1] - qy
        idx[m] = j
        d2[m] = ex * ex + ey * ey
    return idx, d2


@ti.func
def reciprocal_root(d2):
    """1 / the 21st distance, from its square: every route takes it from here, the same bits."""
    return 1.0 / ti.sqrt(ti.max(d2, 1e-300))


@ti.func
def solved_fit(idx, d2, n, point_xyz: ti.template(), qx, qy, z0, inv_scale):
    """The cubic fit of the n neighbours ``idx`` in offsets over the 21st distance (its
    reciprocal ``inv_scale``): the normal equations from their 28 moments, solved by
    Cholesky; (the coefficients, the right side, sum dz^2, the steepest chord squared)."""
    moment = ti.Vector.zero(ti.f64, 28)
    b = ti.Vector.zero(ti.f64, TERMS)
    dz2 = 0.0
    steepest = 0.0
    for m in range(n):
        j = idx[m]
        u = (point_xyz[j, 0] - qx) * inv_scale
        v = (point_xyz[j, 1] - qy) * inv_scale
        dz = point_xyz[j, 2] - z0
        up = ti.Vector.one(ti.f64, 7)
        vp = ti.Vector.one(ti.f64, 7)
        for e in ti.static(range(1, 7)):
            up[e] = up[e - 1] * u
            vp[e] = vp[e - 1] * v
        for d in ti.static(range(7)):
            for e in ti.static(range(d + 1)):
                moment[d * (d + 1) // 2 + e] += up[d - e] * vp[e]
        for d in ti.static(range(4)):
            for e in ti.static(range(d + 1)):
                b[d * (d + 1) // 2 + e] += dz * up[d - e] * vp[e]
        dz2 += dz * dz
        if m > 0:  # squared: one square root per point, not per neighbour
            steepest = ti.max(steepest, dz * dz / d2[m])
    a = ti.Matrix.zero(ti.f64, TERMS, TERMS)
    for row in ti.static(range(TERMS)):  # the lower triangle: all Cholesky reads
        for col in ti.static(range(row + 1)):
            a[row, col] = moment[MOMENT_OF[row][col]]
    c = solve_terms(a, b)
    return c, b, dz2, steepest


@ti.kernel
def flank_jets(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2), k: ti.i32,
               cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
               cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
               cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
               origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64, nx: ti.i32, ny: ti.i32,
               known: ti.types.ndarray(dtype=ti.i32, ndim=2),
               jet: ti.types.ndarray(dtype=ti.f64, ndim=2),
               residual: ti.types.ndarray(dtype=ti.f64, ndim=1),
               chord: ti.types.ndarray(dtype=ti.f64, ndim=1),
               on_lattice: ti.types.ndarray(dtype=ti.i8, ndim=1), lattice: ti.i32):
    """Per point: its cubic fit, the fit's RMS residual and the steepest chord to one of its
    neighbours (|dz| / |dxy|: a step's wall, which no normal shows). ``known`` (N, m): each
    point's m <= k nearest, found before (the normals'), or (1, 0): none. A point whose 21
    nearest are a square lattice's stencil takes the stencil's exact fit
    (:func:`stencil_fit`; ``on_lattice`` 1), any other solves its normal equations (0).
    ``lattice`` 1: the index is the lattice's own (a cell a node,
    :func:`tpkern.method.neighbours.lattice_index`), so the stencil's cells are read, not
    searched, wherever each holds one point."""
    for s in range(cell_point.shape[0]):
        q = cell_point[s]  # in cell order, whatever order the cloud came in (cache)
        qx = point_xyz[q, 0]
        qy = point_xyz[q, 1]
        z0 = point_xyz[q, 2]
        nodes = False  # the 21 stencil nodes' points known
        node_point = ti.Vector.zero(ti.i32, 25)
        if lattice and k == STENCIL_POINTS:  # read from the lattice's index: no search
            nodes, node_point = stencil_slots_gathered(qx, qy, cell_start, cell_point,
                                                       origin_x, origin_y, cell_size, nx, ny)
        gathered = nodes
        idx = ti.Vector([INDEX_NONE] * KMAX, dt=ti.i32)
        d2 = ti.Vector([1.0] * KMAX, dt=ti.f64)
        n = STENCIL_POINTS
        if not gathered:
            idx, d2, n = nearest_neighbours_after(q, known, point_xyz, k, cell_xy, cell_start,
                                                  cell_point, origin_x, origin_y, cell_size,
                                                  nx, ny)
            nodes, node_point = stencil_slots_searched(idx, n, point_xyz, qx, qy,
                                                       reciprocal_root(d2[n - 1]))
        on = False
        c = ti.Vector.zero(ti.f64, TERMS)
        b = ti.Vector.zero(ti.f64, TERMS)
        dz2 = 0.0
        steepest = 0.0
        inv_scale = 1.0
        if nodes:
            on, c, b, dz2, steepest, inv_scale = stencil_fit(node_point, point_xyz, qx, qy, z0)
        inv_unit = SQRT5 * inv_scale  # the lattice's spacing
        if not on:
            if gathered:  # a node's point off it (lattice_index's slack makes this rare)
                idx, d2 = stencil_neighbours(node_point, point_xyz, qx, qy)
            inv_scale = reciprocal_root(d2[n - 1])  # multiplied, not divided, in the fit
            inv_unit = inv_scale  # offsets in units of the 21st distance
            c, b, dz2, steepest = solved_fit(idx, d2, n, point_xyz, qx, qy, z0, inv_scale)
        # the least-squares residual: sum dz^2 - c . b (A c = b)
        residual[q] = ti.sqrt(ti.max(dz2 - c.dot(b), 0.0) / n)
        chord[q] = ti.sqrt(steepest)
        on_lattice[q] = ti.cast(on, ti.i8)
        for t in ti.static(range(TERMS)):
            jet[q, t] = c[t] * inv_unit ** DEGREE_OF[t]


@ti.func
def nearest_one(qx: ti.f64, qy: ti.f64, cell_xy: ti.template(), cell_start: ti.template(),
                cell_point: ti.template(), origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64,
                nx: ti.i32, ny: ti.i32, rings: ti.i32):
    """The nearest indexed point of (qx, qy) and its squared distance: the search of
    :func:`.hashgrid.nearest_neighbours` for k = 1, without its k-long lists, its block
    growing at most ``rings`` cells beyond the home cell (0: no limit); (INDEX_NONE, inf)
    where that block cannot tell."""
    best_d2 = ti.math.inf
    best_i = INDEX_NONE
    hx, hy = cell_coords(qx, qy, origin_x, origin_y, cell_size, nx, ny)
    x0, x1 = ti.max(hx - 1, 0), ti.min(hx + 1, nx - 1)
    y0, y1 = ti.max(hy - 1, 0), ti.min(hy + 1, ny - 1)
    xa, xb, ya, yb = x0, x1, y0, y1
    searching = True
    while searching:
        for iy in range(ya, yb + 1):
            for s in range(cell_start[iy * nx + xa], cell_start[iy * nx + xb + 1]):
                ex = cell_xy[s, 0] - qx
                ey = cell_xy[s, 1] - qy
                d2 = ex * ex + ey * ey
                j = cell_point[s]
                if d2 < best_d2 or (d2 == best_d2 and j < best_i):
                    best_d2 = d2
                    best_i = j
        side, gap = nearest_side(qx, qy, x0, x1, y0, y1, origin_x, origin_y, cell_size, nx, ny)
        if side < 0 or best_d2 < gap * gap:
            searching = False
        else:
            x0, x1, y0, y1, xa, xb, ya, yb = grown(side, x0, x1, y0, y1)
            if rings > 0 and (x0 < hx - rings or x1 > hx + rings or y0 < hy - rings
                              or y1 > hy + rings):
                searching = False  # stopped short: what it holds may not be the nearest
                best_i = INDEX_NONE
                best_d2 = ti.math.inf
    return best_i, best_d2


@ti.kernel
def nearest_map(origin_x: ti.f64, origin_y: ti.f64, step: ti.f64, i0: ti.i32, j0: ti.i32,
                gap: ti.f64, cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                index_x: ti.f64, index_y: ti.f64, cell_size: ti.f64, nx: ti.i32, ny: ti.i32,
                filled: ti.types.ndarray(dtype=ti.i32, ndim=2),
                out: ti.types.ndarray(dtype=ti.i32, ndim=2),
                covered: ti.types.ndarray(dtype=ti.i8, ndim=2)):
    """out[i, j]: the smooth point nearest the centre of raster cell (i0 + i, j0 + j) (rows
    in y; a tile's part of the cloud's raster starts at (i0, j0)); -1 where none lies within
    MAP_RINGS cells of the index (the sample then searches). covered[i, j]: 1 where that
    point lies within ``gap`` of the centre. ``filled`` (ny + 1, nx + 1): the index cells'
    summed-area table of points, which tells an empty block (off the cloud) at once."""
    for i, j in out:
        x = origin_x + (j0 + j + 0.5) * step
        y = origin_y + (i0 + i + 0.5) * step
        hx, hy = cell_coords(x, y, index_x, index_y, cell_size, nx, ny)
        lo_x = ti.max(hx - MAP_RINGS, 0)
        hi_x = ti.min(hx + MAP_RINGS, nx - 1) + 1
        lo_y = ti.max(hy - MAP_RINGS, 0)
        hi_y = ti.min(hy + MAP_RINGS, ny - 1) + 1
        s = INDEX_NONE
        d2 = ti.math.inf
        if (filled[hi_y, hi_x] - filled[lo_y, hi_x] - filled[hi_y, lo_x]
                + filled[lo_y, lo_x]) > 0:
            s, d2 = nearest_one(x, y, cell_xy, cell_start, cell_point, index_x, index_y,
                                cell_size, nx, ny, MAP_RINGS)
        out[i, j] = -1 if s == INDEX_NONE else s
        covered[i, j] = ti.cast(1 if d2 <= gap * gap else 0, ti.i8)


@ti.func
def other_flanks(near, n, own, label: ti.template()):
    """The first smooth point of each flank other than ``own``'s (another label) among
    near[:n], nearest first, up to OTHER_FLANKS; -1 in the slots left."""
    others = ti.Vector([-1] * OTHER_FLANKS, dt=ti.i32)
    filled = 0
    for m in range(n):
        t = near[m]
        new = label[t] != label[own]
        for slot in range(OTHER_FLANKS):
            if slot < filled:
                if label[others[slot]] == label[t]:
                    new = False
        if new and filled < OTHER_FLANKS:
            others[filled] = t
            filled += 1
    return others


@ti.kernel
def gap_flank_map(origin_x: ti.f64, origin_y: ti.f64, step: ti.f64, i0: ti.i32, j0: ti.i32,
                  label: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                  cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  index_x: ti.f64, index_y: ti.f64, cell_size: ti.f64, nx: ti.i32, ny: ti.i32,
                  near_map: ti.types.ndarray(dtype=ti.i32, ndim=2),
                  covered: ti.types.ndarray(dtype=ti.i8, ndim=2),
                  out: ti.types.ndarray(dtype=ti.i32, ndim=3)):
    """out[i, j, :]: at a raster cell in or next to a kink's gap (it or one of its 8
    neighbours not ``covered``), the nearest smooth point of each other flank than its own
    nearest's (another label) among the GAP_NEIGHBOURS nearest its centre, nearest first, and
    -1 in the slots left; GAP_UNKNOWN in slot 0 at the other cells. A nose sample in a gap
    takes them instead of searching: the gaps are a few per cent of the raster, and every
    nose arc over a kink crosses them."""
    for i, j in near_map:
        for slot in ti.static(range(OTHER_FLANKS)):
            out[i, j, slot] = -1
        near_gap = False
        for di, dj in ti.static(ti.ndrange((-1, 2), (-1, 2))):
            if 0 <= i + di < covered.shape[0] and 0 <= j + dj < covered.shape[1]:
                if covered[i + di, j + dj] == 0:
                    near_gap = True
        own = near_map[i, j]
        if not near_gap or own < 0:
            out[i, j, 0] = GAP_UNKNOWN
        else:
            near, _d2, n = nearest_neighbours(
                origin_x + (j0 + j + 0.5) * step, origin_y + (i0 + i + 0.5) * step,
                GAP_NEIGHBOURS, cell_xy, cell_start, cell_point, index_x, index_y, cell_size,
                nx, ny)
            others = other_flanks(near, n, own, label)
            for slot in ti.static(range(OTHER_FLANKS)):
                out[i, j, slot] = others[slot]


@ti.func
def sample_flanks(x, y, gap, smooth_xyz: ti.template(), label: ti.template(),
                  cell_xy: ti.template(), cell_start: ti.template(), cell_point: ti.template(),
                  origin_x, origin_y, cell_size, nx, ny, map_x, map_y, map_step, map_i0,
                  map_j0, near_map: ti.template(), gap_map: ti.template()):
    """What lies under a nose sample at (x, y): the nearest smooth point of its raster cell
    (searched where the raster holds none), whether the sample lies in a kink's gap (farther
    than ``gap`` from that point) and there the other flanks' nearest smooth points (-1:
    none): the raster cell's (:func:`gap_flank_map`), or searched at the sample where the
    cell has none."""
    i = ti.cast(ti.floor((y - map_y) / map_step), ti.i32) - map_i0
    j = ti.cast(ti.floor((x - map_x) / map_step), ti.i32) - map_j0
    s = -1
    if 0 <= i < near_map.shape[0] and 0 <= j < near_map.shape[1]:
        s = near_map[i, j]
    mapped = s >= 0
    if not mapped:
        s, _d2 = nearest_one(x, y, cell_xy, cell_start, cell_point, origin_x, origin_y,
                             cell_size, nx, ny, 0)
    others = ti.Vector([-1] * OTHER_FLANKS, dt=ti.i32)
    in_gap = 0
    if (smooth_xyz[s, 0] - x) ** 2 + (smooth_xyz[s, 1] - y) ** 2 > gap * gap:
        in_gap = 1
        if mapped and gap_map[i, j, 0] != GAP_UNKNOWN:
            for slot in ti.static(range(OTHER_FLANKS)):
                others[slot] = gap_map[i, j, slot]
        else:
            near, _dn, n = nearest_neighbours(x, y, GAP_NEIGHBOURS, cell_xy, cell_start,
                                              cell_point, origin_x, origin_y, cell_size,
                                              nx, ny)
            others = other_flanks(near, n, s, label)
    return s, in_gap, others


@ti.func
def mapped_nearest(x, y, origin_x, origin_y, step, map_i0, map_j0, near_map: ti.template(),
                   cell_xy: ti.template(), cell_start: ti.template(), cell_point: ti.template(),
                   index_x, index_y, cell_size, nx, ny):
    """The smooth point nearest the raster cell of (x, y) (a search where the raster ends)
    and its squared distance to (x, y): within half a raster diagonal of the nearest."""
    i = ti.cast(ti.floor((y - origin_y) / step), ti.i32) - map_i0
    j = ti.cast(ti.floor((x - origin_x) / step), ti.i32) - map_j0
    s = -1
    if 0 <= i < near_map.shape[0] and 0 <= j < near_map.shape[1]:
        s = near_map[i, j]
    if s < 0:
        s, _d2 = nearest_one(x, y, cell_xy, cell_start, cell_point, index_x, index_y,
                             cell_size, nx, ny, 0)
    return s


@ti.func
def jet_height(smooth_xyz: ti.template(), jet: ti.template(), s: ti.i32, x: ti.f64, y: ti.f64):
    dx = x - smooth_xyz[s, 0]
    dy = y - smooth_xyz[s, 1]
    row = cubic_row(dx, dy)
    z = smooth_xyz[s, 2]
    fit = ti.cast(smooth_xyz[s, 3], ti.i32)  # the point's row in the cloud, and its fit's
    for t in ti.static(range(TERMS)):
        z += jet[fit, t] * row[t]
    return z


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
def nearest_of_flanks(flanks, ridge, x, y, label: ti.template(), cell_xy: ti.template(),
                      cell_start: ti.template(), cell_point: ti.template(), origin_x, origin_y,
                      cell_size, nx, ny, map_x, map_y, map_step, map_i0, map_j0,
                      near_map: ti.template(), gap_map: ti.template()):
    """Each flank's smooth point nearest (x, y): at a ridge among the GAP_NEIGHBOURS nearest
    (those of its raster cell's centre where :func:`gap_flank_map` kept them; a flank
    without one keeps its point), else the raster's nearest where it is of the same flank."""
    closer = flanks
    i = ti.cast(ti.floor((y - map_y) / map_step), ti.i32) - map_i0
    j = ti.cast(ti.floor((x - map_x) / map_step), ti.i32) - map_j0
    kept = False
    if 0 <= i < near_map.shape[0] and 0 <= j < near_map.shape[1]:
        kept = near_map[i, j] >= 0 and gap_map[i, j, 0] != GAP_UNKNOWN
    if ridge != 0 and kept:
        for k in ti.static(range(FLANKS)):
            found = False
            for slot in ti.static(range(FLANKS)):
                t = near_map[i, j]
                if ti.static(slot > 0):
                    t = gap_map[i, j, slot - 1]
                if not found and t >= 0:
                    if label[t] == label[flanks[k]]:
                        closer[k] = t
                        found = True
    elif ridge != 0:
        near, _d2, n = nearest_neighbours(x, y, GAP_NEIGHBOURS, cell_xy, cell_start,
                                          cell_point, origin_x, origin_y, cell_size, nx, ny)
        for k in ti.static(range(FLANKS)):
            found = False
            for m in range(n):
                if not found and label[near[m]] == label[flanks[k]]:
                    closer[k] = near[m]
                    found = True
    else:
        s = mapped_nearest(x, y, map_x, map_y, map_step, map_i0, map_j0, near_map, cell_xy,
                           cell_start, cell_point, origin_x, origin_y, cell_size, nx, ny)
        if label[s] == label[flanks[0]]:
            closer = ti.Vector([s] * FLANKS)
    return closer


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
