"""Tool-center offset: each surface point moved by r_T along its normal projected on the rake face.

With C_i = -theta_i the spindle angle that brings point i under the tool, the rake-face normal in
the workpiece frame is n_T = (-cos(beta) sin(C), -cos(beta) cos(C), sin(beta)); the normal is
projected on the rake plane, n_hat = n - <n, n_T> n_T, normalised, and v_i = w_i + r_T n_tilde.

On the spindle axis (x = y = 0) the polar angle is undefined; tpkern takes theta = 0 there
(C = 0, the rake plane through the +x half of W), the value atan2(0, 0) gives, and says so in
its docs. Reference: the seed paper, Eqs. (5)-(8); NumPy twin
:func:`tpkern.testing.reference.tool_center_numpy` (sector reach:
:func:`tpkern.testing.reference.sector_reach_numpy`).
"""
import math

import taichi as ti

FLAG_NORMAL_IN_RAKE_NORMAL = 8  # n parallel to n_T: the projection vanishes
FLAG_NO_OWN_RAKE_PLANE = 16     # no tool center lies in its own rake plane (the rake's hole)


@ti.func
def rake_normal(theta: ti.f64, cos_beta: ti.f64, sin_beta: ti.f64):
    c_angle = -theta
    return ti.Vector([-cos_beta * ti.sin(c_angle), -cos_beta * ti.cos(c_angle), sin_beta])


@ti.func
def rake_normal_at(x: ti.f64, y: ti.f64, cos_beta: ti.f64, sin_beta: ti.f64):
    """rake_normal(polar_angle(x, y), ...) without the trigonometry: sin C = -y / rho and
    cos C = x / rho (C = 0 on the axis), equal to it within a few ulps."""
    sin_c = 0.0
    cos_c = 1.0
    rho = ti.sqrt(x * x + y * y)
    if rho > 0.0:
        sin_c = -y / rho
        cos_c = x / rho
    return ti.Vector([-cos_beta * sin_c, -cos_beta * cos_c, sin_beta])


@ti.func
def nose_frame(px: ti.f64, py: ti.f64, sin_beta: ti.f64):
    """The nose circle's frame at tool-center XY (px, py): u, the radial unit vector, and
    the XY part of e2 = (-sin b sin t, sin b cos t, cos b), the rake plane's upward
    direction (theta = 0 on the axis, as :func:`polar_angle`)."""
    theta = polar_angle(px, py)
    ux = ti.cos(theta)
    uy = ti.sin(theta)
    return ux, uy, -sin_beta * uy, sin_beta * ux


@ti.func
def polar_angle(x: ti.f64, y: ti.f64) -> ti.f64:
    theta = 0.0  # on the spindle axis: documented choice, C = 0
    if x != 0.0 or y != 0.0:
        theta = ti.atan2(y, x)
    return theta


@ti.kernel
def offset_to_tool_center(point_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                          point_normal: ti.types.ndarray(dtype=ti.f64, ndim=2),
                          tool_radius: ti.f64, rake_angle_rad: ti.f64, center_angle_steps: ti.i32,
                          by_ratios: ti.i32,
                          center_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                          point_flags: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """v = w + r_T n_tilde; with ``center_angle_steps`` > 0 the rake plane is re-taken at the
    polar angle of v until v stops moving, at most that many times (the tool sits at the
    center's angle: for beta != 0 the center lies off the point's radial plane; for beta = 0
    nothing changes). ``by_ratios`` 1 takes the first rake plane too from x / rho and
    y / rho (:func:`rake_normal_at`) instead of atan2, sin and cos: the same plane within a
    few ulps, five times faster; 0 keeps the seed's arithmetic, bit for bit."""
    cos_beta = ti.cos(rake_angle_rad)
    sin_beta = ti.sin(rake_angle_rad)
    for i in range(point_xyz.shape[0]):
        w = ti.Vector([point_xyz[i, 0], point_xyz[i, 1], point_xyz[i, 2]])
        n = ti.Vector([point_normal[i, 0], point_normal[i, 1], point_normal[i, 2]])
        v = w
        # the first step as the seed takes it (every path at rake 0 as before, bit for bit)
        # unless by ratios; the fixed-point steps without atan2, sin and cos
        n_t = ti.Vector.zero(ti.f64, 3)
        if by_ratios != 0:
            n_t = rake_normal_at(w[0], w[1], cos_beta, sin_beta)
        else:
            n_t = rake_normal(polar_angle(w[0], w[1]), cos_beta, sin_beta)
        for step in range(center_angle_steps + 1):
            if step > 0:
                n_t = rake_normal_at(v[0], v[1], cos_beta, sin_beta)
            n_hat = n - n.dot(n_t) * n_t
            length = n_hat.norm()
            if length < 1e-12:
                point_flags[i] |= FLAG_NORMAL_IN_RAKE_NORMAL
                length = 1.0
            moved = w + (tool_radius / length) * n_hat
            change = (moved - v).norm()
            v = moved
            # the steps contract by ~r_T |n_xy| / rho: converged to the last bit, stop
            if step > 0 and change <= 1e-15 * (1.0 + v.norm()):
                break
            if step == center_angle_steps and step > 0:
                # within ~r_T sin(beta) of the axis the steps need not converge: no tool
                # center there has this point in its own rake plane
                point_flags[i] |= FLAG_NO_OWN_RAKE_PLANE
        for c in ti.static(range(3)):
            center_xyz[i, c] = v[c]


@ti.kernel
def sector_reach(center_xyz: ti.types.ndarray(dtype=ti.f64, ndim=2),
                 sector_outer: ti.types.ndarray(dtype=ti.f64, ndim=1)):
    """Largest radius of the points in each of ``sector_outer.shape[0]`` angular sectors."""
    sectors = sector_outer.shape[0]
    for i in range(center_xyz.shape[0]):
        x = center_xyz[i, 0]
        y = center_xyz[i, 1]
        sector = ti.cast((polar_angle(x, y) + math.pi) / (2.0 * math.pi) * sectors, ti.i32)
        ti.atomic_max(sector_outer[ti.min(sector, sectors - 1)], ti.sqrt(x * x + y * y))
