"""Local polynomial regression of heights on a lattice of fit centers, and its blend at points.

``moments_kernel(degree)``: for every fit center the kernel sums, over the points within
radius R, the biweight w = (1 - d^2 / R^2)^2 times the monomials u^a v^b with a + b <= 2p (the
entries of the normal matrix of a degree-p fit are these moments) and w (z - z0) u^a v^b with
a + b <= p (its right-hand side); u, v are the offsets over R from the disc's weighted
centroid (the weights stay centred on the fit center) and z0 the height of the first point
found in the disc, so the sums stay well scaled and a disc cut by an edge well conditioned.
``solve_kernel(degree)`` assembles each center's normal equations from its moments (15 x 15
for p = 4, 28 x 28 for p = 6; one per node, ~27,000 at 1E6 points) and solves them by
Cholesky factorisation (the matrix is symmetric positive definite; the moments are taken
about the disc's centroid, which keeps it well conditioned).

``blend_kernel(degree)``: every point's height is the blend of the fitted polynomials of the
3 x 3 lattice centers around it, each evaluated at the point, weighted by the tensor-product
quadratic B-spline of the point's lattice coordinates (a C1 partition of unity, so the blend
is exact wherever every fit is).

One kernel of each is compiled per degree. Reference: LOESS (Cleveland & Devlin 1988) with a
fixed bandwidth, evaluated on a lattice and blended (Cleveland & Grosse 1991); the NumPy twins
are :func:`tpkern.testing.reference.local_polynomial_numpy` and
:func:`tpkern.testing.reference.lattice_blend_numpy`.
"""
from functools import cache

import taichi as ti

from .hashgrid import cell_coords

PIVOT_FLOOR = 1e-14  # a Cholesky pivot below this fraction of its diagonal: singular


def exponents(degree: int) -> list[tuple[int, int]]:
    """(a, b) of the monomials u^a v^b of total degree <= ``degree``, by degree."""
    return [(d - b, b) for d in range(degree + 1) for b in range(d + 1)]


@ti.func
def disc_centroid(qx: ti.f64, qy: ti.f64, radius: ti.f64, x0: ti.i32, y0: ti.i32, x1: ti.i32,
                  y1: ti.i32, point_xyz: ti.template(), cell_xy: ti.template(),
                  cell_start: ti.template(), cell_point: ti.template(), nx: ti.i32):
    """The biweight-weighted centroid of the points within ``radius`` of (qx, qy) (offsets
    over R; the cells x0..x1, y0..y1 hold them all), how many there are, and the height of
    the first one found."""
    sw, swu, swv = 0.0, 0.0, 0.0
    count = 0
    z0 = 0.0
    for cy in range(y0, y1 + 1):  # a row's cells lie side by side: one span of points
        for slot in range(cell_start[cy * nx + x0], cell_start[cy * nx + x1 + 1]):
            u = (cell_xy[slot, 0] - qx) / radius
            v = (cell_xy[slot, 1] - qy) / radius
            r2 = u * u + v * v
            if r2 < 1.0:
                w = (1.0 - r2) * (1.0 - r2)
                if count == 0:
                    z0 = point_xyz[cell_point[slot], 2]
                sw += w
                swu += w * u
                swv += w * v
                count += 1
    return swu / ti.max(sw, 1e-300), swv / ti.max(sw, 1e-300), count, z0


