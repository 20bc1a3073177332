"""Per-point plane fit: covariance of the k nearest neighbours and its 3x3 eigensolve.

For point i with neighbours K_i (itself included), A_i = sum_j (w_j - c_i)(w_j - c_i)^T, c_i
the centroid, is formed in one pass from offsets to w_i (small, so no cancellation from large
coordinates). Its smallest eigenvalue, far below the other two for any
surface patch, comes from two Newton steps on the characteristic polynomial, and the
eigenvector as the best-conditioned cross product of two rows of A - lambda I; the normal is
that eigenvector, oriented n_z > 0. Neighbourhoods without a clear smallest eigenvalue (nearly
collinear ones) go to cyclic Jacobi rotations. Jacobi alone is as accurate but was 2.3x slower
on whole clouds, and the trigonometric closed form loses digits when two eigenvalues are close.

Reference: Hoppe et al. (1992) plane fitting; Golub & Van Loan 8.5 (Jacobi); D. Eberly,
"Robust eigen-decomposition of a 3x3 symmetric matrix" (2014). The NumPy twin is
:func:`tpkern.testing.reference.normals_numpy`.
"""

import taichi as ti

from .hashgrid import nearest_neighbours

# flags per point
FLAG_COLLINEAR = 1   # the neighbourhood is (nearly) collinear in XY: the plane is undefined
FLAG_VERTICAL = 2    # the fitted normal lies in the XY plane: no +Z orientation
FLAG_DUPLICATE = 4   # a neighbour has the same XY as the point


JACOBI_SWEEPS = 8      # 3x3 cyclic Jacobi reaches float64 precision in 4-6 sweeps
FAST_GAP = 0.05        # c1 / c2^2 below this: the middle eigenvalue is small too (collinear)
FAST_SEPARATION = 1e-2  # the smallest eigenvalue must lie this far below the middle one
NEWTON_STEPS = 2       # from c0 / c1 the error falls as (l_min / l_mid)^2 per step


@ti.func
def jacobi_smallest(a):
    """Smallest eigenpair by cyclic Jacobi rotations (Golub & Van Loan 8.5): slower, but
    accurate to eps * largest / gap however close the eigenvalues."""
    v = ti.Matrix.identity(ti.f64, 3)
    for _ in range(JACOBI_SWEEPS):
        off = a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2]
        scale = a[0, 0] * a[0, 0] + a[1, 1] * a[1, 1] + a[2, 2] * a[2, 2]
        if off > 1e-40 * scale:
            for pqr in ti.static(((0, 1, 2), (0, 2, 1), (1, 2, 0))):
                p, q, r = ti.static(pqr[0], pqr[1], pqr[2])
                apq = a[p, q]
                if apq != 0.0:
                    theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                    t = 1.0 / (ti.abs(theta) + ti.sqrt(theta * theta + 1.0))
                    if theta < 0.0:
                        t = -t
                    c = 1.0 / ti.sqrt(t * t + 1.0)
                    s = t * c
                    a[p, p] -= t * apq
                    a[q, q] += t * apq
                    a[p, q] = 0.0
                    a[q, p] = 0.0
                    arp = a[r, p]
                    arq = a[r, q]
                    a[r, p] = c * arp - s * arq
                    a[p, r] = a[r, p]
                    a[r, q] = s * arp + c * arq
                    a[q, r] = a[r, q]
                    for row in ti.static(range(3)):
                        vp = v[row, p]
                        vq = v[row, q]
                        v[row, p] = c * vp - s * vq
                        v[row, q] = s * vp + c * vq
    m = 0
    if a[1, 1] < a[m, m]:
        m = 1
    if a[2, 2] < a[m, m]:
        m = 2
    return ti.Vector([v[0, m], v[1, m], v[2, m]]), a[m, m]


