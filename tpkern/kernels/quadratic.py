"""Local quadratic least-squares fits of scattered points: their jets (gradient and Hessian,
behind quadratic-fit normals and the cut checks) and their heights at new XY positions
(resampling a scan onto a grid).

At every node the k nearest points are fitted with z = c0 + c1 u + c2 v + c3 u^2 + c4 u v
+ c5 v^2 (u, v the offsets to the node over a length scale, so the normal equations stay well
conditioned) and c0 is the node's height. The 6 x 6 normal equations are solved by Gaussian
elimination with partial pivoting. The error falls as h^3, where linear interpolation's
falls as h^2. Reference: the moving least-squares fit of Lancaster & Salkauskas (1981), here
with uniform weights; the NumPy twin (numpy.linalg.lstsq) is
:func:`tpkern.testing.reference.quadratic_fit_numpy`.
"""
import taichi as ti

from .hashgrid import nearest_neighbours

TERMS = 6


@ti.func
def solve6(a, b):
    """x with a x = b for a 6 x 6 matrix: Gaussian elimination, partial pivoting. Loops, not
    unrolled: unrolled, its row swaps alone made the three fit kernels' largest part of a
    fresh process's compile and load time."""
    for col in range(TERMS):
        pivot = col
        for row in range(col + 1, TERMS):
            if ti.abs(a[row, col]) > ti.abs(a[pivot, col]):
                pivot = row
        if pivot != col:
            for c in range(TERMS):
                t = a[col, c]
                a[col, c] = a[pivot, c]
                a[pivot, c] = t
            t = b[col]
            b[col] = b[pivot]
            b[pivot] = t
        for row in range(col + 1, TERMS):
            f = a[row, col] / a[col, col]
            for c in range(col, TERMS):
                a[row, c] -= f * a[col, c]
            b[row] -= f * b[col]
    x = ti.Vector.zero(ti.f64, TERMS)
    for k in range(TERMS):
        row = TERMS - 1 - k
        s = b[row]
        for c in range(row + 1, TERMS):
            s -= a[row, c] * x[c]
        x[row] = s / a[row, row]
    return x


@ti.func
def local_quadratic(qx: ti.f64, qy: ti.f64, k: ti.i32, point_xyz: ti.template(),
                    cell_xy: ti.template(), cell_start: ti.template(), cell_point: ti.template(),
                    origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64, nx: ti.i32, ny: ti.i32):
    """Quadratic fit of the k nearest points around (qx, qy): coefficients in offsets over a
    length scale, that scale, the reference height the fit is taken from, the fit's RMS
    residual, and the squared distance of the second nearest point (0: a point of the cloud
    queried at its own XY has a twin there)."""
    idx, d2, n = nearest_neighbours(qx, qy, k, cell_xy, cell_start, cell_point,
                                    origin_x, origin_y, cell_size, nx, ny)
    scale = ti.sqrt(ti.max(d2[n - 1], 1e-300))
    z0 = point_xyz[idx[0], 2]
    a = ti.Matrix.zero(ti.f64, TERMS, TERMS)
    b = ti.Vector.zero(ti.f64, TERMS)
    for m in range(n):
        j = idx[m]
        u = (point_xyz[j, 0] - qx) / scale
        v = (point_xyz[j, 1] - qy) / scale
        basis = ti.Vector([1.0, u, v, u * u, u * v, v * v])
        a += basis.outer_product(basis)
        b += (point_xyz[j, 2] - z0) * basis
    c = solve6(a, b)
    rest = 0.0
    for m in range(n):
        j = idx[m]
        u = (point_xyz[j, 0] - qx) / scale
        v = (point_xyz[j, 1] - qy) / scale
        e = point_xyz[j, 2] - z0 - (c[0] + c[1] * u + c[2] * v + c[3] * u * u + c[4] * u * v
                                    + c[5] * v * v)
        rest += e * e
    return c, scale, z0, ti.sqrt(rest / n), d2[1], idx