@cache
def moments_kernel(degree: int):
    """The moments kernel for fits of this degree (compiled once per degree)."""
    n_moments, n_terms, top = len(exponents(2 * degree)), len(exponents(degree)), 2 * degree

    @ti.kernel
    def polynomial_moments(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                           center_xy: ti.types.ndarray(dtype=ti.f64, ndim=2), radius: ti.f64,
                           cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                           cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                           cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                           origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64,
                           nx: ti.i32, ny: ti.i32,
                           moments: ti.types.ndarray(dtype=ti.f64, ndim=2),
                           rhs: ti.types.ndarray(dtype=ti.f64, ndim=2),
                           point_count: ti.types.ndarray(dtype=ti.i32, ndim=1),
                           point_offset: ti.types.ndarray(dtype=ti.f64, ndim=1),
                           expansion: ti.types.ndarray(dtype=ti.f64, ndim=2)):
        """Moments and right-hand sides of every center's fit, how many points it used, how
        far their weighted centroid lies from the center in units of R (near 0 inside,
        large where the disc is cut by an edge), and the expansion point (x, y, z0): the
        monomials are of the offsets from that centroid, which keeps a cut disc's normal
        equations well conditioned."""
        for q in range(center_xy.shape[0]):
            qx = center_xy[q, 0]
            qy = center_xy[q, 1]
            x0, y0 = cell_coords(qx - radius, qy - radius, origin_x, origin_y, cell_size, nx, ny)
            x1, y1 = cell_coords(qx + radius, qy + radius, origin_x, origin_y, cell_size, nx, ny)
            mu, mv, count, z0 = disc_centroid(qx, qy, radius, x0, y0, x1, y1, point_xyz,
                                              cell_xy, cell_start, cell_point, nx)
            m = ti.Vector.zero(ti.f64, n_moments)
            r = ti.Vector.zero(ti.f64, n_terms)
            for cy in range(y0, y1 + 1):  # a row's cells: one span of points
                for slot in range(cell_start[cy * nx + x0], cell_start[cy * nx + x1 + 1]):
                    u = (cell_xy[slot, 0] - qx) / radius
                    v = (cell_xy[slot, 1] - qy) / radius
                    r2 = u * u + v * v
                    if r2 < 1.0:
                        w = (1.0 - r2) * (1.0 - r2)
                        dz = point_xyz[cell_point[slot], 2] - z0
                        up = ti.Vector.one(ti.f64, top + 1)
                        vp = ti.Vector.one(ti.f64, top + 1)
                        for a in ti.static(range(1, top + 1)):
                            up[a] = up[a - 1] * (u - mu)
                            vp[a] = vp[a - 1] * (v - mv)
                        # term (d - b, b) sits at d (d + 1) / 2 + b (see exponents)
                        for d in ti.static(range(top + 1)):
                            for b in ti.static(range(d + 1)):
                                m[d * (d + 1) // 2 + b] += w * up[d - b] * vp[b]
                        for d in ti.static(range(degree + 1)):
                            for b in ti.static(range(d + 1)):
                                r[d * (d + 1) // 2 + b] += w * dz * up[d - b] * vp[b]
            for t in range(n_moments):
                moments[q, t] = m[t]
            for t in range(n_terms):
                rhs[q, t] = r[t]
            point_count[q] = count
            point_offset[q] = ti.sqrt(mu * mu + mv * mv)
            expansion[q, 0] = qx + radius * mu
            expansion[q, 1] = qy + radius * mv
            expansion[q, 2] = z0

    return polynomial_moments


@cache
def solve_kernel(degree: int):
    """The kernel that assembles and solves every center's normal equations (compiled once
    per degree): Cholesky factorisation, forward and back substitution."""
    n_terms = len(exponents(degree))
    moment_of = {ab: t for t, ab in enumerate(exponents(2 * degree))}
    # normal matrix entry (s, t) is the moment of u^(a_s + a_t) v^(b_s + b_t)
    table = [[moment_of[(a + c, b + d)] for c, d in exponents(degree)]
             for a, b in exponents(degree)]

    @ti.kernel
    def solve_normal_equations(moments: ti.types.ndarray(dtype=ti.f64, ndim=2),
                               rhs: ti.types.ndarray(dtype=ti.f64, ndim=2),
                               coefficient: ti.types.ndarray(dtype=ti.f64, ndim=2),
                               regular: ti.types.ndarray(dtype=ti.i32, ndim=1)):
        """Coefficients of every center's fit; ``regular`` 0 where a pivot falls to
        PIVOT_FLOOR of its diagonal (a singular or nearly singular system: a disc holding
        too few rows of a grid) and the coefficients are zero."""
        for q in range(moments.shape[0]):
            a = ti.Matrix.zero(ti.f64, n_terms, n_terms)
            for s in ti.static(range(n_terms)):
                for t in ti.static(range(s + 1)):
                    a[s, t] = moments[q, table[s][t]]
            ok = 1
            for j in range(n_terms):
                diagonal = a[j, j]
                pivot = diagonal
                for m in range(j):
                    pivot -= a[j, m] * a[j, m]
                if pivot <= PIVOT_FLOOR * diagonal or pivot <= 0.0:
                    ok = 0
                    pivot = 1.0
                a[j, j] = ti.sqrt(pivot)
                for i in range(j + 1, n_terms):
                    value = a[i, j]
                    for m in range(j):
                        value -= a[i, m] * a[j, m]
                    a[i, j] = value / a[j, j]
            y = ti.Vector.zero(ti.f64, n_terms)
            for i in range(n_terms):
                value = rhs[q, i]
                for m in range(i):
                    value -= a[i, m] * y[m]
                y[i] = value / a[i, i]
            for k in range(n_terms):
                i = n_terms - 1 - k
                value = y[i]
                for m in range(i + 1, n_terms):
                    value -= a[m, i] * y[m]
                y[i] = value / a[i, i]
            for i in range(n_terms):
                coefficient[q, i] = ti.select(ok == 1, y[i], 0.0)
            regular[q] = ok

    return solve_normal_equations


@ti.func
def nearest_node(x: ti.f64, y: ti.f64, origin_x: ti.f64, origin_y: ti.f64, step: ti.f64):
    """The lattice node nearest to (x, y), (i, j), and the offsets from it in steps."""
    tx = (x - origin_x) / step
    ty = (y - origin_y) / step
    ix = ti.cast(ti.floor(tx + 0.5), ti.i32)
    iy = ti.cast(ti.floor(ty + 0.5), ti.i32)
    return ix, iy, tx - ix, ty - iy


@ti.func
def quadratic_bspline(f: ti.f64):
    """Weights of the lattice nodes i - 1, i, i + 1 for a coordinate i + f, |f| <= 1/2."""
    return ti.Vector([0.5 * (0.5 - f) ** 2, 0.75 - f * f, 0.5 * (0.5 + f) ** 2], dt=ti.f64)


@ti.kernel
def mark_nodes(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
               query: ti.types.ndarray(dtype=ti.i32, ndim=1),
               origin_x: ti.f64, origin_y: ti.f64, step: ti.f64, nx: ti.i32,
               taken: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """Mark the 3 x 3 nodes whose fits the blend at each query point takes."""
    for q in range(query.shape[0]):
        p = query[q]
        ix, iy, fx, fy = nearest_node(point_xyz[p, 0], point_xyz[p, 1], origin_x, origin_y,
                                      step)
        for dj in ti.static(range(3)):
            for di in ti.static(range(3)):
                taken[(iy + dj - 1) * nx + ix + di - 1] = 1


@cache
def blend_kernel(degree: int):
    """The blend kernel for fits of this degree (compiled once per degree)."""

    @ti.kernel
    def blend_fits(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   query: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   origin_x: ti.f64, origin_y: ti.f64, step: ti.f64, nx: ti.i32, radius: ti.f64,
                   expansion: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   coefficient: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   node_ok: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   height: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   blended: ti.types.ndarray(dtype=ti.i32, ndim=1)):
        """Each query point's blend of its 3 x 3 centers' fits (node j * nx + i at
        origin + (i, j) step, its polynomial in the offsets from its expansion point over
        R); ``blended`` 0 where one of them has no usable fit."""
        for q in range(query.shape[0]):
            p = query[q]
            ix, iy, fx, fy = nearest_node(point_xyz[p, 0], point_xyz[p, 1], origin_x, origin_y,
                                          step)
            wx = quadratic_bspline(fx)
            wy = quadratic_bspline(fy)
            z = 0.0
            ok = 1
            for dj in ti.static(range(3)):
                for di in ti.static(range(3)):
                    node = (iy + dj - 1) * nx + ix + di - 1
                    ok = ok & node_ok[node]
                    u = (point_xyz[p, 0] - expansion[node, 0]) / radius
                    v = (point_xyz[p, 1] - expansion[node, 1]) / radius
                    up = ti.Vector.one(ti.f64, degree + 1)
                    vp = ti.Vector.one(ti.f64, degree + 1)
                    for a in ti.static(range(1, degree + 1)):
                        up[a] = up[a - 1] * u
                        vp[a] = vp[a - 1] * v
                    value = 0.0
                    for d in ti.static(range(degree + 1)):
                        for b in ti.static(range(d + 1)):
                            value += coefficient[node, d * (d + 1) // 2 + b] * up[d - b] * vp[b]
                    z += wx[di] * wy[dj] * value
            height[q] = z
            blended[q] = ok

    return blend_fits
