"""Where a measurement sits relative to the nominal: a rigid motion in six degrees of freedom,
each with its standard uncertainty, and the ones the nominal cannot show.

A nominal point n (mm) lies at p = R n + t in the measurement's frame, R = Rz(clocking)
Ry(tilt_y) Rx(tilt_x), t = (dx, dy, dz); the residual there is m(p_x, p_y) - p_z, m the
measurement interpolated linearly. Gauss-Newton on the six parameters, least squares over
the points both cover; the Jacobian from the nominal's normals (the measured surface's slope,
turned).

A degree of freedom the surface cannot observe — clocking on a rotationally symmetric part, a
shift on a plane, a sphere's shift that is one of its tilts — is a direction of the Jacobian
(its columns in ``REFERENCE`` motions) with a singular value below ``OBSERVABLE`` of the
largest: the right singular vector names the parameters involved, the first of them in
``UNOBSERVED_FIRST`` is held at zero and reported as not observable, and the rest refitted. One
the shape shows but the data determine poorly keeps its large uncertainty instead.

Uncertainty: the parameters' covariance s^2 (J^T J)^-1, s^2 the residual variance, inflated by
N / N_eff where the residuals are correlated (N_eff from their lag-one correlation along the
lattice's rows and columns, as for an AR(1) field): a form error left in the residual is not
independent noise, and the plain formula would claim a precision the fit does not have. The
measurement's interpolation adds a bias the residual cannot show (:func:`interpolation_bias`),
taken in quadrature.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..errors import CloudGeometryError

NAMES = ("dx", "dy", "dz", "tilt_x", "tilt_y", "clocking")
UNITS = ("mm", "mm", "mm", "rad", "rad", "rad")
STEPS = np.array([1e-4, 1e-4, 1e-5, 1e-5, 1e-5, 1e-5])  # what a converged step is below
ROTATION_STEP = 1e-7  # rad: dR / d angle by a forward difference (R is smooth)
UNOBSERVED_FIRST = ("clocking", "dx", "dy", "tilt_y", "tilt_x", "dz")
# a motion the fit must resolve to call its parameter observable: 1 um, 1 nm of Z, 10 urad of
# tilt, 100 urad (0.006 deg) of clocking
REFERENCE = np.array([1e-3, 1e-3, 1e-6, 1e-5, 1e-5, 1e-4])
OBSERVABLE = 1e-4      # a scaled singular value below this fraction of the largest: not shown
MAX_ITERATIONS = 30
CONVERGED = 1e-4      # steps below this fraction of each parameter's difference step


@dataclass
class Registration:
    """The fitted motion (``values`` by NAMES, mm and rad), standard uncertainties (same
    units), the parameters held at zero as not observable, and the fit's residual RMS (mm)."""

    values: dict
    uncertainty: dict
    unobservable: tuple = ()
    residual_rms: float = 0.0
    effective_points: float = 0.0
    iterations: int = 0
    extra: dict = field(default_factory=dict)

    def as_report(self) -> dict:
        """JSON-ready: shifts in mm and um, angles in degrees, each with its uncertainty."""
        out: dict = {}
        for name, unit in zip(NAMES, UNITS):
            value, u = self.values[name], self.uncertainty[name]
            scale, shown = (1.0, "mm") if unit == "mm" else (np.degrees(1.0), "deg")
            out[name] = {"value": value * scale, "u": u * scale, "unit": shown,
                         "observable": name not in self.unobservable}
        out["residual_rms_nm"] = self.residual_rms * 1e6
        out["effective_points"] = self.effective_points
        # the lateral ones as the earlier reports gave them
        out["dx"]["value_um"], out["dy"]["value_um"] = (self.values["dx"] * 1e3,
                                                        self.values["dy"] * 1e3)
        return out


def rotation(tilt_x: float, tilt_y: float, clocking: float) -> np.ndarray:
    cx, sx, cy, sy = np.cos(tilt_x), np.sin(tilt_x), np.cos(tilt_y), np.sin(tilt_y)
    cz, sz = np.cos(clocking), np.sin(clocking)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def moved(points: np.ndarray, params: np.ndarray) -> np.ndarray:
    """The nominal points in the measurement's frame: R n + t."""
    return points @ rotation(*params[3:]).T + params[:3]


