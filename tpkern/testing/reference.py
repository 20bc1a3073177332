"""NumPy / SciPy twins of tpkern's kernels: the independent references of the tests.

They are written for clarity, not speed, and share no code with the kernels (the contact
solve's neighbour search excepted, see :func:`contact_heights_numpy`). Each kernel module's
banner names its twin here:

=========================  ============================================================
kernel                     twin
=========================  ============================================================
hashgrid (kNN)             :func:`knn_brute_force`
covariance (plane fits)    :func:`normals_numpy`
offset (tool centers)      :func:`tool_center_numpy`; sector reach :func:`sector_reach_numpy`
spiral                     :func:`spiral_numpy`
interpolate (Delaunay)     :func:`linear_scipy`
cubicfit                   :func:`cubic_weights_numpy`
resample (quadratic jets)  :func:`quadratic_fit_numpy`
smooth (local regression)  :func:`local_polynomial_numpy`
contact (exact solve)      :func:`contact_heights_numpy`
cutting (nose envelope)    :func:`cut_heights_numpy`
stitch (scan triangles)    scipy's Delaunay in the tests (the same faces inside the scan)
envelope (flank fits)      :mod:`tpkern.testing.envelope_twin`
=========================  ============================================================
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..types import Tool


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
                          iterations: int = 60, contact: bool = False):
    """Exact tool-center height over an analytic surface, independently of the method.

    The nose is the circle of radius r_T about the center c = (p, z_c) in the rake-face plane
    of the spindle angle C = -theta(p) (normal n_T of the conventions); it spans the radial
    unit vector u and e2 = n_T x u = (-sin b sin t, sin b cos t, cos b). z_c is the lowest
    height at which no point of the circle dips below the surface:
    z_c = max over phi in (-pi, 0) of f(p + r cos(phi) u + r sin(phi) e2_xy) - r sin(phi) e2_z,
    found on a grid of ``samples`` angles over the whole lower half circle, its REFINED best
    local maxima each refined by golden-section search (to ~1e-13 rad): the global maximum,
    which a search kept near one contact would miss where a sloped surface meets the far end
    of the nose. With ``contact`` the contact points' XY (M, 2) come too.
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
    out_phi = np.empty(xy.shape[0])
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
        result_phi = np.zeros(sub.shape[0])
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
            better = real & (found > result)
            result_phi = np.where(better, np.where(ga > gb, a, b), result_phi)
            result = np.where(better, found, result)
        out[part] = result
        out_phi[part] = result_phi
        xy, u, e2 = xy_full, u_full, e2_full
    if contact:
        where = xy + tool_radius * (np.cos(out_phi)[:, None] * u
                                    + np.sin(out_phi)[:, None] * e2)
        return out, where
    return out


# -- the exact contact solve (twin of tpkern.kernels.contact) --------------------------------
FIT_NEIGHBOURS = 28   # as tpkern.method.contact: a degree-4 fit of the 28 nearest points
DEGREE = 4
CHUNK = 40_000
POWERS = [(i, d - i) for d in range(DEGREE + 1) for i in range(d, -1, -1)]  # (px, py)
WINDOW_SCALES = 3.0


def _nose_frame(query_xy, beta):
    theta = np.where((query_xy[:, 0] == 0) & (query_xy[:, 1] == 0), 0.0,
                     np.arctan2(query_xy[:, 1], query_xy[:, 0]))
    u = np.column_stack([np.cos(theta), np.sin(theta)])
    return u, np.column_stack([-np.sin(beta) * np.sin(theta), np.sin(beta) * np.cos(theta)])


def _design(u, v):
    """Columns u^px v^py of the degree-4 fit, from powers built once (no pow calls)."""
    up = [np.ones_like(u), u]
    vp = [np.ones_like(v), v]
    for _ in range(DEGREE - 1):
        up.append(up[-1] * u)
        vp.append(vp[-1] * v)
    out = np.empty(u.shape + (len(POWERS),))
    for k, (px, py) in enumerate(POWERS):
        np.multiply(up[px], vp[py], out=out[..., k])
    return out


def _fit(points, centers):
    """Polynomial coefficients around each centre (M, 2): local coords over a scale. The
    neighbours are tpkern's (itself tested against :func:`knn_brute_force`), so that ties on
    a grid break as the kernel's do."""
    from ..method.neighbours import nearest_neighbours

    idx, dist = nearest_neighbours(points, FIT_NEIGHBOURS, query=centers)
    scale = dist[:, -1:] + 1e-300
    nb = points[idx]
    u = (nb[:, :, 0] - centers[:, :1]) / scale
    v = (nb[:, :, 1] - centers[:, 1:2]) / scale
    z0 = nb[:, :1, 2]
    q, r = np.linalg.qr(_design(u, v))
    coef = np.linalg.solve(r, np.einsum("mki,mk->mi", q, nb[:, :, 2] - z0)[..., None])[..., 0]
    return coef, scale[:, 0], z0[:, 0]


