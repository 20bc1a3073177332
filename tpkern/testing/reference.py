"""NumPy / SciPy twins of tpkern's kernels: the independent references of the tests.

They are written for clarity, not speed, and share no code with the kernels.
"""
from __future__ import annotations

import numpy as np


def knn_brute_force(points: np.ndarray, k: int, query: np.ndarray | None = None) -> np.ndarray:
    """k nearest points in XY by sorting all distances, ties by index: (M, k) indices."""
    query = points if query is None else query
    d2 = ((query[:, None, :2] - points[None, :, :2]) ** 2).sum(axis=-1)
    order = np.lexsort((np.broadcast_to(np.arange(points.shape[0]), d2.shape), d2), axis=-1)
    return order[:, :k]


def normals_numpy(points: np.ndarray, neighbours: np.ndarray) -> np.ndarray:
    """Plane-fit normals with numpy.linalg.eigh over given neighbour indices (M, k)."""
    nb = points[neighbours]
    d = nb - nb.mean(axis=1, keepdims=True)
    _, vec = np.linalg.eigh(np.einsum("nki,nkj->nij", d, d))
    n = vec[:, :, 0]
    return n * np.sign(n[:, 2:3])


def tool_center_numpy(points: np.ndarray, normals: np.ndarray, radius: float,
                      rake_angle: float = 0.0) -> np.ndarray:
    """v = w + r_T n_tilde with the rake-face normal of C = -theta (theta = 0 on the axis)."""
    on_axis = (points[:, 0] == 0) & (points[:, 1] == 0)
    theta = np.where(on_axis, 0.0, np.arctan2(points[:, 1], points[:, 0]))
    c = -theta
    beta = np.deg2rad(rake_angle)
    n_t = np.column_stack([-np.cos(beta) * np.sin(c), -np.cos(beta) * np.cos(c),
                           np.full_like(c, np.sin(beta))])
    n_hat = normals - np.sum(normals * n_t, axis=1, keepdims=True) * n_t
    return points + radius * n_hat / np.linalg.norm(n_hat, axis=1, keepdims=True)


def spiral_numpy(r_out: float, feed: float, angle_step: float, r_in: float = 0.0,
                 start_angle: float = 0.0, direction: int = 1):
    """Steady-X spiral without an arc cap: (C in degrees, xy in mm)."""
    phi_total = (r_out - r_in) * 360.0 / feed
    count = int(np.floor(phi_total / angle_step + 1e-9))
    phi = np.arange(count + 1) * angle_step
    if phi_total - phi[-1] > 1e-9:
        phi = np.append(phi, phi_total)
    phi[-1] = min(phi[-1], phi_total)
    rho = r_out - feed * phi / 360.0
    c = start_angle + direction * phi
    theta = -np.deg2rad(c)
    return c, np.column_stack([rho * np.cos(theta), rho * np.sin(theta)])


def linear_scipy(centers: np.ndarray, values: np.ndarray, query_xy: np.ndarray) -> np.ndarray:
    """scipy's Delaunay-linear interpolation (LinearNDInterpolator, i.e. griddata)."""
    from scipy.interpolate import LinearNDInterpolator

    return LinearNDInterpolator(centers[:, :2], values)(query_xy)


def faithful_toolpath_z(points: np.ndarray, xy: np.ndarray, radius: float = 1.0,
                        k: int = 5) -> np.ndarray:
    """The seed's method with cKDTree, eigh and Delaunay-linear: tool-center z at ``xy``."""
    from scipy.spatial import cKDTree

    _, idx = cKDTree(points[:, :2]).query(points[:, :2], k=k)
    centers = tool_center_numpy(points, normals_numpy(points, idx), radius)
    return linear_scipy(centers, centers[:, 2], xy)