def residual(measured: np.ndarray, nominal: np.ndarray, params: np.ndarray,
             grid=None) -> np.ndarray:
    """m(p_xy) - p_z at every nominal point (NaN where the measurement does not reach): the
    measurement interpolated linearly, as the form error interpolates it (in its lattice's
    cells where ``grid``, the measurement's tpkern.method.lattice.Lattice, is given)."""
    from .deviation import measured_at

    p = moved(nominal, params)
    return measured_at(measured, np.ascontiguousarray(p[:, :2]), grid) - p[:, 2]


def registered_error(measured: np.ndarray, nominal: np.ndarray, params: np.ndarray) -> np.ndarray:
    """measured - nominal at every nominal point moved by ``params``, as the form error takes
    it (:func:`tpkern.correction.deviation.deviation_at`: the deviation where it was measured,
    carried over smooth); the fit itself iterates on :func:`residual`, cheaper."""
    from .deviation import deviation_at

    return deviation_at(measured, moved(nominal, params))


def register_rigid(measured: np.ndarray, nominal: np.ndarray,
                   lattice: Optional[tuple] = None, free=NAMES) -> Registration:
    """The rigid motion of the nominal into the measurement (see the module's docs).

    ``measured``, ``nominal``: (N, 3) finite points, mm. ``lattice``: (row, col, shape) of the
    nominal points on their grid, for the residuals' correlation; ``free``: the parameters to
    fit (the rest stay zero)."""
    keep = np.isfinite(nominal).all(axis=1)
    nominal = nominal[keep]
    if lattice is not None:
        lattice = (lattice[0][keep], lattice[1][keep], lattice[2])
    from ..method.lattice import detect_lattice

    normals = surface_normals(nominal)
    grid = detect_lattice(measured[:, :2])  # interpolated in its cells, not on triangles
    active = [NAMES.index(n) for n in free]
    unobservable: list[str] = []
    while True:
        params, iterations = _fitted(measured, nominal, normals, active, grid)
        base, jac = _linearised(measured, nominal, params, normals, grid)
        ok = np.isfinite(base) & np.isfinite(jac).all(axis=1)
        n_eff = effective_points(base, ok, nominal, lattice)
        weak = _unobserved(jac[ok][:, active], active)
        if weak is None:
            break
        active.remove(weak)
        unobservable.append(NAMES[weak])
    r = base[ok]
    s2 = float(r @ r) / max(int(ok.sum()) - len(active), 1)
    cov = np.linalg.pinv(jac[ok][:, active].T @ jac[ok][:, active]) * s2 * (ok.sum() / n_eff)
    u = np.zeros(6)
    u[active] = np.sqrt(np.maximum(np.diag(cov), 0.0) + interpolation_bias(
        measured, nominal, normals, active, params, grid) ** 2)
    return Registration({n: float(v) for n, v in zip(NAMES, params)},
                        {n: float(v) for n, v in zip(NAMES, u)}, tuple(unobservable),
                        float(np.sqrt(np.mean(r * r))), float(n_eff), iterations)


def interpolation_bias(measured, nominal, normals, active: list,
                       params: np.ndarray, grid=None) -> np.ndarray:
    """What the measurement's linear interpolation moves the fit by, per active parameter:
    the fit again on half of the measured points (their spacing sqrt(2) times, the
    interpolation's error twice) differs from the fit by about that error. It is mostly a
    piston and a tilt (h^2 times the curvature), which the residual cannot show. The half is
    a random one, or on a lattice its checkerboard: the lattice turned 45 degrees at sqrt(2)
    times the spacing."""
    from ..method.lattice import detect_lattice

    if grid is not None:
        half = (grid.i + grid.j) % 2 == 0
        coarse, _ = _fitted(measured[half], nominal, normals, active,
                            detect_lattice(measured[half, :2]))
    else:
        half = np.random.default_rng(0).random(len(measured)) < 0.5
        coarse, _ = _fitted(measured[half], nominal, normals, active)
    return np.abs(coarse - params)[active]


def surface_normals(nominal: np.ndarray) -> np.ndarray:
    """Unit normals of the nominal points (the method's quadratic fits), oriented +Z."""
    from ..method import resolve_method

    return resolve_method("high-order").surface_normals(np.ascontiguousarray(nominal))


