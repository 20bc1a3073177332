"""The flank fits' cubic: its ten terms in (dx, dy), the normal equations' Cholesky solve, and
a fit's height at a point."""
import taichi as ti

TERMS = 10           # cubic in dx, dy
DEGREE_OF = (0, 1, 1, 2, 2, 2, 3, 3, 3, 3)
POWERS = [(d - e, e) for d in range(4) for e in range(d + 1)]  # term t is u^a v^b
# normal matrix entry (s, t): the moment of u^(a_s + a_t) v^(b_s + b_t), the moments of
# degree D sitting from D (D + 1) / 2 on (as the terms)
MOMENT_OF = [[(a + c + b + d) * (a + c + b + d + 1) // 2 + b + d for c, d in POWERS]
             for a, b in POWERS]


@ti.func
def cubic_row(u: ti.f64, v: ti.f64):
    return ti.Vector([1.0, u, v, u * u, u * v, v * v, u * u * u, u * u * v, u * v * v,
                      v * v * v])


@ti.func
def solve_terms(a, b):
    """x with a x = b for the symmetric positive definite TERMS x TERMS normal equations:
    Cholesky, unrolled (no pivoting needed: a is a Gram matrix of independent columns), each
    pivot's reciprocal taken once (a division costs several multiplications)."""
    low = ti.Matrix.zero(ti.f64, TERMS, TERMS)
    inv = ti.Vector.zero(ti.f64, TERMS)
    for j in ti.static(range(TERMS)):
        d = a[j, j]
        for k in ti.static(range(j)):
            d -= low[j, k] * low[j, k]
        low[j, j] = ti.sqrt(ti.max(d, 1e-300))
        inv[j] = 1.0 / low[j, j]
        for i in ti.static(range(j + 1, TERMS)):
            v = a[i, j]
            for k in ti.static(range(j)):
                v -= low[i, k] * low[j, k]
            low[i, j] = v * inv[j]
    y = ti.Vector.zero(ti.f64, TERMS)
    for i in ti.static(range(TERMS)):
        v = b[i]
        for k in ti.static(range(i)):
            v -= low[i, k] * y[k]
        y[i] = v * inv[i]
    x = ti.Vector.zero(ti.f64, TERMS)
    for step in ti.static(range(TERMS)):
        i = ti.static(TERMS - 1 - step)
        v = y[i]
        for k in ti.static(range(i + 1, TERMS)):
            v -= low[k, i] * x[k]
        x[i] = v * inv[i]
    return x


@ti.func
def reciprocal_root(d2):
    """1 / the 21st distance, from its square: every route takes it from here, the same bits."""
    return 1.0 / ti.sqrt(ti.max(d2, 1e-300))


@ti.func
def jet_height(smooth_xyz: ti.template(), jet: ti.template(), s: ti.i32, x: ti.f64, y: ti.f64):
    dx = x - smooth_xyz[s, 0]
    dy = y - smooth_xyz[s, 1]
    row = cubic_row(dx, dy)
    z = smooth_xyz[s, 2]
    fit = ti.cast(smooth_xyz[s, 3], ti.i32)  # the point's row in the cloud, and its fit's
    for t in ti.static(range(TERMS)):
        z += jet[fit, t] * row[t]
    return z
