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


REFINED = 3  # local maxima of the envelope scan refined


def exact_envelope_height(surface, xy: np.ndarray, tool_radius: float,
                          rake_angle: float = 0.0, samples: int = 181,
                          iterations: int = 60) -> np.ndarray:
    """Exact tool-center height over an analytic surface, independently of the method.

    The nose is the circle of radius r_T about the center c = (p, z_c) in the rake-face plane
    of the spindle angle C = -theta(p) (normal n_T of the conventions); it spans the radial
    unit vector u and e2 = n_T x u = (-sin b sin t, sin b cos t, cos b). z_c is the lowest
    height at which no point of the circle dips below the surface:
    z_c = max over phi in (-pi, 0) of f(p + r cos(phi) u + r sin(phi) e2_xy) - r sin(phi) e2_z,
    found on a grid of ``samples`` angles over the whole lower half circle, its REFINED best
    local maxima each refined by golden-section search (to ~1e-13 rad): the global maximum,
    which a search kept near one contact would miss where a sloped surface meets the far end
    of the nose.
    For rake angle 0 this is max_s f(p + s u) + sqrt(r^2 - s^2).
    """
    xy = np.asarray(xy, dtype=np.float64)
    theta = np.where((xy[:, 0] == 0) & (xy[:, 1] == 0), 0.0, np.arctan2(xy[:, 1], xy[:, 0]))
    beta = np.radians(rake_angle)
    u = np.column_stack([np.cos(theta), np.sin(theta)])
    e2 = np.column_stack([-np.sin(beta) * np.sin(theta), np.sin(beta) * np.cos(theta)])
    e2z = np.cos(beta)

    def g(phi):
        x = xy[:, 0, None] + tool_radius * (np.cos(phi) * u[:, 0, None]
                                            + np.sin(phi) * e2[:, 0, None])
        y = xy[:, 1, None] + tool_radius * (np.cos(phi) * u[:, 1, None]
                                            + np.sin(phi) * e2[:, 1, None])
        return surface.height(x, y) - tool_radius * np.sin(phi) * e2z

    out = np.empty(xy.shape[0])
    step = np.pi / (samples - 1)
    grid = np.linspace(-np.pi, 0.0, samples)
    for start in range(0, xy.shape[0], 20_000):
        part = slice(start, start + 20_000)
        sub = xy[part]
        xy_full, u_full, e2_full = xy, u, e2
        xy, u, e2 = sub, u_full[part], e2_full[part]
        values = g(grid[None, :])
        # the global maximum: every one of the REFINED best local maxima of the scan is
        # refined (two peaks closer than the scan can tell apart are both tried)
        padded = np.pad(values, ((0, 0), (1, 1)), constant_values=-np.inf)
        peaks = (values >= padded[:, :-2]) & (values >= padded[:, 2:])
        ranked = np.argsort(np.where(peaks, -values, np.inf), axis=1, kind="stable")
        result = np.full(sub.shape[0], -np.inf)
        for c in range(REFINED):
            best = grid[ranked[:, c]]
            lo, hi = np.maximum(best - step, -np.pi), np.minimum(best + step, 0.0)
            ratio = (np.sqrt(5.0) - 1.0) / 2.0
            a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
            ga, gb = g(a[:, None])[:, 0], g(b[:, None])[:, 0]
            for _ in range(iterations):
                left = ga > gb  # the maximum lies in [lo, b]
                hi = np.where(left, b, hi)
                lo = np.where(left, lo, a)
                a_new = hi - ratio * (hi - lo)
                b_new = lo + ratio * (hi - lo)
                a, b = a_new, b_new
                ga, gb = g(a[:, None])[:, 0], g(b[:, None])[:, 0]
            found = np.maximum(ga, gb)
            real = peaks[np.arange(sub.shape[0]), ranked[:, c]] | (c == 0)
            result = np.where(real, np.maximum(result, found), result)
        out[part] = result
        xy, u, e2 = xy_full, u_full, e2_full
    return out
