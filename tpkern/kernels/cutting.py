"""The surface a tool path cuts: the lower envelope of the tool nose along the path.

For rake angle 0 the nose is an arc of radius r_T in the radial-Z plane through the tool
center. A surface point at polar angle theta is passed by the tool whenever the spindle
angle is C = -theta (mod 360), once per turn; on each pass the path is interpolated linearly
at that C (binary search in the continuous C of the path), and the nose bottom there is
z_c - sqrt(r_T^2 - (rho_p - X)^2). The cut surface is the lowest of all passes within
r_T of the point: the feed marks (scallops) included. A measured edge (tpkern.tool.edge) replaces
the arc by its profile: heights below the center at uniform radial offsets, interpolated
linearly (profile_step > 0; 0 keeps the exact arc). NumPy twin:
:func:`tpkern.testing.reference.cut_heights_numpy`.
"""
import math

import taichi as ti


@ti.func
def path_at(c_value: ti.f64, path_c: ti.template(), n: ti.i32):
    """Index i and fraction t with path_c[i] <= c_value <= path_c[i+1] (increasing C)."""
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if path_c[mid] <= c_value:
            lo = mid
        else:
            hi = mid
    t = (c_value - path_c[lo]) / (path_c[hi] - path_c[lo])
    return lo, t


@ti.func
def nose_below(d: ti.f64, tool_radius: ti.f64, profile: ti.template(), first: ti.f64,
               step: ti.f64):
    """How far below the center the nose reaches at radial offset d (inf: not at all)."""
    below = ti.math.inf
    if step == 0.0:
        if ti.abs(d) < tool_radius:
            below = ti.sqrt(tool_radius * tool_radius - d * d)
    else:
        u = (d - first) / step
        last = profile.shape[0] - 1
        if u >= 0.0 and u <= last:
            i = ti.min(ti.cast(ti.floor(u), ti.i32), last - 1)
            t = u - i
            below = -(profile[i] + t * (profile[i + 1] - profile[i]))
    return below


@ti.kernel
def cut_heights(node_xy: ti.types.ndarray(dtype=ti.f64, ndim=2),
                path_c: ti.types.ndarray(dtype=ti.f64, ndim=1),
                path_x: ti.types.ndarray(dtype=ti.f64, ndim=1),
                path_z: ti.types.ndarray(dtype=ti.f64, ndim=1),
                tool_radius: ti.f64, node_z: ti.types.ndarray(dtype=ti.f64, ndim=1),
                profile: ti.types.ndarray(dtype=ti.f64, ndim=1), profile_first: ti.f64,
                profile_step: ti.f64):
    """path_c increasing (degrees), path_x the tool-center radius, path_z the center height;
    profile: the edge's heights (negative, below the center) from profile_first by
    profile_step mm of radial offset (step 0: the arc of tool_radius)."""
    n = path_c.shape[0]
    c_first = path_c[0]
    c_last = path_c[n - 1]
    for q in range(node_xy.shape[0]):
        rho = ti.sqrt(node_xy[q, 0] ** 2 + node_xy[q, 1] ** 2)
        theta = 0.0
        if rho > 0.0:
            theta = ti.atan2(node_xy[q, 1], node_xy[q, 0]) * (180.0 / math.pi)
        # the first C >= c_first with C = -theta (mod 360)
        c_value = c_first + ((-theta - c_first) % 360.0)
        lowest = ti.math.inf
        while c_value <= c_last:
            i, t = path_at(c_value, path_c, n)
            x = path_x[i] + t * (path_x[i + 1] - path_x[i])
            below = nose_below(rho - x, tool_radius, profile, profile_first, profile_step)
            if below < ti.math.inf:
                z = path_z[i] + t * (path_z[i + 1] - path_z[i])
                lowest = ti.min(lowest, z - below)
            c_value += 360.0
        node_z[q] = lowest