def _fitted(measured, nominal, normals, active: list, grid=None) -> tuple[np.ndarray, int]:
    """Gauss-Newton from zero on the ``active`` parameters."""
    params = np.zeros(6)
    for iteration in range(1, MAX_ITERATIONS + 1):
        base, jac = _linearised(measured, nominal, params, normals, grid)
        ok = np.isfinite(base) & np.isfinite(jac).all(axis=1)
        if ok.sum() < 12:
            raise CloudGeometryError("the measurement overlaps fewer than 12 nominal points: "
                                     "nothing to register")
        # in reference motions, near-null directions cut off: a degenerate pair (a sphere's
        # shift and tilt) takes no step along what it cannot tell apart
        scale = REFERENCE[active]
        delta = np.linalg.lstsq(jac[ok][:, active] * scale, -base[ok], rcond=1e-6)[0] * scale
        params[active] += delta
        if np.all(np.abs(delta) < CONVERGED * STEPS[active]):
            return params, iteration
    return params, MAX_ITERATIONS


def _linearised(measured, nominal, params, normals, grid=None):
    """The residual at ``params`` and its Jacobian (N, 6): the measured surface's gradient
    there taken from the nominal's own normals, turned by R (smooth, where the measurement's
    linear interpolant's would carry its facets into the fit and blur the degeneracies)."""
    rot = rotation(*params[3:])
    base = residual(measured, nominal, params, grid)
    n = normals @ rot.T
    gradient = -n[:, :2] / n[:, 2:3]
    columns = [np.column_stack([gradient[:, 0], gradient[:, 1]]) @ e[:2] - e[2]
               for e in np.eye(3)]
    for k in range(3):
        angles = params[3:].copy()
        angles[k] += ROTATION_STEP
        turn = nominal @ ((rotation(*angles) - rot) / ROTATION_STEP).T  # dp / d angle
        columns.append(np.einsum("ij,ij->i", gradient, turn[:, :2]) - turn[:, 2])
    return base, np.column_stack(columns)


def _unobserved(jac: np.ndarray, active: list) -> Optional[int]:
    """The parameter to hold at zero, or None: a singular value of the Jacobian (its columns
    in REFERENCE motions, from the nominal's smooth normals) below OBSERVABLE of the largest
    is a motion the surface's shape does not show, whatever the data."""
    if not active:
        return None
    _, s, vt = np.linalg.svd(jac * REFERENCE[active], full_matrices=False)
    if s[-1] >= OBSERVABLE * s[0]:
        return None
    involved = {active[i] for i in np.flatnonzero(np.abs(vt[-1]) > 0.01)}
    return next(NAMES.index(n) for n in UNOBSERVED_FIRST if NAMES.index(n) in involved)


def effective_points(values: np.ndarray, ok: np.ndarray, nominal: np.ndarray,
                     lattice: Optional[tuple]) -> float:
    """How many independent residuals the fit has: N (1 - rho_x)(1 - rho_y) / ((1 + rho_x)
    (1 + rho_y)), rho the lag-one correlation along the lattice's rows and columns (along the
    points' order without a lattice), never more than N."""
    n = float(ok.sum())
    if lattice is None:
        r = np.where(ok, values, np.nan)
        rhos = [_lag_one(r[:-1], r[1:])]
    else:
        row, col, shape = lattice
        image = np.full(shape, np.nan)
        image[row, col] = np.where(ok, values, np.nan)
        rhos = [_lag_one(image[:, :-1], image[:, 1:]), _lag_one(image[:-1], image[1:])]
    factor = float(np.prod([(1 - rho) / (1 + rho) for rho in rhos]))
    return float(np.clip(n * factor, 1.0, n))


def _lag_one(a: np.ndarray, b: np.ndarray) -> float:
    both = np.isfinite(a) & np.isfinite(b)
    if both.sum() < 3:
        return 0.0
    a, b = a[both] - a[both].mean(), b[both] - b[both].mean()
    denominator = np.sqrt((a @ a) * (b @ b))
    return float(np.clip((a @ b) / denominator, 0.0, 0.999)) if denominator > 0 else 0.0
