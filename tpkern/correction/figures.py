"""The figures an optics drawing states for a form error (ISO 10110-5), from a map over the
aperture.

With piston and tilt removed (the total deviation), and the aperture's normalised radius
rho = r / R:

- **sagitta deviation** (power, ISO 10110-5 "A"): the peak-to-valley of the best-fit power term
  c4 (2 rho^2 - 1), i.e. 2 |c4| — the sag error of the best-fitting sphere;
- **irregularity** ("B"): the peak-to-valley of what the power term leaves;
- **rotationally symmetric irregularity** ("C"): the peak-to-valley of the irregularity's
  azimuthal mean, a function of rho (averaged in rings one lattice spacing wide);
- **RMSt, RMSi, RMSa**: the RMS of the total deviation, of the irregularity, and of the
  irregularity less its rotationally symmetric part.

Piston, tilt and power are fitted jointly by least squares (Fringe Z1...Z4); the figures are in
nm of surface height.
"""
from __future__ import annotations

import numpy as np

from ..surfaces.analytic import zernike_index, zernike_value_and_gradient

# a Zernike term below this, nm, is not told from the fit's own noise here: the console's
# summary leaves it out and the pages write "-" (one floor for both)
TERM_FLOOR_NM = 0.05
PVR_POINTS = 60_000  # the robust PV's fit takes at most this many of a map's points

def fringe_basis(u: np.ndarray, v: np.ndarray, count: int) -> np.ndarray:
    """Fringe Zernike terms Z1...Z<count> (unnormalised, peak 1) at unit-disc (u, v)."""
    return np.column_stack([zernike_value_and_gradient(*zernike_index(j, "fringe"), u, v,
                                                       False)[0]
                            for j in range(1, count + 1)])


def iso10110_5(xy: np.ndarray, values: np.ndarray, radius: float) -> dict:
    """The figures above (nm) of ``values`` (mm) at ``xy`` over the disc of ``radius`` mm."""
    ok = np.isfinite(values) & (np.hypot(xy[:, 0], xy[:, 1]) <= radius)
    u, v = xy[ok, 0] / radius, xy[ok, 1] / radius
    z = values[ok] * 1e6
    basis = fringe_basis(u, v, 4)
    coef = np.linalg.lstsq(basis, z, rcond=None)[0]
    total = z - basis[:, :3] @ coef[:3]
    irregular = total - basis[:, 3] * coef[3]
    rho = np.hypot(u, v)
    spacing = _spacing(xy[ok]) / radius
    ring = np.minimum((rho / max(spacing, 1e-9)).astype(int), int(1.0 / max(spacing, 1e-9)))
    sums = np.bincount(ring, weights=irregular)
    counts = np.bincount(ring)
    profile = sums / np.maximum(counts, 1)
    symmetric = profile[ring]
    asymmetric = irregular - symmetric
    return {"normalisation_radius_mm": float(radius), "points": int(ok.sum()),
            "sagitta_deviation_nm": float(2.0 * abs(coef[3])),
            "power_term_nm": float(coef[3]),
            "irregularity_nm": float(np.ptp(irregular)),
            "rotationally_symmetric_irregularity_nm": float(np.ptp(profile[counts > 0])),
            "rms_total_nm": _rms(total), "rms_irregularity_nm": _rms(irregular),
            "rms_asymmetric_nm": _rms(asymmetric)}


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean((values - values.mean()) ** 2)))


def _spacing(xy: np.ndarray) -> float:
    """The points' typical spacing (mm): the median distance to the nearest other point."""
    from scipy.spatial import cKDTree

    distance, _ = cKDTree(xy).query(xy, k=2)
    return float(np.median(distance[:, 1]))


def robust_pv_nm(xy: np.ndarray, values: np.ndarray, radius: float) -> float:
    """PVr: PV of the 37-term Fringe Zernike fit + 3 x RMS of the fit's residual (nm), on at
    most PVR_POINTS of the points (an even stride: the fit of a smooth map is the same)."""
    ok = np.flatnonzero(np.isfinite(values) & (np.hypot(xy[:, 0], xy[:, 1]) <= radius))
    ok = ok[::max(1, -(-ok.size // PVR_POINTS))]
    basis = fringe_basis(xy[ok, 0] / radius, xy[ok, 1] / radius, 37)
    z = values[ok] * 1e6
    coef = np.linalg.lstsq(basis, z, rcond=None)[0]
    fit = basis @ coef
    return float(np.ptp(fit) + 3.0 * np.sqrt(np.mean((z - fit) ** 2)))