def _eval(coef, scale, z0, centers, xy, direction):
    """f, df/ds and d2f/ds2 along ``direction`` at ``xy``."""
    u = (xy[:, 0] - centers[:, 0]) / scale
    v = (xy[:, 1] - centers[:, 1]) / scale
    dx, dy = direction[:, 0], direction[:, 1]
    f = np.zeros(len(xy))
    fs = np.zeros(len(xy))
    fss = np.zeros(len(xy))
    for k, (px, py) in enumerate(POWERS):
        c = coef[:, k]
        f += c * u ** px * v ** py
        gx = px * u ** (px - 1) * v ** py if px else 0.0
        gy = py * u ** px * v ** (py - 1) if py else 0.0
        fs += c * (gx * dx + gy * dy) / scale
        hxx = px * (px - 1) * u ** (px - 2) * v ** py if px > 1 else 0.0
        hyy = py * (py - 1) * u ** px * v ** (py - 2) if py > 1 else 0.0
        hxy = px * py * u ** (px - 1) * v ** (py - 1) if px and py else 0.0
        fss += c * (hxx * dx * dx + 2 * hxy * dx * dy + hyy * dy * dy) / scale ** 2
    return f + z0, fs, fss


def _value(coef, scale, z0, centers, xy):
    """The fit's height at ``xy`` (what the searches need: no derivatives)."""
    u = (xy[:, 0] - centers[:, 0]) / scale
    v = (xy[:, 1] - centers[:, 1]) / scale
    return np.einsum("mk,mk->m", _design(u, v), coef) + z0


