"""The axis zone of a tiled run: the points around the spindle axis, read whole, and the
exact contact solve of :func:`tpkern.method.axis_zone.solve_axis_zone` on them.

The zone is small (around a rake angle's hole, a fold, the band where the tool-center surface
is singular), so its points are read into memory with their normals; the window is doubled
until it holds everything the zone's ring checks read, and then the zone is what the whole
cloud in memory gives.
"""
from __future__ import annotations

import numpy as np

from ..io.chunked import Tile
from ..method.axis_zone import AXIS_FIT_POINTS, axis_slope2, axis_zone_from, solve_axis_zone
from ..method.contact import FIT_NEIGHBOURS
from ..method.neighbours import nearest_neighbours
from ..method.spiral import angles_to_points, swept_angles
from .schedulers import KERNEL_LOCK

AXIS_WINDOW_SPACINGS = 16.0   # the axis zone's points reach this far beyond what it needs


def axis_window(cloud, half_width: float, around: np.ndarray, k: int) -> np.ndarray:
    """The cloud's points in whole units covering the square |x|, |y| <= half_width,
    widened until each XY of ``around`` sees its k nearest points inside it (a dropout at the
    axis pushes them out), as the whole cloud would."""
    while True:
        corners = np.array([[-half_width, -half_width], [half_width, half_width]])
        (uy0, uy1), (ux0, ux1) = cloud.unit_of(corners)
        tile = Tile(-1, int(uy0), int(uy1) + 1, int(ux0), int(ux1) + 1)
        points = cloud.window(tile, 0.0).points
        whole = (tile.uy0 == 0 and tile.ux0 == 0 and tile.uy1 >= cloud.units[0]
                 and tile.ux1 >= cloud.units[1])
        if points.shape[0] >= k:
            with KERNEL_LOCK:
                _, dist = nearest_neighbours(points, k, query=around)
            need = float((np.abs(around).max(axis=1) + dist[:, -1]).max())
            if need < half_width or whole:
                return points
        elif whole:
            return points
        half_width *= 2.0


def spiral_within(spiral, checkpoints: np.ndarray, radius: float):
    """Path rows and XY of the spiral points within ``radius`` of the axis."""
    rows, xy = [], []
    for j in reversed(range(checkpoints.shape[0] - 1)):  # the path ends at the axis
        first, last = int(checkpoints[j, 0]), int(checkpoints[j + 1, 0])
        _, part = angles_to_points(spiral, swept_angles(spiral, checkpoints[j, 1:].copy(),
                                                        last - first))
        inside = np.flatnonzero(np.hypot(part[:, 0], part[:, 1]) < radius)
        rows.append(first + inside)
        xy.append(part[inside])
        if inside.size < part.shape[0]:
            break
    return np.concatenate(rows[::-1]), np.concatenate(xy[::-1])


def tiled_axis_zone(cloud, work, spiral, checkpoints: np.ndarray, method, tool,
                    used: int, envelope: bool = False) -> int:
    """Solve the axis zone and write its rows into the work store; returns its points. With
    ``envelope`` the spiral points near a mark are left to the envelope, which answers for
    those inside the zone (as in memory)."""
    spacing = work.cloud_spacing(used)
    near_axis = axis_window(cloud, AXIS_WINDOW_SPACINGS * spacing, np.zeros((1, 2)),
                            AXIS_FIT_POINTS)
    start = axis_zone_from(float(work.whole("fold").max()), axis_slope2(near_axis), spacing,
                           tool)
    if start == 0.0:
        return 0
    gather = 2.0 * start + tool.radius
    while True:
        rows, xy = spiral_within(spiral, checkpoints, gather)
        width = tool.radius + AXIS_WINDOW_SPACINGS * spacing
        points = axis_window(cloud, gather + width, np.zeros((1, 2)), FIT_NEIGHBOURS)
        with KERNEL_LOCK:
            normals = method.surface_normals(points)
        skip = work.rows_of("env_state", rows) > 0 if envelope else None
        zone = solve_axis_zone(points, normals, xy, work.heights_at(rows), tool, start,
                               spacing, spiral.r_out, lock=KERNEL_LOCK, skip=skip)
        if zone.reach < gather or gather >= 0.5 * spiral.r_out:
            break
        gather *= 2.0
    if zone.rows.size:
        work.write_rows(rows[zone.rows], zone.values)
    if envelope:
        envelope_within(work, rows, xy, zone.radius)
    return int(zone.rows.size)


def envelope_within(work, rows: np.ndarray, xy: np.ndarray, radius: float) -> None:
    """The envelope's heights at its spiral points inside the zone that do not take it yet:
    there the interpolation is not to be trusted (Envelopes.within, in memory)."""
    from .tiled_envelope import STATE_NEAR, STATE_TAKEN

    inside = rows[(np.hypot(xy[:, 0], xy[:, 1]) < radius)
                  & (work.rows_of("env_state", rows) == STATE_NEAR)]
    if inside.size:
        work.write_rows(inside, work.rows_of("env_values", inside))
        work.write_rows(inside, np.full(inside.size, STATE_TAKEN, dtype=np.int8), "env_state")
