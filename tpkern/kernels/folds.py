"""Where the tool-center cloud crosses or tears: each point against its k nearest in XY.

For point i and each neighbour j (from the spatial hash of :mod:`.hashgrid`), with w the
surface points and v their tool centers, both in XY: crossed when (v_j - v_i) . (w_j - w_i)
< 0 (the centers swapped sides: the cloud folds), torn when |v_j - v_i|^2 > ratio^2
|w_j - w_i|^2 (the centers spread apart: the nose rolls over an edge the cloud does not
sample), sharp when the normal's XY part turns along w_j - w_i, per mm, faster than
``concave_rate`` the concave way or ``convex_rate`` the convex way ((n_j - n_i) . (w_j - w_i)
/ |w_j - w_i|^2, negative where concave: a kink or a step the fits round off). Points
without a center (NaN) and points within r_T (|sin beta| + slope) + 2 neighbour distances of
the axis are left out. NumPy twin:
:func:`tpkern.testing.reference.fold_flags_numpy`.
"""
import taichi as ti

from .hashgrid import INDEX_NONE, KMAX, cell_coords, nearest_neighbours


@ti.func
def fold_flag(i, idx, d2, n, point_xyz: ti.template(), normal_xyz: ti.template(),
              center_xyz: ti.template(), tool_radius, sin_rake, tear_ratio, concave_rate,
              convex_rate):
    """Point i's flags (bit 1 crossed, bit 2 torn, bit 4 sharp; 0 none or left out) against
    its n nearest idx[:n] (squared distances d2)."""
    px = point_xyz[i, 0]
    py = point_xyz[i, 1]
    vx = center_xyz[i, 0]
    vy = center_xyz[i, 1]
    result = 0
    if not ti.math.isnan(vx):
        for m in range(n):
            j = idx[m]
            wx = point_xyz[j, 0] - px
            wy = point_xyz[j, 1] - py
            dx = center_xyz[j, 0] - vx
            dy = center_xyz[j, 1] - vy
            if j != i and not ti.math.isnan(dx):
                if dx * wx + dy * wy < 0.0:
                    result |= 1
                if dx * dx + dy * dy > tear_ratio * tear_ratio * (wx * wx + wy * wy):
                    result |= 2
                # the normal's turn along the step, per mm: negative where concave
                turn = ((normal_xyz[j, 0] - normal_xyz[i, 0]) * wx
                        + (normal_xyz[j, 1] - normal_xyz[i, 1]) * wy)
                w2 = wx * wx + wy * wy
                if turn < -concave_rate * w2 or turn > convex_rate * w2:
                    result |= 4
        slope = ti.sqrt(normal_xyz[i, 0] ** 2 + normal_xyz[i, 1] ** 2) / normal_xyz[i, 2]
        near = tool_radius * (ti.abs(sin_rake) + slope) + 2.0 * ti.sqrt(d2[n - 1])
        if px * px + py * py < near * near:
            result = 0
    return result


@ti.kernel
def fold_flags_listed(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                      normal_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                      center_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2), k: ti.i32,
                      tool_radius: ti.f64, sin_rake: ti.f64, tear_ratio: ti.f64,
                      concave_rate: ti.f64, convex_rate: ti.f64,
                      listed: ti.types.ndarray(dtype=ti.i32, ndim=2),
                      flags: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """flags[i] (:func:`fold_flag`) against the first k of ``listed`` (N, k or more): each
    point's neighbours, nearest first, as the normals' search found them. A kernel apart
    from :func:`fold_flags_searched`: a process loads only the one it runs, and this one,
    without a search, loads in about half the time (the default mode's)."""
    for i in range(point_xyz.shape[0]):
        idx = ti.Vector([INDEX_NONE] * KMAX, dt=ti.i32)
        d2 = ti.Vector([ti.math.inf] * KMAX, dt=ti.f64)
        for m in range(k):
            j = listed[i, m]
            idx[m] = j
            ex = point_xyz[j, 0] - point_xyz[i, 0]
            ey = point_xyz[j, 1] - point_xyz[i, 1]
            d2[m] = ex * ex + ey * ey
        flags[i] = fold_flag(i, idx, d2, k, point_xyz, normal_xyz, center_xyz, tool_radius,
                             sin_rake, tear_ratio, concave_rate, convex_rate)


@ti.kernel
def fold_flags_searched(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                        normal_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                        center_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2), k: ti.i32,
                        cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                        cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                        cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                        origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64, nx: ti.i32,
                        ny: ti.i32, tool_radius: ti.f64, sin_rake: ti.f64,
                        tear_ratio: ti.f64, concave_rate: ti.f64, convex_rate: ti.f64,
                        flags: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """flags[i] (:func:`fold_flag`) against its k nearest, searched here."""
    for s in range(cell_point.shape[0]):
        i = cell_point[s]  # in cell order, whatever order the cloud came in (cache)
        idx, d2, n = nearest_neighbours(point_xyz[i, 0], point_xyz[i, 1], k, cell_xy,
                                        cell_start, cell_point, origin_x, origin_y,
                                        cell_size, nx, ny)
        flags[i] = fold_flag(i, idx, d2, n, point_xyz, normal_xyz, center_xyz, tool_radius,
                             sin_rake, tear_ratio, concave_rate, convex_rate)


@ti.kernel
def quiet_floor(query_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2), k: ti.i32,
                roughness_by_slot: ti.types.ndarray(dtype=ti.f64, ndim=1),
                cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64, nx: ti.i32, ny: ti.i32,
                floor: ti.types.ndarray(dtype=ti.f64, ndim=1)):
    """A lower bound of the roughness of every query's k nearest points, without finding
    them: the smallest over a box of cells sure to hold them. The box of cells within
    Chebyshev distance r of the home cell grows until it holds k points; the k nearest then
    lie no farther than its farthest corner, so within the square of that half-width."""
    for q in range(query_xyz.shape[0]):
        qx = query_xyz[q, 0]
        qy = query_xyz[q, 1]
        hx, hy = cell_coords(qx, qy, origin_x, origin_y, cell_size, nx, ny)
        r = 0
        held = 0
        while held < k and r < ti.max(nx, ny):
            r += 1
            held = 0
            for iy in range(ti.max(hy - r, 0), ti.min(hy + r, ny - 1) + 1):
                row = iy * nx
                held += cell_start[row + ti.min(hx + r, nx - 1) + 1] - \
                    cell_start[row + ti.max(hx - r, 0)]
        ex = ti.max(qx - (origin_x + (hx - r) * cell_size),
                    origin_x + (hx + r + 1) * cell_size - qx)
        ey = ti.max(qy - (origin_y + (hy - r) * cell_size),
                    origin_y + (hy + r + 1) * cell_size - qy)
        reach = ti.sqrt(ex * ex + ey * ey)
        x0, y0 = cell_coords(qx - reach, qy - reach, origin_x, origin_y, cell_size, nx, ny)
        x1, y1 = cell_coords(qx + reach, qy + reach, origin_x, origin_y, cell_size, nx, ny)
        lowest = ti.math.inf
        for iy in range(y0, y1 + 1):
            row = iy * nx
            for s in range(cell_start[row + x0], cell_start[row + x1 + 1]):
                lowest = ti.min(lowest, roughness_by_slot[s])
        floor[q] = lowest
