"""Weighted moments for a local polynomial regression of heights over a fixed radius.

For every query point the kernel sums, over the points within radius R, the biweight
w = (1 - d^2 / R^2)^2 (smooth, so the result varies smoothly from point to point) times the
monomials u^a v^b with a + b <= 2p (the entries of the normal matrix of a degree-p fit are
these moments) and w (z - z0) u^a v^b with a + b <= p (its right-hand side); u, v are the
offsets over R and z0 the query's own height, so the sums stay well scaled. The normal
equations are assembled and solved in NumPy (:func:`tpkern.method.smoothing.polynomial_regression`):
15 x 15 for p = 4, 28 x 28 for p = 6. One kernel is compiled per degree. Reference: LOESS
(Cleveland & Devlin 1988) with a fixed bandwidth; the NumPy twin (a weighted
numpy.linalg.lstsq) is :func:`tpkern.testing.reference.local_polynomial_numpy`.
"""
from functools import cache

import taichi as ti

from .hashgrid import cell_coords


def exponents(degree: int) -> list[tuple[int, int]]:
    """(a, b) of the monomials u^a v^b of total degree <= ``degree``, by degree."""
    return [(d - b, b) for d in range(degree + 1) for b in range(d + 1)]


@cache
def moments_kernel(degree: int):
    """The moments kernel for fits of this degree (compiled once per degree)."""
    n_moments, n_terms, top = len(exponents(2 * degree)), len(exponents(degree)), 2 * degree

    @ti.kernel
    def polynomial_moments(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                           query: ti.types.ndarray(dtype=ti.i32, ndim=1), radius: ti.f64,
                           cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                           cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                           cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                           origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64,
                           nx: ti.i32, ny: ti.i32,
                           moments: ti.types.ndarray(dtype=ti.f64, ndim=2),
                           rhs: ti.types.ndarray(dtype=ti.f64, ndim=2),
                           point_count: ti.types.ndarray(dtype=ti.i32, ndim=1),
                           point_offset: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        """Moments and right-hand sides of every query point's fit, how many points it
        used, and how far their weighted centroid lies from it in units of R (near 0 inside,
        large where the disc is cut by an edge)."""
        for q in range(query.shape[0]):
            i = query[q]
            qx = point_xyz[i, 0]
            qy = point_xyz[i, 1]
            z0 = point_xyz[i, 2]
            x0, y0 = cell_coords(qx - radius, qy - radius, origin_x, origin_y, cell_size, nx, ny)
            x1, y1 = cell_coords(qx + radius, qy + radius, origin_x, origin_y, cell_size, nx, ny)
            m = ti.Vector.zero(ti.f64, n_moments)
            r = ti.Vector.zero(ti.f64, n_terms)
            count = 0
            for cy in range(y0, y1 + 1):
                for cx in range(x0, x1 + 1):
                    cell = cy * nx + cx
                    for slot in range(cell_start[cell], cell_start[cell + 1]):
                        u = (cell_xy[slot, 0] - qx) / radius
                        v = (cell_xy[slot, 1] - qy) / radius
                        r2 = u * u + v * v
                        if r2 < 1.0:
                            w = (1.0 - r2) * (1.0 - r2)
                            dz = point_xyz[cell_point[slot], 2] - z0
                            up = ti.Vector.one(ti.f64, top + 1)
                            vp = ti.Vector.one(ti.f64, top + 1)
                            for a in ti.static(range(1, top + 1)):
                                up[a] = up[a - 1] * u
                                vp[a] = vp[a - 1] * v
                            # term (d - b, b) sits at d (d + 1) / 2 + b (see exponents)
                            for d in ti.static(range(top + 1)):
                                for b in ti.static(range(d + 1)):
                                    m[d * (d + 1) // 2 + b] += w * up[d - b] * vp[b]
                            for d in ti.static(range(degree + 1)):
                                for b in ti.static(range(d + 1)):
                                    r[d * (d + 1) // 2 + b] += w * dz * up[d - b] * vp[b]
                            count += 1
            for d in ti.static(range(top + 1)):
                for b in ti.static(range(d + 1)):
                    moments[q, d * (d + 1) // 2 + b] = m[d * (d + 1) // 2 + b]
            for d in ti.static(range(degree + 1)):
                for b in ti.static(range(d + 1)):
                    rhs[q, d * (d + 1) // 2 + b] = r[d * (d + 1) // 2 + b]
            point_count[q] = count
            # moments 1 and 2 are sum w u, sum w v; moment 0 is sum w
            point_offset[q] = ti.sqrt(m[1] * m[1] + m[2] * m[2]) / ti.max(m[0], 1e-300)

    return polynomial_moments
