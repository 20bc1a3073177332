"""``flank_jets``: at every point the cubic least-squares fit of its k nearest points in XY
(z - z_i a cubic in dx, dy about the point, its 10 coefficients in mm) and the fit's RMS
residual. A fit whose points straddle a slope kink or a step leaves a residual of the kink's
size; the points whose fits stay small are *smooth*, and each of their fits lies on one
flank. On a height map the stencil's exact fit (:mod:`.stencil`) replaces the solve."""
import taichi as ti

from ..hashgrid import INDEX_NONE, KMAX, nearest_neighbours_after
from .cubic_terms import DEGREE_OF, MOMENT_OF, TERMS, reciprocal_root, solve_terms
from .stencil import (
    SQRT5,
    STENCIL_POINTS,
    stencil_fit,
    stencil_neighbours,
    stencil_slots_gathered,
    stencil_slots_searched,
)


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
