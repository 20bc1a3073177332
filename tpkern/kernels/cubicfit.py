"""Weights of a local weighted least-squares cubic at every query point (Householder QR).

For query q with k neighbours at offsets (u, v) over the k-th distance, the weighted design
matrix D = W^1/2 [1, u, v, u^2, uv, v^2, u^3, u^2 v, u v^2, v^3] (k x 10, weights
exp(-decay (u^2 + v^2))) is factored D = Q R by Householder reflections; the fit's value at
q is coefficient 0 = e0 . R^-1 Q^T W^1/2 z, so the neighbours' weights are W^1/2 Q R^-T e0:
R^T y = e0 by forward substitution, then the reflections applied in reverse to [y, 0].
QR, not the normal equations: at the cloud's edge the one-sided design has a condition
number whose square would cost digits. Reference: Golub & Van Loan, Matrix Computations,
5.2; the NumPy twin (numpy.linalg.qr) is :func:`tpkern.testing.reference.cubic_weights_numpy`.
"""
import taichi as ti

from .hashgrid import KMAX
from .householder import reflect_column

TERMS = 10


@ti.kernel
def cubic_fit_weights(center_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                      query_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                      neighbour: ti.types.ndarray(dtype=ti.i32, ndim=2),
                      neighbour_distance: ti.types.ndarray(dtype=ti.f64, ndim=2),
                      decay: ti.f64,
                      weight: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    k = neighbour.shape[1]
    for q in range(query_xy.shape[0]):
        scale = neighbour_distance[q, k - 1] + 1e-300
        d = ti.Matrix.zero(ti.f64, KMAX, TERMS)
        root_w = ti.Vector.zero(ti.f64, KMAX)
        for i in range(k):
            j = neighbour[q, i]
            u = (center_xy[j, 0] - query_xy[q, 0]) / scale
            v = (center_xy[j, 1] - query_xy[q, 1]) / scale
            rw = ti.exp(-0.5 * decay * (u * u + v * v))
            root_w[i] = rw
            basis = ti.Vector([1.0, u, v, u * u, u * v, v * v, u * u * u, u * u * v,
                               u * v * v, v * v * v])
            for c in ti.static(range(TERMS)):
                d[i, c] = rw * basis[c]
        # Householder: column j's reflector v_j = d[j:, j] (after the update), R's diagonal apart
        diag = ti.Vector.zero(ti.f64, TERMS)
        vnorm2 = ti.Vector.zero(ti.f64, TERMS)
        for j in range(TERMS):
            alpha, vv = reflect_column(d, j, k, TERMS)
            diag[j] = alpha
            vnorm2[j] = vv
        # R^T y = e0 (R[i, c] = d[i, c] above the diagonal, diag[i] on it)
        y = ti.Vector.zero(ti.f64, KMAX)
        for c in range(TERMS):
            s = 1.0 if c == 0 else 0.0
            for i in range(c):
                s -= d[i, c] * y[i]
            y[c] = s / diag[c]
        # Q [y, 0] = H_0 H_1 ... H_9 [y, 0]: the reflections in reverse order
        for step in range(TERMS):
            j = TERMS - 1 - step
            s = 0.0
            for i in range(j, k):
                s += d[i, j] * y[i]
            f = 2.0 * s / vnorm2[j]
            for i in range(j, k):
                y[i] -= f * d[i, j]
        for i in range(k):
            weight[q, i] = root_w[i] * y[i]