def contact_heights_numpy(points: np.ndarray, query_xy: np.ndarray, tool: Tool,
                          contact_guess: Optional[np.ndarray] = None,
                    refits: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Tool-center heights at ``query_xy`` by an exact contact solve on local surface fits.

    The nose is the circle of radius r_T about (p, z_c) in the rake plane of C = -theta(p),
    spanned by the radial unit vector u and e2 = (-sin b sin t, sin b cos t, cos b); z_c is
    the largest g(phi) = f(p + r cos(phi) u + r sin(phi) e2_xy) - r sin(phi) cos(b) over the
    lower half circle, f the degree-4 fit of the 28 surface points nearest the contact
    estimate. The maximum is bracketed on a grid of angles and refined by golden-section
    search; the fit is re-centred on the contact and the solve repeated ``refits`` times.
    With ``contact_guess`` (XY of an estimate of each contact) the search keeps to
    WINDOW_SCALES fit radii of arc around it: a local fit extrapolated along the whole nose
    (noisy data make its top coefficients noisy) must not be searched far from its points.
    Returns the heights and the contact points.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    r, beta = tool.radius, np.radians(tool.rake_angle)
    u, e2 = _nose_frame(query_xy, beta)
    grid = np.linspace(-np.pi, 0.0, 91)
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    heights = np.empty(len(query_xy))
    contact = np.empty((len(query_xy), 3))
    for start in range(0, len(query_xy), CHUNK):
        part = slice(start, start + CHUNK)
        p, uu, ee = query_xy[part], u[part], e2[part]

        def at(phi):
            return p + r * (np.cos(phi)[:, None] * uu + np.sin(phi)[:, None] * ee)

        if contact_guess is None:
            centre, phi = p.copy(), None
        else:
            centre = np.asarray(contact_guess[part, :2], dtype=np.float64)
            radial = np.clip(np.einsum("ij,ij->i", centre - p, uu) / r, -1.0, 1.0)
            phi = -np.arccos(radial)
        for attempt in range(refits + 1):
            fit_at = centre
            coef, scale, z0 = _fit(points, fit_at)

            def g(phi):
                return _value(coef, scale, z0, fit_at, at(phi)) - r * np.sin(phi) * np.cos(beta)

            if phi is None:  # no estimate: search the whole lower half of the nose
                angles = np.broadcast_to(grid, (len(p), grid.size))
            else:
                half = np.maximum(WINDOW_SCALES * scale / r, 0.02)
                angles = np.clip(phi[:, None] + half[:, None] * np.linspace(-1, 1, 17),
                                 -np.pi, 0.0)
            values = np.stack([g(angles[:, j]) for j in range(angles.shape[1])], axis=1)
            pick = values.argmax(axis=1)
            best = angles[np.arange(len(p)), pick]
            step = np.abs(angles[:, 1] - angles[:, 0]) + 1e-15
            lo = np.maximum(best - step, -np.pi)
            hi = np.minimum(best + step, 0.0)
            # golden section, one evaluation a step: (0.618)^24 of the bracket, ~1e-7 rad
            # (~1e-14 mm of height at the maximum); 12 steps where the fit is only re-centred
            a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
            ga, gb = g(a), g(b)
            for _ in range(24 if attempt == refits else 12):
                left = ga > gb  # the maximum lies in [lo, b]: b becomes a's old place
                hi = np.where(left, b, hi)
                lo = np.where(left, lo, a)
                a_next = np.where(left, hi - ratio * (hi - lo), b)
                b_next = np.where(left, a, lo + ratio * (hi - lo))
                fresh = g(np.where(left, a_next, b_next))
                ga, gb = np.where(left, fresh, gb), np.where(left, ga, fresh)
                a, b = a_next, b_next
            phi = 0.5 * (lo + hi)
            centre = at(phi)  # the contact's XY: the next fit is centred there
        heights[part] = g(phi)
        f, _, _ = _eval(coef, scale, z0, fit_at, centre, uu)
        contact[part] = np.column_stack([centre, f])
    return heights, contact


# -- fits ---------------------------------------------------------------------------------
def cubic_weights_numpy(centers, query, idx, dist, decay=1.0):
    """Twin of the cubic-fit kernel: numpy.linalg.qr of each weighted design matrix; the
    weights that give the fitted height at each query from its neighbours' values."""
    scale = dist[:, -1:] + 1e-300
    u = (centers[idx, 0] - query[:, :1]) / scale
    v = (centers[idx, 1] - query[:, 1:2]) / scale
    root_w = np.exp(-0.5 * decay * (u * u + v * v))
    powers = [(i, d - i) for d in range(4) for i in range(d, -1, -1)]
    design = np.stack([u ** px * v ** py for px, py in powers], axis=-1) * root_w[..., None]
    qmat, rmat = np.linalg.qr(design)
    e0 = np.broadcast_to(np.eye(10)[0], (len(query), 10))[..., None]
    y = np.linalg.solve(np.swapaxes(rmat, 1, 2), e0)[..., 0]
    return np.einsum("mki,mi->mk", qmat, y) * root_w


def quadratic_fit_numpy(points: np.ndarray, neighbours: np.ndarray,
                        at_xy: np.ndarray) -> np.ndarray:
    """Twin of the quadratic jets: the uniform least-squares quadratic of each row's
    neighbours about ``at_xy``, by numpy.linalg.lstsq; columns f, f_x, f_y, f_xx, f_xy, f_yy
    (f_xx = 2 * the u^2 coefficient)."""
    out = np.empty((len(at_xy), 6))
    for q in range(len(at_xy)):
        u, v = (points[neighbours[q], :2] - at_xy[q]).T
        basis = np.column_stack([np.ones_like(u), u, v, u * u, u * v, v * v])
        c = np.linalg.lstsq(basis, points[neighbours[q], 2], rcond=None)[0]
        out[q] = c[0], c[1], c[2], 2 * c[3], c[4], 2 * c[5]
    return out


def local_polynomial_numpy(points: np.ndarray, center, radius: float, degree: int,
                           at: np.ndarray) -> np.ndarray:
    """Twin of the smoothing fits: the biweight-weighted least-squares polynomial of
    ``degree`` over the disc of ``radius`` around ``center`` (numpy.linalg.lstsq on the
    monomials of the offsets from the center), its values at the XY ``at`` (m, 2)."""
    def monomials(xy):
        u, v = (np.atleast_2d(xy) - np.asarray(center)).T / radius
        return np.column_stack([u ** (n - b) * v ** b for n in range(degree + 1)
                                for b in range(n + 1)])

    d = points[:, :2] - np.asarray(center)
    inside = (d ** 2).sum(1) < radius ** 2
    w = 1 - (d[inside] ** 2).sum(1) / radius ** 2  # the square root of the biweight
    mean = points[inside, 2].mean()
    coef = np.linalg.lstsq(monomials(points[inside, :2]) * w[:, None],
                           (points[inside, 2] - mean) * w, rcond=None)[0]
    return mean + monomials(at) @ coef


def lattice_blend_numpy(points: np.ndarray, row: int, origin: tuple[float, float], step: float,
                        radius: float, degree: int) -> float:
    """Twin of the smoothing blend at one point: the fits of :func:`local_polynomial_numpy` at
    the 3 x 3 lattice nodes origin + (i, j) step around the point, each evaluated there,
    weighted by scipy's quadratic B-spline of the point's lattice coordinates."""
    from scipy.interpolate import BSpline

    bump = BSpline.basis_element([-1.5, -0.5, 0.5, 1.5], extrapolate=False)
    t = (points[row, :2] - np.asarray(origin)) / step
    nearest = np.floor(t + 0.5)
    value = 0.0
    for j in (-1, 0, 1):
        for i in (-1, 0, 1):
            node = (nearest + (i, j)) * step + np.asarray(origin)
            fit = float(local_polynomial_numpy(points, node, radius, degree, points[row, :2])[0])
            value += float(bump(t[0] - nearest[0] - i) * bump(t[1] - nearest[1] - j)) * fit
    return value


# -- offsets and coverage -----------------------------------------------------------------
def sector_reach_numpy(centers: np.ndarray, sectors: int) -> np.ndarray:
    """Twin of the sector-reach kernel: the largest radius of the points in each of
    ``sectors`` equal angular sectors (0 where a sector is empty)."""
    angle = np.arctan2(centers[:, 1], centers[:, 0])
    sector = np.minimum(((angle + np.pi) / (2 * np.pi) * sectors).astype(int), sectors - 1)
    outer = np.zeros(sectors)
    np.maximum.at(outer, sector, np.hypot(centers[:, 0], centers[:, 1]))
    return outer


# -- the cut ------------------------------------------------------------------------------
def cut_heights_numpy(xy: np.ndarray, c: np.ndarray, X: np.ndarray, z: np.ndarray,
                      tool_radius: float, profile=None) -> np.ndarray:
    """Twin of the cutting kernel: for each position, every pass of the path over it (C =
    -theta + k 360 within the path, the path linear in C between its points), the nose
    bottom z - sqrt(r^2 - (rho - X)^2) where it reaches; the lowest of them (inf: none).
    ``profile``: (first, step, heights) of a measured edge instead of the arc."""
    rho = np.hypot(xy[:, 0], xy[:, 1])
    theta = np.degrees(np.arctan2(xy[:, 1], xy[:, 0]))
    lowest = np.full(len(xy), np.inf)
    first = c[0] + np.mod(-theta - c[0], 360.0)
    for turn in range(int(np.ceil((c[-1] - c[0]) / 360.0)) + 1):
        at = first + 360.0 * turn
        inside = at <= c[-1]
        x_at = np.interp(at[inside], c, X)
        z_at = np.interp(at[inside], c, z)
        d = rho[inside] - x_at
        bottom = np.full(inside.sum(), np.inf)
        if profile is None:
            reach = np.abs(d) < tool_radius
            bottom[reach] = z_at[reach] - np.sqrt(tool_radius ** 2 - d[reach] ** 2)
        else:
            start, step, heights = profile
            offsets = start + step * np.arange(len(heights))
            reach = (d >= offsets[0]) & (d <= offsets[-1])
            bottom[reach] = z_at[reach] + np.interp(d[reach], offsets, heights)
        lowest[inside] = np.minimum(lowest[inside], bottom)
    return lowest


# -- folds --------------------------------------------------------------------------------
def fold_flags_numpy(points, normals, centers, tool_radius, rake_angle, neighbours,
                     tear_ratio=3.0, concave=0.5, convex=1.0):
    """Twin of the fold kernel, given each point's neighbours (itself included): bits 1
    crossed, 2 torn, 4 sharp; 0 none or left out near the axis (see
    :mod:`tpkern.kernels.folds`)."""
    i = np.arange(len(points))[:, None]
    dw = points[neighbours, :2] - points[:, None, :2]
    dv = centers[neighbours, :2] - centers[:, None, :2]
    other = (neighbours != i) & np.isfinite(dv[..., 0]) & np.isfinite(centers[:, None, 0])
    with np.errstate(invalid="ignore"):
        crossed = (other & ((dv * dw).sum(-1) < 0)).any(1)
        torn = (other & ((dv ** 2).sum(-1) > tear_ratio ** 2 * (dw ** 2).sum(-1))).any(1)
        turn = ((normals[neighbours, :2] - normals[:, None, :2]) * dw).sum(-1)
        w2 = (dw ** 2).sum(-1)
        sharp = (other & ((turn < -concave / tool_radius * w2)
                          | (turn > convex / tool_radius * w2))).any(1)
    reach = np.sqrt((dw[:, -1] ** 2).sum(-1))
    slope = np.hypot(normals[:, 0], normals[:, 1]) / normals[:, 2]
    near = tool_radius * (abs(np.sin(np.radians(rake_angle))) + slope) + 2 * reach
    away = np.hypot(points[:, 0], points[:, 1]) >= near
    return ((crossed & away).astype(int) + 2 * (torn & away).astype(int)
            + 4 * (sharp & away).astype(int))
