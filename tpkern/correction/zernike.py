"""Fringe Zernike terms of an error map: what a shop reads off an interferometer's report."""
from __future__ import annotations

import numpy as np

from ..surfaces.analytic import zernike_index, zernike_value_and_gradient

TERMS = 16  # Fringe Z1...Z16: piston to secondary spherical


def fringe_terms(xy: np.ndarray, values: np.ndarray, radius: float, count: int = TERMS) -> list:
    """Least-squares Fringe Zernike coefficients (nm, unnormalised: a term's peak) of
    ``values`` (mm) at ``xy`` over the disc of ``radius`` mm, Z1 first."""
    ok = np.isfinite(values) & (np.hypot(xy[:, 0], xy[:, 1]) <= radius)
    u, v = xy[ok, 0] / radius, xy[ok, 1] / radius
    basis = np.column_stack([zernike_value_and_gradient(*zernike_index(j, "fringe"), u, v,
                                                        False)[0]
                             for j in range(1, count + 1)])
    coef = np.linalg.lstsq(basis, values[ok], rcond=None)[0]
    return [{"term": f"Z{j}", "n": zernike_index(j, "fringe")[0],
             "m": zernike_index(j, "fringe")[1], "nm": float(c * 1e6)}
            for j, c in enumerate(coef, start=1)]