@ti.kernel
def quadratic_heights(node_xy: ti.types.ndarray(dtype=ti.f64, ndim=2), k: ti.i32,
                      point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                      cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                      cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                      cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                      origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64,
                      nx: ti.i32, ny: ti.i32, node_z: ti.types.ndarray(dtype=ti.f64, ndim=1)):
    for q in range(node_xy.shape[0]):
        c, _scale, z0, _rms, _twin, _idx = local_quadratic(
            node_xy[q, 0], node_xy[q, 1], k, point_xyz, cell_xy, cell_start, cell_point,
            origin_x, origin_y, cell_size, nx, ny)
        node_z[q] = z0 + c[0]


@ti.kernel
def quadratic_jets(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2), k: ti.i32,
                   cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64,
                   nx: ti.i32, ny: ti.i32, jet: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    """Gradient and Hessian (f_x, f_y, f_xx, f_xy, f_yy) of the local quadratic at each point,
    (column 5) the distance to its k-th neighbour: nothing farther changed the fit, and, where
    ``jet`` has a 7th column, the fit's RMS residual (a slope kink or a step leaves one)."""
    for q in range(point_xyz.shape[0]):
        c, scale, _z0, rms, _twin, _idx = local_quadratic(point_xyz[q, 0], point_xyz[q, 1], k,
                                                    point_xyz, cell_xy, cell_start, cell_point,
                                                    origin_x, origin_y, cell_size, nx, ny)
        if jet.shape[1] > 6:
            jet[q, 6] = rms
        jet[q, 0] = c[1] / scale
        jet[q, 1] = c[2] / scale
        jet[q, 2] = 2.0 * c[3] / (scale * scale)
        jet[q, 3] = c[4] / (scale * scale)
        jet[q, 4] = 2.0 * c[5] / (scale * scale)
        jet[q, 5] = scale


@ti.kernel
def quadratic_slopes(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2), k: ti.i32,
                     cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64,
                     nx: ti.i32, ny: ti.i32, slope: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     reach: ti.types.ndarray(dtype=ti.f64, ndim=1),
                     residual: ti.types.ndarray(dtype=ti.f64, ndim=1),
                     twin: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     neighbour_index: ti.types.ndarray(dtype=ti.i32, ndim=2)):
    """What the normals need of :func:`quadratic_jets`, each in an array of its own (the
    normals read them whole): slope[0] f_x, slope[1] f_y, the k-th neighbour's distance, the
    RMS residual and the twin flag; the same arithmetic, so the same values. And the first
    neighbour_index.shape[1] neighbours of each point, nearest first (the folds' search,
    done once; a (1, 0) array keeps none)."""
    for s in range(cell_point.shape[0]):
        q = cell_point[s]  # in cell order, whatever order the cloud came in (cache)
        fx, fy, scale, rms = searched_slopes(q, k, point_xyz, cell_xy, cell_start, cell_point,
                                             origin_x, origin_y, cell_size, nx, ny, twin,
                                             neighbour_index)
        residual[q] = rms
        slope[0, q] = fx
        slope[1, q] = fy
        reach[q] = scale


@ti.func
def searched_slopes(q, k, point_xyz: ti.template(), cell_xy: ti.template(),
                    cell_start: ti.template(), cell_point: ti.template(), origin_x, origin_y,
                    cell_size, nx, ny, twin: ti.template(), neighbour_index: ti.template()):
    """Point q's fit of its k nearest by the search: f_x, f_y, the k-th distance and the RMS
    residual; its twin flag and first neighbours written in place."""
    c, scale, _z0, rms, second, idx = local_quadratic(point_xyz[q, 0], point_xyz[q, 1], k,
                                                      point_xyz, cell_xy, cell_start,
                                                      cell_point, origin_x, origin_y,
                                                      cell_size, nx, ny)
    twin[q] = 1 if second == 0.0 else 0
    for m in range(neighbour_index.shape[1]):
        neighbour_index[q, m] = idx[m]
    return c[1] / scale, c[2] / scale, scale, rms


# the 3 x 3 block of a square lattice's node, nearest first (itself, the 4 at one spacing, the
# 4 at sqrt 2): a node's 9 nearest wherever every one has its point
BLOCK = [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, -1), (-1, 1), (1, 1)]
SQRT2 = 1.4142135623730951


