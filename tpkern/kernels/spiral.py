"""Steady-X spiral: spindle angles, then tool-center XY.

The swept angle phi (degrees) advances by the angle step, or by less where the arc length
rho * step would pass the cap. The recurrence is serial (one pass to count, one to fill); where
the cap does not bind, phi = phi_base + m * step is formed by multiplication so no rounding
accumulates over 10^6 steps. The radius rho = r_out - feed * phi / 360 ends exactly at r_in.
NumPy twin: :func:`tpkern.testing.reference.spiral_numpy`.
"""
import math

import taichi as ti


@ti.func
def next_step(phi: ti.f64, r_out: ti.f64, feed: ti.f64, angle_step: ti.f64,
              max_arc: ti.f64) -> ti.f64:
    step = angle_step
    if max_arc > 0.0:
        rho = r_out - feed * phi / 360.0
        if rho > 0.0:
            step = ti.min(step, max_arc / rho * (180.0 / math.pi))
    return step


@ti.kernel
def sweep_angles(r_out: ti.f64, feed: ti.f64, angle_step: ti.f64, max_arc: ti.f64,
                 phi_total: ti.f64, write: ti.i32, n_max: ti.i32,
                 state: ti.types.ndarray(dtype=ti.f64, ndim=1),
                 phi_out: ti.types.ndarray(dtype=ti.f64, ndim=1)) -> ti.i32:
    """Count (write=0) or fill (write=1) up to n_max swept angles, going on from ``state``.

    ``state`` = (phi, phi_base, m, finished) of the next point; (0, 0, 0, 0) is the start. It
    is updated, so a sweep can be cut into segments that give exactly the same angles.
    """
    count = 0
    ti.loop_config(serialize=True)
    for _ in range(1):
        phi = state[0]
        phi_base = state[1]
        m = ti.cast(state[2], ti.i32)
        running = state[3] == 0.0
        while running and count < n_max:
            if write != 0:
                phi_out[count] = phi
            count += 1
            if phi >= phi_total:
                running = False
            else:
                step = next_step(phi, r_out, feed, angle_step, max_arc)
                if step == angle_step:
                    m += 1
                    phi = phi_base + m * angle_step
                else:
                    phi = phi + step
                    phi_base = phi
                    m = 0
                # the last point sits exactly on r_in; a sliver step under 1e-9 deg is merged
                if phi > phi_total - 1e-9:
                    phi = phi_total
        state[0] = phi
        state[1] = phi_base
        state[2] = ti.cast(m, ti.f64)
        state[3] = 0.0 if running else 1.0
    return count


@ti.kernel
def spiral_points(phi: ti.types.ndarray(dtype=ti.f64, ndim=1), r_out: ti.f64, feed: ti.f64,
                  start_angle: ti.f64, direction: ti.f64,
                  spindle_c: ti.types.ndarray(dtype=ti.f64, ndim=1),
                  center_xy: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    for i in range(phi.shape[0]):
        rho = r_out - feed * phi[i] / 360.0
        c = start_angle + direction * phi[i]
        theta = -c * (math.pi / 180.0)
        spindle_c[i] = c
        center_xy[i, 0] = rho * ti.cos(theta)
        center_xy[i, 1] = rho * ti.sin(theta)
