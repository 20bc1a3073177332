"""Height smoothing by a local weighted quadratic regression over a fixed radius.

Each point's height is replaced by the value at its XY of the quadratic
z = c0 + c1 u + c2 v + c3 u^2 + c4 u v + c5 v^2 fitted to every point within radius R, weights
(1 - d^2 / R^2)^2 (a biweight: smooth, so the result varies smoothly from point to point), u, v
the offsets over R. The cells of the XY index overlapping the disc are visited; the 6 x 6
normal equations are solved as in :mod:`tpkern.kernels.resample`. Reference: LOESS
(Cleveland & Devlin 1988) with degree 2 and a fixed bandwidth; the NumPy twin is a weighted
numpy.linalg.lstsq in the tests.
"""
import taichi as ti

from .hashgrid import cell_coords
from .resample import TERMS, solve6


@ti.kernel
def smooth_heights(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2), radius: ti.f64,
                   cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64, nx: ti.i32, ny: ti.i32,
                   point_z: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   point_count: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   point_offset: ti.types.ndarray(dtype=ti.f64, ndim=1)):
    """Smoothed height of every point, how many points its fit used, and how far the weighted
    centroid of those points lies from it, in units of R (near 0 inside, large at an edge)."""
    for i in range(point_xyz.shape[0]):
        qx = point_xyz[i, 0]
        qy = point_xyz[i, 1]
        z0 = point_xyz[i, 2]
        x0, y0 = cell_coords(qx - radius, qy - radius, origin_x, origin_y, cell_size, nx, ny)
        x1, y1 = cell_coords(qx + radius, qy + radius, origin_x, origin_y, cell_size, nx, ny)
        a = ti.Matrix.zero(ti.f64, TERMS, TERMS)
        b = ti.Vector.zero(ti.f64, TERMS)
        count = 0
        sw = 0.0
        su = 0.0
        sv = 0.0
        for cy in range(y0, y1 + 1):
            for cx in range(x0, x1 + 1):
                cell = cy * nx + cx
                for slot in range(cell_start[cell], cell_start[cell + 1]):
                    u = (cell_xy[slot, 0] - qx) / radius
                    v = (cell_xy[slot, 1] - qy) / radius
                    r2 = u * u + v * v
                    if r2 < 1.0:
                        w = (1.0 - r2) * (1.0 - r2)
                        basis = ti.Vector([1.0, u, v, u * u, u * v, v * v])
                        a += w * basis.outer_product(basis)
                        b += w * (point_xyz[cell_point[slot], 2] - z0) * basis
                        count += 1
                        sw += w
                        su += w * u
                        sv += w * v
        z = z0
        if count >= 12:  # twice the coefficients, else the point keeps its height
            z = z0 + solve6(a, b)[0]
        point_z[i] = z
        point_count[i] = count
        point_offset[i] = ti.sqrt(su * su + sv * sv) / ti.max(sw, 1e-300)
