"""Areal filters of height maps: Gaussian (ISO 16610-61) and robust Gaussian regression
(ISO 16610-71, Tukey biweight), NaN-aware, on gridded data.

The Gaussian weighting function s(x) = exp(-pi (x / (alpha lc))^2) / (alpha lc) with
alpha = sqrt(ln 2 / pi) passes 50 % of a sine at the cut-off wavelength lc. Filtering is a
normalised convolution: the weights of missing points (NaN) are zero and every output is the
weighted mean (zeroth order) or the value of the weighted least-squares quadratic (second
order) of the valid points around it, so dropouts and the edges of the map need no padding.
The robust filter repeats the regression with the biweight of the residuals,
delta = (1 - (r / c)^2)^2 for |r| < c, else 0, c = 3 * 1.4826 * median |r|, until c settles.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import ToolpathParameterError

ALPHA = math.sqrt(math.log(2.0) / math.pi)
TRUNCATE = 4.0          # kernels reach 4 sigma: weights beyond are < 3.4e-4 of the peak
BIWEIGHT_C = 3.0 * 1.4826  # 3 sigma, sigma from the median absolute residual
MAX_ITERATIONS = 50
SCALE_TOLERANCE = 1e-4


def _kernels(cutoff: float, spacing: float, power: int) -> np.ndarray:
    sigma = ALPHA * cutoff / math.sqrt(2.0 * math.pi)
    half = max(1, int(math.ceil(TRUNCATE * sigma / spacing)))
    u = np.arange(-half, half + 1) * spacing
    weight = np.exp(-0.5 * (u / sigma) ** 2)
    return weight * (u / sigma) ** power  # offsets in units of sigma keep the moments ~1


def _smooth(image: np.ndarray, kx: np.ndarray, ky: np.ndarray) -> np.ndarray:
    from scipy.ndimage import correlate1d

    out = correlate1d(image, kx, axis=1, mode="constant", cval=0.0)
    return correlate1d(out, ky, axis=0, mode="constant", cval=0.0)


def _regression(z: np.ndarray, weight: np.ndarray, cutoff: float, spacing: tuple, order: int):
    """Weighted Gaussian regression of order 0 or 2 at every node; NaN where no support."""
    zz = np.where(weight > 0, z, 0.0)
    if order == 0:
        kx, ky = _kernels(cutoff, spacing[0], 0), _kernels(cutoff, spacing[1], 0)
        den = _smooth(weight, kx, ky)
        num = _smooth(weight * zz, kx, ky)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(den > 1e-12 * den.max(), num / np.where(den > 0, den, 1), np.nan)
    # second order: z ~ a + b u + c v + d u^2 + e u v + f v^2 around each node
    powers = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]
    kx_of = {p: _kernels(cutoff, spacing[0], p) for p in range(5)}
    ky_of = {p: _kernels(cutoff, spacing[1], p) for p in range(5)}
    moment = {}
    for p in range(5):
        for q in range(5 - p):
            moment[p, q] = _smooth(weight, kx_of[p], ky_of[q])
    rhs = np.stack([_smooth(weight * zz, kx_of[p], ky_of[q]) for p, q in powers], axis=-1)
    lhs = np.empty(z.shape + (6, 6))
    for i, (pi_, qi) in enumerate(powers):
        for j, (pj, qj) in enumerate(powers):
            lhs[..., i, j] = moment[pi_ + pj, qi + qj]
    scale = np.trace(lhs, axis1=-2, axis2=-1)[..., None, None]
    ok = scale[..., 0, 0] > 0
    lhs_ok = lhs[ok] / scale[ok] + 1e-14 * np.eye(6)
    out = np.full(z.shape, np.nan)
    coef = np.linalg.solve(lhs_ok, (rhs[ok] / scale[ok][..., 0])[..., None])[..., 0]
    out[ok] = coef[:, 0]
    return out


def gaussian_filter(z: np.ndarray, spacing, cutoff: float, *, order: int = 0,
                    fill: bool = False) -> np.ndarray:
    """Gaussian (ISO 16610-61) mean surface of a height map z[ny, nx] with NaN dropouts.

    Parameters
    ----------
    z : ndarray (ny, nx)
        Heights, any length unit; NaN where there is no data.
    spacing : float or (dx, dy)
        Grid spacing, mm.
    cutoff : float
        Cut-off wavelength lc, mm: a sine of this wavelength keeps 50 % of its amplitude.
    order : {0, 2}
        Regression order: 0 is the classic Gaussian filter; 2 follows curved forms to the
        edge of the map without bias.
    fill : bool
        Give dropouts the filtered value of their neighbourhood instead of keeping NaN.
    """
    z, spacing = _check(z, spacing, cutoff, order)
    weight = np.isfinite(z).astype(float)
    mean = _regression(z, weight, cutoff, spacing, order)
    return mean if fill else np.where(np.isfinite(z), mean, np.nan)


def robust_gaussian_filter(z: np.ndarray, spacing, cutoff: float, *, order: int = 0,
                           fill: bool = False) -> tuple[np.ndarray, dict]:
    """Robust Gaussian regression filter (ISO 16610-71): outliers get no weight.

    Returns the mean surface and a report: iterations, the final scale c, the fraction of
    points with zero weight (outliers), the final weights (an array like z), whether dropouts
    were filled.
    """
    z, spacing = _check(z, spacing, cutoff, order)
    valid = np.isfinite(z)
    weight = valid.astype(float)
    mean = plain = _regression(z, weight, cutoff, spacing, order)
    scale = None
    iterations = 0
    for iterations in range(1, MAX_ITERATIONS + 1):  # noqa: B007 (reported after the loop)
        residual = np.abs(z - mean)[valid & np.isfinite(mean)]
        new_scale = BIWEIGHT_C * float(np.median(residual)) if residual.size else 0.0
        if new_scale <= 0:
            break
        u = np.where(valid, (z - mean) / new_scale, np.inf)
        weight = np.where(np.abs(u) < 1.0, (1.0 - u * u) ** 2, 0.0)
        mean = _regression(z, weight, cutoff, spacing, order)
        if scale is not None and abs(new_scale - scale) <= SCALE_TOLERANCE * scale:
            scale = new_scale
            break
        scale = new_scale
    # where the biweight left a node no support at all, keep the plain regression there
    lost = ~np.isfinite(mean) & np.isfinite(plain)
    mean = np.where(lost, plain, mean)
    report = {"iterations": iterations, "scale": scale, "unsupported_nodes": int(lost.sum()),
              "weights": weight,
              "outlier_fraction": float(np.mean(weight[valid] == 0)) if valid.any() else 0.0,
              "dropouts": int((~valid).sum()), "dropouts_filled": bool(fill)}
    return (mean if fill else np.where(valid, mean, np.nan)), report


def _check(z, spacing, cutoff, order):
    z = np.asarray(z, dtype=np.float64)
    if z.ndim != 2:
        raise ToolpathParameterError(f"the height map must be 2-D z[ny, nx], got {z.shape}")
    given = np.atleast_1d(np.asarray(spacing, dtype=np.float64))
    if given.size not in (1, 2):
        raise ToolpathParameterError(f"the spacing is one number or (dx, dy), got {spacing!r}")
    spacing = (float(given[0]), float(given[-1]))
    if not (cutoff > 0 and min(spacing) > 0):
        raise ToolpathParameterError("cut-off wavelength and spacing must be > 0 mm")
    if order not in (0, 2):
        raise ToolpathParameterError(f"regression order must be 0 or 2, got {order}")
    return z, spacing
