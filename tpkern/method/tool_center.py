"""Tool-center cloud: surface points offset by the nose radius in the rake plane (method step 4)."""
from __future__ import annotations

import numpy as np

from .. import runtime
from ..errors import CloudGeometryError
from ..kernels import offset
from ..types import Tool

# fixed-point steps to the center's own rake plane (beta != 0), until v stops moving: each
# step contracts the angle's error by ~r_T |n_xy| / rho, so a sloped surface at 30 deg rake
# needs ~10 at rho = 5 mm (4 steps had left 1.9 nm there); the cap bounds the steps near the
# axis, where the contact solve takes over
CENTER_ANGLE_STEPS = 64


def tool_center_cloud(points: np.ndarray, normals: np.ndarray, tool: Tool = Tool(), *,
                      center_rake_plane: bool = False, with_own_plane: bool = False):
    """Tool-center points v_i = w_i + r_T * n_tilde_i.

    n_tilde_i is the unit normal projected onto the rake-face plane of the spindle angle
    C_i = -theta_i that brings point i under the tool. For rake angle 0 the rake plane is the
    radial-Z plane through the point, so the center moves radially and in Z only. On the
    spindle axis (x = y = 0) theta is undefined and taken as 0.

    With ``center_rake_plane`` the rake plane is the one of the spindle angle that brings the
    tool *center* under the tool (C = -theta(v), found by fixed-point steps): the nose then
    lies exactly in its own rake plane, which for beta != 0 the seed's choice (the point's
    angle) only approximates. For beta = 0 both are the same.

    Parameters
    ----------
    points : ndarray (N, 3)
        Surface points, mm.
    normals : ndarray (N, 3)
        Unit normals, n_z > 0.
    tool : Tool
        Nose radius (mm) and rake angle (degrees).

    with_own_plane : bool
        Also return a boolean mask (N,): False where no tool center has the point in its own
        rake plane (within about r_T sin(beta) of the axis the steps find none); the
        interpolation must leave those centers out, the contact solve covers them.

    Returns
    -------
    ndarray (N, 3)
        Tool centers, mm (and the mask, with ``with_own_plane``).

    Examples
    --------
    >>> import numpy as np, tpkern
    >>> w = np.array([[1.0, 0.0, 0.0]]); n = np.array([[0.0, 0.0, 1.0]])
    >>> tpkern.tool_center_cloud(w, n, tpkern.Tool(radius=0.5))
    array([[1. , 0. , 0.5]])
    """
    return offset_cloud(points, normals, tool, center_rake_plane=center_rake_plane,
                        with_own_plane=with_own_plane)


def offset_cloud(points: np.ndarray, normals: np.ndarray, tool: Tool = Tool(), *,
                 center_rake_plane: bool = False, with_own_plane: bool = False,
                 by_ratios: bool = False):
    """:func:`tool_center_cloud`, and with ``by_ratios`` the rake plane's sine and cosine
    taken as y / rho and x / rho rather than from atan2, sin and cos: the same centers
    within a few ulps (1e-15 mm), five times faster. Gridded clouds take it; the default
    keeps the seed's arithmetic to the bit. (Internal: the public function keeps 0.2.0's
    signature.)"""
    runtime.ensure_initialized()
    points = np.ascontiguousarray(points, dtype=np.float64)
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    if points.shape != normals.shape or points.ndim != 2 or points.shape[1] != 3:
        raise CloudGeometryError(
            f"points {points.shape} and normals {normals.shape} must both have shape (N, 3)")
    centers = np.empty_like(points)
    flags = np.zeros(points.shape[0], dtype=np.int32)
    steps = CENTER_ANGLE_STEPS if center_rake_plane and tool.rake_angle != 0 else 0
    offset.offset_to_tool_center(points, normals, float(tool.radius),
                                 float(np.deg2rad(tool.rake_angle)), steps, int(by_ratios),
                                 centers, flags)
    bad = (np.flatnonzero(flags & offset.FLAG_NORMAL_IN_RAKE_NORMAL) if flags.any()
           else flags[:0])
    if bad.size:
        x, y, _ = points[bad[0]]
        raise CloudGeometryError(
            f"{bad.size} normal(s) parallel to the rake-face normal, no offset direction; "
            f"first at x = {x:.6f} mm, y = {y:.6f} mm")
    if with_own_plane:
        return centers, (flags & offset.FLAG_NO_OWN_RAKE_PLANE) == 0
    return centers