@ti.func
def smallest_eigvec(a):
    """Unit eigenvector of the smallest eigenvalue of symmetric 3x3 ``a``, and that eigenvalue.

    Fast path for the flat neighbourhoods of a surface, whose smallest eigenvalue lies far
    below the other two: Newton's method on the characteristic polynomial
    p(l) = -l^3 + c2 l^2 - c1 l + c0, started at c0 / c1, gives it to ~eps * largest; the rows of
    a - l I then span the plane orthogonal to the eigenvector, and the largest cross product of
    two rows is the best-conditioned eigenvector (Eberly, "Robust eigen-decomposition of a 3x3
    symmetric matrix"). Anything else -- a nearly collinear neighbourhood (two small
    eigenvalues), or no clear smallest one -- goes to Jacobi.
    """
    c2 = a[0, 0] + a[1, 1] + a[2, 2]
    c1 = (a[0, 0] * a[1, 1] - a[0, 1] * a[0, 1] + a[0, 0] * a[2, 2] - a[0, 2] * a[0, 2]
          + a[1, 1] * a[2, 2] - a[1, 2] * a[1, 2])
    lam = 0.0
    fast = False
    if c1 > FAST_GAP * c2 * c2:
        lam = a.determinant() / c1
        for _ in ti.static(range(NEWTON_STEPS)):
            p = ((c2 - lam) * lam - c1) * lam + a.determinant()
            dp = (2.0 * c2 - 3.0 * lam) * lam - c1
            lam -= p / dp
        fast = lam * c2 <= FAST_SEPARATION * c1
    v = ti.Vector([0.0, 0.0, 1.0])
    if fast:
        m = a - lam * ti.Matrix.identity(ti.f64, 3)
        r0 = ti.Vector([m[0, 0], m[0, 1], m[0, 2]])
        r1 = ti.Vector([m[1, 0], m[1, 1], m[1, 2]])
        r2 = ti.Vector([m[2, 0], m[2, 1], m[2, 2]])
        c01 = r0.cross(r1)
        c02 = r0.cross(r2)
        c12 = r1.cross(r2)
        n01 = c01.norm_sqr()
        n02 = c02.norm_sqr()
        n12 = c12.norm_sqr()
        v = c01
        best = n01
        if n02 > best:
            v = c02
            best = n02
        if n12 > best:
            v = c12
            best = n12
        v = v / ti.sqrt(best)
    else:
        v, lam = jacobi_smallest(a)
    return v / v.norm(), lam


@ti.func
def fit_normal(i: ti.i32, count: ti.i32, idx, point_xyz: ti.template()):
    """Normal of the plane fitted to points idx[0:count] around point i, and its flags."""
    # one pass over the neighbours, offsets taken from point i (|d| ~ spacing, so forming
    # A = S2 - S1 S1^T / n loses no more than the two-pass centroid form)
    origin = ti.Vector([point_xyz[i, 0], point_xyz[i, 1], point_xyz[i, 2]])
    s1 = ti.Vector([0.0, 0.0, 0.0])
    s2 = ti.Matrix.zero(ti.f64, 3, 3)
    flags = 0
    for m in range(count):
        j = idx[m]
        d = ti.Vector([point_xyz[j, 0], point_xyz[j, 1], point_xyz[j, 2]]) - origin
        s1 += d
        s2 += d.outer_product(d)
        if j != i and d[0] == 0.0 and d[1] == 0.0:
            flags |= FLAG_DUPLICATE
    cov = s2 - s1.outer_product(s1) / count
    # XY second moments: a (near) zero determinant means the neighbours lie on a line
    det_xy = cov[0, 0] * cov[1, 1] - cov[0, 1] * cov[0, 1]
    tr_xy = cov[0, 0] + cov[1, 1]
    if det_xy <= 1e-12 * tr_xy * tr_xy:
        flags |= FLAG_COLLINEAR
    n, _ = smallest_eigvec(cov)
    if n[2] < 0.0:
        n = -n
    if n[2] <= 1e-15:
        flags |= FLAG_VERTICAL
    return n, flags


@ti.kernel
def estimate_normals_knn(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2), k: ti.i32,
                         cell_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                         cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                         cell_point: ti.types.ndarray(dtype=ti.i32, ndim=1),
                         origin_x: ti.f64, origin_y: ti.f64, cell_size: ti.f64,
                         nx: ti.i32, ny: ti.i32, first: ti.i32, last: ti.i32,
                         point_normal: ti.types.ndarray(dtype=ti.f64, ndim=2),
                         point_flags: ti.types.ndarray(dtype=ti.i32, ndim=1),
                         point_reach: ti.types.ndarray(dtype=ti.f64, ndim=1)):
    """Normals of points first..last-1 from their k nearest neighbours (search and fit fused);
    ``point_reach`` gets the distance to the farthest neighbour (a tile's halo must exceed it)."""
    for s in range(first, last):
        i = cell_point[s]  # in cell order: a query's cells are its predecessor's, cached
        idx, d2, n = nearest_neighbours(point_xyz[i, 0], point_xyz[i, 1], k, cell_xy,
                                         cell_start, cell_point, origin_x, origin_y, cell_size,
                                         nx, ny)
        normal, flags = fit_normal(i, n, idx, point_xyz)
        for c in ti.static(range(3)):
            point_normal[i, c] = normal[c]
        point_flags[i] = flags
        point_reach[i] = ti.sqrt(d2[n - 1])


@ti.kernel
def smallest_eigvec_batch(matrices: ti.types.ndarray(dtype=ti.f64, ndim=3),
                          eigenvalue: ti.types.ndarray(dtype=ti.f64, ndim=1),
                          eigenvector: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    """Smallest eigenpair of a batch of symmetric 3x3 matrices (tested against numpy.eigh)."""
    for b in range(matrices.shape[0]):
        a = ti.Matrix.zero(ti.f64, 3, 3)
        for r, c in ti.static(ti.ndrange(3, 3)):
            a[r, c] = matrices[b, r, c]
        v, lam = smallest_eigvec(a)
        eigenvalue[b] = lam
        for r in ti.static(range(3)):
            eigenvector[b, r] = v[r]
