"""Per-point plane fit: covariance of the k nearest neighbours and its 3x3 eigensolve.

For point i with neighbours K_i (itself included), the centroid c_i and
A_i = sum_j (w_j - c_i)(w_j - c_i)^T are formed in two passes (centroid first, so no
cancellation from large coordinates), and A_i is diagonalised by cyclic closed form:
the smallest eigenvalue from the trigonometric solution of the characteristic cubic, the
eigenvector as the best-conditioned cross product of two rows of A - lambda I. The normal is
that eigenvector, oriented n_z > 0. (A cyclic Jacobi solver was as accurate and 2.3x slower.)

Reference: Hoppe et al. (1992) plane fitting; O. K. Smith (1961); D. Eberly, "Robust
eigen-decomposition of a 3x3 symmetric matrix" (2014). The NumPy twin is :func:`tpkern.testing.reference.normals_numpy`.
"""
import math

import taichi as ti

from .hashgrid import nearest_neighbours


# flags per point
FLAG_COLLINEAR = 1   # the neighbourhood is (nearly) collinear in XY: the plane is undefined
FLAG_VERTICAL = 2    # the fitted normal lies in the XY plane: no +Z orientation
FLAG_DUPLICATE = 4   # a neighbour has the same XY as the point


@ti.func
def smallest_eigenvalue(a) -> ti.f64:
    """Smallest eigenvalue of symmetric 3x3 ``a`` by the trigonometric closed form (Smith 1961).

    Its absolute error is about eps * largest eigenvalue, which perturbs the eigenvector only
    by eps * (largest / middle eigenvalue): float64 precision for any surface neighbourhood.
    """
    p1 = a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2]
    q = (a[0, 0] + a[1, 1] + a[2, 2]) / 3.0
    lam = ti.min(a[0, 0], a[1, 1], a[2, 2])
    p2 = (a[0, 0] - q) ** 2 + (a[1, 1] - q) ** 2 + (a[2, 2] - q) ** 2 + 2.0 * p1
    if p1 > 0.0 and p2 > 0.0:
        p = ti.sqrt(p2 / 6.0)
        b = (a - q * ti.Matrix.identity(ti.f64, 3)) / p
        r = ti.math.clamp(b.determinant() / 2.0, -1.0, 1.0)
        phi = ti.acos(r) / 3.0
        lam = q + 2.0 * p * ti.cos(phi + 2.0 * math.pi / 3.0)
    return lam


@ti.func
def smallest_eigvec(a):
    """Unit eigenvector of the smallest eigenvalue of symmetric 3x3 ``a``, and that eigenvalue.

    The rows of a - lambda I span the plane orthogonal to the eigenvector; the largest of the
    three cross products of row pairs is the best conditioned (Eberly, "Robust eigen-decomposition
    of a 3x3 symmetric matrix").
    """
    lam = smallest_eigenvalue(a)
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
    if best <= 0.0:  # a multiple of the identity (or zero): any direction; take +Z
        v = ti.Vector([0.0, 0.0, 1.0])
        best = 1.0
    return v / ti.sqrt(best), lam


@ti.func
def fit_normal(i: ti.i32, count: ti.i32, idx, point_xyz: ti.template()):
    """Normal of the plane fitted to points idx[0:count] around point i, and its flags."""
    centroid = ti.Vector([0.0, 0.0, 0.0])
    for m in range(count):
        j = idx[m]
        centroid += ti.Vector([point_xyz[j, 0], point_xyz[j, 1], point_xyz[j, 2]])
    centroid /= count
    cov = ti.Matrix.zero(ti.f64, 3, 3)
    flags = 0
    for m in range(count):
        j = idx[m]
        d = ti.Vector([point_xyz[j, 0], point_xyz[j, 1], point_xyz[j, 2]]) - centroid
        cov += d.outer_product(d)
        if j != i and point_xyz[j, 0] == point_xyz[i, 0] and point_xyz[j, 1] == point_xyz[i, 1]:
            flags |= FLAG_DUPLICATE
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
                         point_flags: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """Normals of points first..last-1 from their k nearest neighbours (search and fit fused)."""
    for i in range(first, last):
        idx, _d2, n = nearest_neighbours(point_xyz[i, 0], point_xyz[i, 1], k, cell_xy,
                                         cell_start, cell_point, origin_x, origin_y, cell_size,
                                         nx, ny)
        normal, flags = fit_normal(i, n, idx, point_xyz)
        for c in ti.static(range(3)):
            point_normal[i, c] = normal[c]
        point_flags[i] = flags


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
