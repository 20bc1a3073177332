"""Piecewise-linear interpolation on the Delaunay triangulation, found locally per query point.

For a query point p (a spiral point's XY) the k nearest tool-center points are gathered, and
among the triangles they form the one that contains p and whose circumcircle holds none of the
other candidates is taken: the Delaunay triangle containing p. No global triangulation is
built, so the work is O(k^3) per query and O(N) to index.
Near-cocircular cells (exact grids) leave two Delaunay diagonals; the one whose end-point
indices are the smaller pair is taken, so every query inside a cell sees the same triangle.

A triangle is proven Delaunay when its circumcircle lies inside the disc around p that holds
all candidates (|center - p| + R < distance of the farthest candidate): then no point of the
cloud can lie in the circle. Returned per query: the triangle's vertex indices, barycentric
weights, and a status (0: proven Delaunay; 1: empty among the candidates only, or only a
containing triangle was found -- the host retries with more candidates; 2: no candidate
triangle contains p, the point lies outside the cloud).
Reference: Delaunay (1934); scipy's ``LinearNDInterpolator`` is the twin
(:func:`tpkern.testing.reference.linear_scipy`).
"""
import taichi as ti

from .hashgrid import KMAX, nearest_neighbours

STATUS_DELAUNAY = 0
STATUS_CONTAINING = 1
STATUS_OUTSIDE = 2

BARY_TOL = 1e-12       # a point on an edge belongs to both triangles
INCIRCLE_TOL = 1e-10   # relative: below this the four points count as cocircular


@ti.func
def cross2(ax: ti.f64, ay: ti.f64, bx: ti.f64, by: ti.f64) -> ti.f64:
    return ax * by - ay * bx


@ti.func
def lifted_incircle(ax, ay, bx, by, cx, cy) -> ti.f64:
    """In-circle determinant of (a, b, c) relative to the tested point (at the origin)."""
    a2 = ax * ax + ay * ay
    b2 = bx * bx + by * by
    c2 = cx * cx + cy * cy
    return (ax * (by * c2 - b2 * cy) - ay * (bx * c2 - b2 * cx) + a2 * (bx * cy - by * cx))


@ti.func
def circumcircle(ax, ay, bx, by, cx, cy):
    """Center (relative to the origin) and squared radius of the circle through a, b, c."""
    d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    a2 = ax * ax + ay * ay
    b2 = bx * bx + by * by
    c2 = cx * cx + cy * cy
    ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d
    uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
    return ux, uy, (ux - ax) ** 2 + (uy - ay) ** 2


@ti.func
def barycentric(px, py, a, b, c, area_tol):
    """Weights of the query (the origin) in triangle (a, b, c), and twice its signed area;
    a degenerate triangle gets weights that no containment test accepts."""
    ori = (cross2(px[a], py[a], px[b], py[b]) + cross2(px[b], py[b], px[c], py[c])
           + cross2(px[c], py[c], px[a], py[a]))
    wa = 0.0
    wb = 0.0
    wc = -1.0
    if ti.abs(ori) > area_tol:
        wa = cross2(px[b], py[b], px[c], py[c]) / ori
        wb = cross2(px[c], py[c], px[a], py[a]) / ori
        wc = 1.0 - wa - wb
    return wa, wb, wc, ori


@ti.func
def circle_is_empty(px, py, n, a, b, c, sense, circle_tol):
    """Whether no other candidate lies inside the circumcircle of (a, b, c), and whether one
    lies on it within the tolerance (a cocircular tie)."""
    empty = True
    near_tie = False
    for d in range(n):
        if empty and d != a and d != b and d != c:
            det = sense * lifted_incircle(px[a] - px[d], py[a] - py[d], px[b] - px[d],
                                          py[b] - py[d], px[c] - px[d], py[c] - py[d])
            if det > circle_tol:
                empty = False
            elif det > -circle_tol:
                near_tie = True
    return empty, near_tie


@ti.func
def longest_edge_key(px, py, a, b, c, ia, ib, ic):
    """Tie-break between cocircular diagonals: the longest edge's sorted end-point indices
    (the smallest pair wins)."""
    lab = (px[a] - px[b]) ** 2 + (py[a] - py[b]) ** 2
    lbc = (px[b] - px[c]) ** 2 + (py[b] - py[c]) ** 2
    lca = (px[c] - px[a]) ** 2 + (py[c] - py[a]) ** 2
    e0 = ia
    e1 = ib
    if lbc >= lab and lbc >= lca:
        e0 = ib
        e1 = ic
    elif lca >= lab and lca >= lbc:
        e0 = ic
        e1 = ia
    return ti.min(e0, e1), ti.max(e0, e1)


@ti.func
def status_of(found):
    result = STATUS_OUTSIDE
    if found == 3:
        result = STATUS_DELAUNAY
    elif found > 0:
        result = STATUS_CONTAINING
    return result


