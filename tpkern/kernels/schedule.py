"""The phase-plane passes of a time-optimal schedule along a fixed path.

On a grid s_0 ... s_n of the path parameter, u_i = (ds/dt)^2 at the points and x_i = d2s/dt2
constant over segment i, so u_{i+1} = u_i + 2 ds_i x_i. Every axis j bounds x_i through
|a_ij x_i + b_ij u_i| <= c_j (a = q_j', b = q_j'', c the acceleration limit), collocated at
point i. ``ceiling`` holds the largest u each point allows by itself (the velocity limits and
the acceleration's own bound); :func:`backward_pass` lowers it to what can still stop in time
and :func:`forward_pass` then accelerates as hard as the limits allow under it. Both loops
run point after point (serialized); each step is a closed form. NumPy twin:
:func:`tpkern.controller.schedule.passes_numpy`.
"""
import taichi as ti


@ti.kernel
def backward_pass(ds: ti.types.ndarray(dtype=ti.f64, ndim=1),
                  slope: ti.types.ndarray(dtype=ti.f64, ndim=2),
                  reach: ti.types.ndarray(dtype=ti.f64, ndim=2),
                  ceiling: ti.types.ndarray(dtype=ti.f64, ndim=1)):
    """ceiling[i] <= the largest u_i from which some admissible x_i reaches ceiling[i + 1],
    from the end towards the start. ``slope[i, j]`` = b/a and ``reach[i, j]`` = c/|a| of
    axis j at point i (reach = inf where the axis does not bound x)."""
    n = ceiling.shape[0]
    m = slope.shape[1]
    ti.loop_config(serialize=True)
    for step in range(n - 1):
        i = n - 2 - step
        bound = ceiling[i]
        for j in range(m):
            # x_i >= -reach - slope u_i  <=>  u_i (1 - 2 ds slope) <= u_{i+1} + 2 ds reach
            coefficient = 1.0 - 2.0 * ds[i] * slope[i, j]
            if coefficient > 0.0 and reach[i, j] < ti.math.inf:
                bound = ti.min(bound, (ceiling[i + 1] + 2.0 * ds[i] * reach[i, j])
                               / coefficient)
        ceiling[i] = ti.max(bound, 0.0)


@ti.kernel
def forward_pass(ds: ti.types.ndarray(dtype=ti.f64, ndim=1),
                 slope: ti.types.ndarray(dtype=ti.f64, ndim=2),
                 reach: ti.types.ndarray(dtype=ti.f64, ndim=2),
                 ceiling: ti.types.ndarray(dtype=ti.f64, ndim=1),
                 u: ti.types.ndarray(dtype=ti.f64, ndim=1)):
    """u[i + 1] = min(ceiling[i + 1], u_i + 2 ds x_max(u_i)) from u[0] on, with x_max the
    smallest upper bound reach - slope u_i of the axes (inf where none binds)."""
    n = u.shape[0]
    m = slope.shape[1]
    ti.loop_config(serialize=True)
    for i in range(n - 1):
        top = ti.math.inf
        for j in range(m):
            if reach[i, j] < ti.math.inf:
                top = ti.min(top, reach[i, j] - slope[i, j] * u[i])
        nxt = ceiling[i + 1]
        if top < ti.math.inf:
            nxt = ti.min(nxt, u[i] + 2.0 * ds[i] * top)
        u[i + 1] = ti.max(nxt, 0.0)
