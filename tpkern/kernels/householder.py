"""One Householder step of a QR factorisation, shared by the least-squares kernels.

Column j of the k x terms design d (rows j..k-1) becomes its reflector v_j (d[j, j] shifted
by alpha), the columns to its right are reflected, and alpha (R's diagonal entry) and |v_j|^2
are returned. Reference: Golub & Van Loan, Matrix Computations, 5.1-5.2.
"""
import taichi as ti


@ti.func
def reflect_column(d: ti.template(), j, k, terms: ti.template()):
    """Reflect column j of d (rows j..k-1) onto R's diagonal; returns (alpha, |v_j|^2)."""
    norm2 = 0.0
    for i in range(j, k):
        norm2 += d[i, j] * d[i, j]
    alpha = -ti.sqrt(norm2)
    if d[j, j] < 0:
        alpha = -alpha
    d[j, j] -= alpha
    vv = norm2 - 2.0 * alpha * (d[j, j] + alpha) + alpha * alpha  # |d[j:, j]|^2 now
    for c in range(j + 1, terms):
        s = 0.0
        for i in range(j, k):
            s += d[i, j] * d[i, c]
        f = 2.0 * s / vv
        for i in range(j, k):
            d[i, c] -= f * d[i, j]
    return alpha, vv
