"""Fringe Zernike terms of an error map: what a shop reads off an interferometer's report."""
from __future__ import annotations

import numpy as np

from ..surfaces.analytic import zernike_index
from .figures import fringe_basis

TERMS = 16           # a loop's report: Fringe Z1...Z16, piston to secondary spherical
REPORT_TERMS = 37    # an interferometer's: Z1...Z37, to the tertiary spherical


def fringe_terms(xy: np.ndarray, values: np.ndarray, radius: float, count: int = TERMS) -> list:
    """Least-squares Fringe Zernike coefficients (nm, unnormalised: a term's peak) of
    ``values`` (mm) at ``xy`` over the disc of ``radius`` mm (the normalisation radius), Z1
    first."""
    ok = np.isfinite(values) & (np.hypot(xy[:, 0], xy[:, 1]) <= radius)
    basis = fringe_basis(xy[ok, 0] / radius, xy[ok, 1] / radius, count)
    coef = np.linalg.lstsq(basis, values[ok], rcond=None)[0]
    return [{"term": f"Z{j}", "n": zernike_index(j, "fringe")[0],
             "m": zernike_index(j, "fringe")[1], "nm": float(c * 1e6)}
            for j, c in enumerate(coef, start=1)]
