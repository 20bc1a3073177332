"""Spiral probe scans: their own triangulation, normals from it, and resampling onto a grid.

An on-machine probe scans along a spiral, so its points come in scan order with a turn
structure: the point one turn further in follows 360 degrees of spindle angle later. Zipping
the scan against itself shifted by one turn triangulates the strip between neighbouring turns
in O(N) (shortest-diagonal stitching), with no global Delaunay. From those triangles:

- ``triangulation_normals``: each point's normal as the weighted sum of the normals of its
  faces, weighted by the face's angle at the point (in XY). The seed paper's reference [17]
  method.
- ``resample_to_grid``: the scan interpolated onto a Cartesian grid (the seed's "Cartesian grid
  interpolated from spiral", used with k_n = 13), by a local quadratic least-squares fit of
  the nearest scan points at every node.
"""
from __future__ import annotations

import numpy as np

from .. import runtime
from ..errors import CloudGeometryError
from ..kernels import stitch


def scan_angles(points: np.ndarray) -> np.ndarray:
    """Unwrapped polar angle of each scan point, degrees, increasing along the scan.

    The scan may turn either way; the angle is returned so that it grows.
    """
    theta = np.unwrap(np.arctan2(points[:, 1], points[:, 0]))
    if theta[-1] < theta[0]:
        theta = -theta
    return np.degrees(theta)


def zipper_triangles(points: np.ndarray) -> np.ndarray:
    """Triangles (M, 3) between each turn of a spiral scan and the next one.

    The scan (the outer side) is stitched to the scan one turn further on (the inner side) by
    the shortest-diagonal rule, in a serial kernel: every advance on either side closes one
    triangle.
    """
    runtime.ensure_initialized()
    points = np.ascontiguousarray(points, dtype=np.float64)
    phi = scan_angles(points)
    if phi[-1] - phi[0] < 360.0:
        raise CloudGeometryError("the spiral scan covers less than one turn; no turn structure")
    inner_first = int(np.searchsorted(phi, phi[0] + 360.0))
    outer_count = int(np.searchsorted(phi, phi[-1] - 360.0, side="right"))
    triangles = np.empty((outer_count + len(points) - inner_first, 3), dtype=np.int32)
    written = stitch.stitch_turns(points, outer_count, inner_first, triangles)
    return triangles[:written]


def triangulation_normals(points: np.ndarray, triangles: np.ndarray | None = None) -> np.ndarray:
    """Normals of a spiral scan from its own triangulation, oriented n_z > 0.

    Each point's normal is the sum of the unit normals of its faces weighted by the face's
    angle at the point, the angle measured in the XY plane: the surface is a height field over
    XY, and there an inner point's angles make up exactly 360 degrees. (Measured on z1 b = 3,
    dr = ds = 8.7 um: XY angles 3.283E-3 deg mean error, 3-D angles 3.421E-3, Max's weights
    3.975E-3, areas 9.28E-3.) Slivers are left out, and the few points whose faces make no
    proper fan (the innermost turns, at the axis) take a local quadratic fit's normal.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    tri = zipper_triangles(points) if triangles is None else triangles
    normal = np.zeros_like(points)
    fan = np.zeros(len(points))  # the XY angles at each point: 360 deg inside, 180 at the rim
    for corner in range(3):
        i = tri[:, corner]
        e1 = points[tri[:, (corner + 1) % 3]] - points[i]
        e2 = points[tri[:, (corner + 2) % 3]] - points[i]
        face = np.cross(e1, e2)
        face /= np.linalg.norm(face, axis=1, keepdims=True) * np.sign(face[:, 2:3])
        angle = np.abs(np.arctan2(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0],
                                  e1[:, 0] * e2[:, 0] + e1[:, 1] * e2[:, 1]))
        # a sliver (collinear in XY: the last turns at the axis) has no height-field normal
        angle[~(face[:, 2] > MIN_FACE_NZ)] = 0.0
        fan += np.bincount(i, weights=angle, minlength=len(points))
        for axis in range(3):
            normal[:, axis] += np.bincount(i, weights=face[:, axis] * angle, minlength=len(points))
    length = np.linalg.norm(normal, axis=1)
    # a point whose faces do not make a proper fan (the innermost turns at the axis, where
    # the triangles degenerate) takes a local quadratic fit's normal instead
    proper = (np.abs(fan - 2 * np.pi) < FAN_TOLERANCE) | (np.abs(fan - np.pi) < FAN_TOLERANCE)
    from .neighbours import typical_spacing

    at_axis = np.hypot(points[:, 0], points[:, 1]) < AXIS_SPACINGS * typical_spacing(points)
    odd = (~proper & at_axis) | (length == 0)
    if odd.any():
        from .normals import quadratic_fit_normals

        normal[odd] = quadratic_fit_normals(points)[odd]
        length[odd] = 1.0
    return normal / length[:, None]


MIN_FACE_NZ = 0.05     # faces steeper than ~87 deg are slivers, not the surface
FAN_TOLERANCE = 0.02   # rad: a point's face angles must sum to 2 pi (inside) or pi (rim)
AXIS_SPACINGS = 20.0   # ... checked within this many point spacings of the axis
