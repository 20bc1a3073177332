"""A square lattice's 21-point stencil (the 5 x 5 block less its corners): a point whose 21
nearest sit on its nodes has the cubic fit G^-1 R^T dz, G^-1 one constant matrix, so the fit
takes no moments and no solve; its nodes are read from the lattice's own index, or told from
a search's neighbours."""
import functools
import math

import taichi as ti

from ..hashgrid import INDEX_NONE, KMAX, cell_coords
from .cubic_terms import POWERS, TERMS, reciprocal_root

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
