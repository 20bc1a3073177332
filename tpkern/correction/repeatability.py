"""How much of a measured form error repeats, band by band of spatial frequency, and the gain
each band earns in the next correction.

The maps live on the nominal lattice. A bank of Gaussian low-passes (ISO 16610-61 weighting,
NaN-aware, :mod:`.filters`) at the cut-offs lc 2^j splits a filtered error map F into bands
whose sum is F itself: band 0 is F low-passed at the longest cut-off, band j the difference of
the low-passes at cut-offs j and j - 1, the last band F less its low-pass at 2 lc.

From n measurements of one pass (one part measured again, or parts cut with one program): the
mean is the estimate; the scatter's power per band, summed over the measurements over n - 1,
is the non-repeatable power S_n; the repeatable power S_r is the mean's power less S_n / n
(never below zero). With one measurement S_n comes from the loop's history or from a stated
repeatability (spread over the bands as a white field spreads). The gain per band is
G = S_r / (S_r + S_n / n) in [0, cap]: a band that is mostly noise is left alone, a band the
machine repeats is taken off. In a loop the repeatable power still in the part is the loop's
own account after the first pass (the remaining error of its estimate, a Kalman filter's
variance: P (1 - G)), so the gains go 1, 1/2, 1/3, ... as the estimate averages more
parts, instead of re-reading a power the noise of one map makes uncertain.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..types import Cloud
from .filters import gaussian_filter

MAX_BANDS = 5
WHITE_SEED = 20261222  # the white field that spreads a stated repeatability over the bands


@dataclass
class BandGains:
    """A pass's repeatability and gains per band; powers in mm^2 (mean square over the
    area), the correction at the nominal points in mm."""

    cutoffs: tuple          # mm, longest first: the bands' edges
    measurements: int
    source: str             # where S_n came from
    mean_power: np.ndarray
    nonrepeatable: np.ndarray
    repeatable: np.ndarray
    gain: np.ndarray
    correction: np.ndarray
    predicted_next: np.ndarray  # each band's power in the next part, as the model expects

    @property
    def labels(self) -> list:
        edges = list(self.cutoffs)
        names = [f"> {edges[0]:g} mm"]
        names += [f"{lo:g}-{hi:g} mm" for hi, lo in zip(edges[:-1], edges[1:])]
        names.append(f"< {edges[-1]:g} mm")
        return names

    def floor_rms_nm(self) -> float:
        """The non-repeatable floor in the corrected bands: what a perfect correction leaves."""
        return float(np.sqrt(self.nonrepeatable.sum()) * 1e6)

    def as_report(self) -> dict:
        nm = 1e6
        return {"measurements": self.measurements, "nonrepeatable_from": self.source,
                "floor_rms_nm": self.floor_rms_nm(),
                "predicted_next_rms_nm": float(np.sqrt(self.predicted_next.sum()) * nm),
                "bands": [{"wavelengths": label, "mean_rms_nm": float(np.sqrt(m) * nm),
                           "repeatable_rms_nm": float(np.sqrt(r) * nm),
                           "nonrepeatable_rms_nm": float(np.sqrt(s) * nm), "gain": float(g)}
                          for label, m, r, s, g in zip(self.labels, self.mean_power,
                                                       self.repeatable, self.nonrepeatable,
                                                       self.gain)]}


def band_cutoffs(cutoff: float, nominal: Cloud) -> tuple:
    """The bank's cut-offs, longest first: 2 lc, 4 lc, ... up to half the part's diameter
    (at most MAX_BANDS - 1 of them; the last band lies between 2 lc and lc)."""
    xy = nominal.points[np.isfinite(nominal.points[:, 2]), :2]
    diameter = float(max(np.ptp(xy[:, 0]), np.ptp(xy[:, 1])))
    edges: list[float] = []
    edge = 2.0 * cutoff
    while edge <= diameter / 2 and len(edges) < MAX_BANDS - 1:
        edges.append(edge)
        edge *= 2.0
    return tuple(reversed(edges)) or (2.0 * cutoff,)


def split(nominal: Cloud, values: np.ndarray, cutoffs: tuple) -> np.ndarray:
    """The bands (B, N) of a map at the nominal points; they sum to ``values``."""
    from .form_error import grid_indices

    row, col, shape = grid_indices(nominal)  # (refuses a cloud without its lattice)
    assert nominal.grid is not None
    image = np.full(shape, np.nan)
    image[row, col] = values
    lows = [gaussian_filter(image, nominal.grid.spacing, c, order=0, fill=True)[row, col]
            for c in cutoffs]
    bands = [lows[0]] + [lows[j] - lows[j - 1] for j in range(1, len(lows))]
    bands.append(values - lows[-1])
    return np.where(np.isfinite(values), np.array(bands), np.nan)


def power(bands: np.ndarray, area: np.ndarray) -> np.ndarray:
    """Each band's mean square over ``area`` (mm^2)."""
    return np.array([float(np.mean(b[area] ** 2)) for b in bands])


def white_fractions(nominal: Cloud, area: np.ndarray, cutoffs: tuple, filtered_of) -> np.ndarray:
    """How a white field of unit power spreads over the bands once filtered as the
    measurements are (``filtered_of``: the pass's filter): a stated repeatability's share."""
    white = np.random.default_rng(WHITE_SEED).standard_normal(len(nominal.points))
    return power(split(nominal, filtered_of(white), cutoffs), area)


def band_gains(nominal: Cloud, filtered: np.ndarray, area: np.ndarray, cutoffs: tuple, *,
               nonrepeatable: np.ndarray, source: str = "",
               repeatable: Optional[np.ndarray] = None, cap: float = 1.0) -> BandGains:
    """Gains per band from the pass's filtered error maps ``filtered`` (n, N).

    ``nonrepeatable``: S_n per band (``source`` says whence: the scatter, the loop's history
    or a stated repeatability, :func:`tpkern.correction.loop_step.pooled_nonrepeatable`);
    ``repeatable``: the loop's account of S_r (else the mean's power less S_n / n)."""
    filtered = np.atleast_2d(filtered)
    n = filtered.shape[0]
    mean = filtered.mean(axis=0)
    bands = split(nominal, mean, cutoffs)
    mean_power = power(bands, area)
    nonrepeatable = np.asarray(nonrepeatable, dtype=float)
    if repeatable is None:
        repeatable = np.maximum(mean_power - nonrepeatable / n, 0.0)
    repeatable = np.asarray(repeatable, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        gain = np.where(repeatable > 0, repeatable / (repeatable + nonrepeatable / n), 0.0)
    gain = np.clip(gain, 0.0, cap)
    correction = np.nansum(gain[:, None] * bands, axis=0)
    correction[~np.isfinite(mean)] = np.nan
    # the next part: what the correction leaves of the repeatable error, the noise it carries
    # in, and that part's own non-repeatable error
    predicted = (1 - gain) ** 2 * repeatable + gain ** 2 * nonrepeatable / n + nonrepeatable
    return BandGains(tuple(cutoffs), n, source, mean_power, nonrepeatable, repeatable, gain,
                     correction, predicted)