@ti.kernel
def locate_triangles(query_xy: ti.types.ndarray(dtype=ti.f64, ndim=2), k: ti.i32,
                     point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64,
                     nx: ti.i32, ny: ti.i32,
                     tri_index: ti.types.ndarray(dtype=ti.i32, ndim=2),
                     tri_weight: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     status: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     candidate_reach: ti.types.ndarray(dtype=ti.f64, ndim=1)):
    """The Delaunay triangle of each query among its k nearest points; ``candidate_reach``
    gets the distance to the farthest candidate (the answer depends on no point beyond it)."""
    for q in range(query_xy.shape[0]):
        qx = query_xy[q, 0]
        qy = query_xy[q, 1]
        idx, d2, n = nearest_neighbours(qx, qy, k, cell_xy, cell_start, cell_point,
                                        origin_x, origin_y, cell_size, nx, ny)
        px = ti.Vector([0.0] * KMAX, dt=ti.f64)
        py = ti.Vector([0.0] * KMAX, dt=ti.f64)
        for m in range(n):
            px[m] = point_xyz[idx[m], 0] - qx
            py[m] = point_xyz[idx[m], 1] - qy
        scale2 = ti.max(d2[n - 1], 1e-300)
        area_tol = 1e-14 * scale2
        circle_tol = INCIRCLE_TOL * scale2 * scale2
        # every point closer than the farthest candidate is a candidate (all are when n < k)
        reach = ti.math.inf
        if n == k:
            reach = ti.sqrt(d2[n - 1])
        best = ti.Vector([-1, -1, -1], dt=ti.i32)
        best_w = ti.Vector([0.0, 0.0, 0.0])
        best_key0 = 2147483647
        best_key1 = 2147483647
        found = 0  # 0 none, 1 containing only, 2 empty among candidates, 3 proven Delaunay
        fallback_r2 = ti.math.inf
        done = False
        # triangles of the nearest candidates first: the Delaunay one is nearly always among them
        c = 2
        while c < n and not done:
            b = 1
            while b < c and not done:
                a = 0
                while a < b and not done:
                    wa, wb, wc, ori = barycentric(px, py, a, b, c, area_tol)
                    if wa >= -BARY_TOL and wb >= -BARY_TOL and wc >= -BARY_TOL:
                        sense = 1.0 if ori > 0.0 else -1.0
                        empty, near_tie = circle_is_empty(px, py, n, a, b, c, sense, circle_tol)
                        ux, uy, r2 = circumcircle(px[a], py[a], px[b], py[b], px[c], py[c])
                        if empty:
                            # the circle lies inside the candidates' disc: emptiness is proven
                            level = 2
                            if ti.sqrt(ux * ux + uy * uy) + ti.sqrt(r2) < reach:
                                level = 3
                            k0, k1 = longest_edge_key(px, py, a, b, c, idx[a], idx[b], idx[c])
                            if level > found or (level == found and (
                                    k0 < best_key0 or (k0 == best_key0 and k1 < best_key1))):
                                found = level
                                best_key0 = k0
                                best_key1 = k1
                                best = ti.Vector([idx[a], idx[b], idx[c]])
                                best_w = ti.Vector([wa, wb, wc])
                            if level == 3 and not near_tie:
                                done = True  # unique: no other triangle can be Delaunay here
                        elif found < 2 and r2 < fallback_r2:
                            fallback_r2 = r2
                            found = 1
                            best = ti.Vector([idx[a], idx[b], idx[c]])
                            best_w = ti.Vector([wa, wb, wc])
                    a += 1
                b += 1
            c += 1
        for m in ti.static(range(3)):
            tri_index[q, m] = best[m]
            tri_weight[q, m] = best_w[m]
        status[q] = status_of(found)
        candidate_reach[q] = reach


@ti.kernel
def weighted_sum(values: ti.types.ndarray(dtype=ti.f64, ndim=2),
                 index: ti.types.ndarray(dtype=ti.i32, ndim=2),
                 weight: ti.types.ndarray(dtype=ti.f64, ndim=2),
                 out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    """out[m, d] = sum_k weight[m, k] values[index[m, k], d], k in order; a negative index
    counts from the end, as NumPy's (an empty slot, whose NaN weight makes the sum NaN)."""
    n = values.shape[0]
    for m, d in ti.ndrange(index.shape[0], values.shape[1]):
        total = 0.0
        for k in range(index.shape[1]):
            j = index[m, k]
            if j < 0:
                j += n
            total += weight[m, k] * values[j, d]
        out[m, d] = total


@ti.kernel
def weighted_difference(a: ti.types.ndarray(dtype=ti.f64, ndim=2),
                        b: ti.types.ndarray(dtype=ti.f64, ndim=2),
                        index: ti.types.ndarray(dtype=ti.i32, ndim=2),
                        weight: ti.types.ndarray(dtype=ti.f64, ndim=2),
                        out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    """:func:`weighted_sum` of a - b, the difference taken only on the rows the weights
    read (the same arithmetic as the sum over a - b built whole, for a few of its rows)."""
    n = a.shape[0]
    for m, d in ti.ndrange(index.shape[0], a.shape[1]):
        total = 0.0
        for k in range(index.shape[1]):
            j = index[m, k]
            if j < 0:
                j += n
            total += weight[m, k] * (a[j, d] - b[j, d])
        out[m, d] = total