@ti.func
def block_points(i, j, node_of: ti.template()):
    """The points of node (i, j)'s 3 x 3 block from the lattice's node image, and whether
    every node of it has one."""
    full = i >= 1 and j >= 1 and i < node_of.shape[1] - 1 and j < node_of.shape[0] - 1
    block = ti.Vector.zero(ti.i32, 9)
    if full:
        for t in ti.static(range(9)):
            p = node_of[j + ti.static(BLOCK[t][1]), i + ti.static(BLOCK[t][0])]
            block[t] = p
            if p < 0:
                full = False
    return full, block


@ti.func
def block_quadratic(block, point_xyz: ti.template()):
    """The least-squares quadratic of a full 3 x 3 block by its fixed weights (a 2-D
    Savitzky-Golay stencil): the basis 1, u, v, uv, u^2 - 2/3, v^2 - 2/3 is orthogonal over
    the block, so each coefficient is one weighted sum of the heights. Returns f_x, f_y, the
    farthest distance (the search's k-th) and the RMS residual: the general fit's values to
    rounding. The block's points lie on their nodes: a lattice's within 1e-10 spacings
    (:func:`tpkern.method.neighbours.square_lattice`), a height map's exactly."""
    q = block[0]
    qx, qy, z0 = point_xyz[q, 0], point_xyz[q, 1], point_xyz[q, 2]
    farthest = 0.0
    for t in ti.static(range(5, 9)):  # the corners: the farthest of the block
        ex = point_xyz[block[t], 0] - qx
        ey = point_xyz[block[t], 1] - qy
        farthest = ti.max(farthest, ex * ex + ey * ey)
    scale = ti.sqrt(farthest)
    dz = ti.Vector.zero(ti.f64, 9)
    for t in ti.static(range(9)):
        dz[t] = point_xyz[block[t], 2] - z0
    s = ti.Vector.zero(ti.f64, 6)  # sums of dz times 1, u, v, uv, u^2 - 2/3, v^2 - 2/3
    for t in ti.static(range(9)):
        du, dv = ti.static(BLOCK[t][0], BLOCK[t][1])
        s[0] += dz[t]
        if ti.static(du != 0):
            s[1] += du * dz[t]
        if ti.static(dv != 0):
            s[2] += dv * dz[t]
        if ti.static(du * dv != 0):
            s[3] += du * dv * dz[t]
        s[4] += (du * du - 2.0 / 3.0) * dz[t]
        s[5] += (dv * dv - 2.0 / 3.0) * dz[t]
    a = ti.Vector([s[0] / 9.0, s[1] / 6.0, s[2] / 6.0, s[3] / 4.0, s[4] / 2.0, s[5] / 2.0])
    rest = 0.0
    for t in ti.static(range(9)):
        du, dv = ti.static(BLOCK[t][0], BLOCK[t][1])
        fit = (a[0] + a[1] * du + a[2] * dv + a[3] * (du * dv) + a[4] * (du * du - 2.0 / 3.0)
               + a[5] * (dv * dv - 2.0 / 3.0))
        e = dz[t] - fit
        rest += e * e
    inv_h = SQRT2 / scale
    return a[1] * inv_h, a[2] * inv_h, scale, ti.sqrt(rest / 9.0)


@ti.func
def nearest_first(block, point_xyz: ti.template()):
    """The block's points in the search's order: by squared distance as the search computes
    it, then by index (:func:`tpkern.kernels.hashgrid.completed_neighbours`), so the folds
    and the flank fits see the same neighbour lists either way."""
    q = block[0]
    d2 = ti.Vector.zero(ti.f64, 9)
    order = block
    for t in range(9):
        ex = point_xyz[order[t], 0] - point_xyz[q, 0]
        ey = point_xyz[order[t], 1] - point_xyz[q, 1]
        d2[t] = ex * ex + ey * ey
    for t in range(1, 9):  # insertion sort of nine
        pos = t
        while pos > 0 and (d2[pos] < d2[pos - 1] or (d2[pos] == d2[pos - 1]
                                                      and order[pos] < order[pos - 1])):
            d2[pos], d2[pos - 1] = d2[pos - 1], d2[pos]
            order[pos], order[pos - 1] = order[pos - 1], order[pos]
            pos -= 1
    return order
