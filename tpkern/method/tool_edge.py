"""The measured tool edge in the path: each tool center lifted so that the real edge, not
the nominal circle, touches the surface.

The path is first found for the nominal nose (radius r_T): every point has its tool center c
and its contact q on the surface. The contact angle phi_c is the angle of q - c in the rake
plane, from the tool axis (0 at the tip, positive towards +X, away from the spindle axis),
the frame of :mod:`tpkern.tool.edge`. An edge of radius r_T + delta(phi) touches the same surface
point when the center moves by delta(phi_c) along n~ (the normal projected onto the rake
plane, research notes section 4); the machine can move the center in Z only, and moving it
by dz changes the gap along the surface normal n by dz * n_z, while the edge's reach along n
grows by delta * |P n| (P: the projection onto the rake plane). So, to first order in delta,

    dz = delta(phi_c) * |P n| / n_z        (rake 0: |P n| / n_z = 1 / n~_z).

What first order leaves out: the support point of the edge r(phi) = r_T + delta(phi) in the
direction of the normal lies at phi_c + delta' / (r_T + delta - delta''), and reaches farther
by delta'^2 / (2 (r_T + delta - delta'')) (:func:`first_order_error`); for 40 nm of cos(3 phi)
on a 0.5 mm nose that is below 0.03 nm. tests/test_tool_edge.py checks the bound against the
exact support point.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ToolpathParameterError
from ..tool.edge import ToolEdge
from ..types import ToolPath

REFUSED_SHOWN = 3  # positions an error names


def rake_frame(x: np.ndarray, y: np.ndarray, rake_angle: float):
    """Per point: the radial direction e_r, the tool axis a (towards the tip, in the rake
    plane) and the rake-face normal n_T of the spindle angle C = -theta (conventions),
    each (M, 3)."""
    theta = np.arctan2(y, x)  # 0 on the axis, as the tool-center cloud takes it
    s, c = np.sin(theta), np.cos(theta)
    sb, cb = np.sin(np.radians(rake_angle)), np.cos(np.radians(rake_angle))
    zero = np.zeros_like(theta)
    e_r = np.column_stack([c, s, zero])
    axis = np.column_stack([s * sb, -c * sb, np.full_like(theta, -cb)])
    n_t = np.column_stack([s * cb, -c * cb, np.full_like(theta, sb)])
    return e_r, axis, n_t


def contact_angles(path: ToolPath) -> np.ndarray:
    """The contact angle phi_c of every path point, radians (NaN where it has no contact)."""
    return _angles_and_rake_normals(path)[0]


def _angles_and_rake_normals(path: ToolPath) -> tuple[np.ndarray, np.ndarray]:
    e_r, axis, n_t = rake_frame(path.x, path.y, path.tool.rake_angle)
    d = np.column_stack([path.cx - path.x, path.cy - path.y, path.cz - path.z])
    return (np.arctan2(np.einsum("ij,ij->i", d, e_r), np.einsum("ij,ij->i", d, axis)), n_t)


def edge_lift(path: ToolPath, edge: ToolEdge, normals: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """dz of every path point, mm: the first-order lift that puts the measured edge on the
    surface, and the contact angles it was read at; ``normals`` (M, 3) the unit surface
    normals at the contacts. A contact beyond the edge's reach (its included angle, or the
    measured span) is an error that names where."""
    phi, n_t = _angles_and_rake_normals(path)
    check_reach(path, edge, phi)
    in_plane = normals - np.einsum("ij,ij->i", normals, n_t)[:, None] * n_t
    lift = edge.delta(phi) * np.linalg.norm(in_plane, axis=1) / normals[:, 2]
    return np.where(np.isfinite(phi), lift, 0.0), phi


def check_reach(path: ToolPath, edge: ToolEdge, phi: np.ndarray) -> None:
    low, high = edge.reach
    with np.errstate(invalid="ignore"):
        beyond = np.flatnonzero((phi < low) | (phi > high))
    if beyond.size == 0:
        return
    worst = beyond[np.argmax(np.abs(phi[beyond]))]
    where = ", ".join(f"({path.cx[i]:.4f}, {path.cy[i]:.4f})" for i in beyond[:REFUSED_SHOWN])
    of = f"{edge.source}: " if edge.source else ""
    raise ToolpathParameterError(
        f"{of}the contact angle reaches {np.degrees(phi[worst]):.2f} deg at {beyond.size:,} path "
        f"point(s), beyond the tool edge's {np.degrees(low):.2f} ... {np.degrees(high):.2f} "
        f"deg (its included angle and measured span): the flank would cut there. First "
        f"contacts (x, y) mm: {where}; worst at ({path.cx[worst]:.4f}, {path.cy[worst]:.4f})")


def with_edge(path: ToolPath, edge: ToolEdge, normals: np.ndarray) -> ToolPath:
    """The path lifted for the measured edge (the contacts stay: they move by O(delta'))
    and its record in ``stats.edge``."""
    if abs(edge.radius - path.tool.radius) > 1e-9:
        raise ToolpathParameterError(
            f"the tool edge's nominal radius {edge.radius:.6f} mm is not the tool's "
            f"{path.tool.radius:.6f} mm")
    lift, phi = edge_lift(path, edge, normals)
    used = np.isfinite(phi)
    stats = dataclasses.replace(path.stats, edge={
        "radius_mm": edge.radius, "included_angle_deg": edge.included_angle,
        "contact_angle_deg": [float(np.degrees(phi[used].min(initial=0.0))),
                              float(np.degrees(phi[used].max(initial=0.0)))],
        "lift_nm": [float(lift.min() * 1e6), float(lift.max() * 1e6)]})
    return dataclasses.replace(path, z=path.z + lift, Z=path.Z + lift, stats=stats)


def first_order_error(edge: ToolEdge, phi: np.ndarray) -> np.ndarray:
    """How much farther the exact support point of the edge reaches than the first-order
    one at contact angles ``phi``, mm: delta'^2 / (2 (r + delta - delta'')), to leading
    order."""
    d1, d2 = edge.spline.derivative(1)(phi), edge.spline.derivative(2)(phi)
    return d1 ** 2 / (2.0 * (edge.radius_at(phi) - d2))
