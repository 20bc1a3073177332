"""One step of a corrective loop, in memory: the pass's measurements registered and filtered,
the gains per band, and the correction accumulated against the original nominal.

The program of pass k cut ``nominal - correction_k``; its measurements give the error against
the nominal (the registration, six degrees of freedom, takes the part's re-fixturing off), and
the next correction is ``correction_k + sum_b G_b band_b(mean filtered error)``: always against
the original nominal, so nothing drifts through re-gridding or rounding from pass to pass.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..errors import ToolpathParameterError
from ..progress import ProgressCallback, one_step
from ..types import Cloud
from .form_error import AXIS_EXCLUSION_MM, filter_error, grid_indices, pv_rms
from .registration import Registration, register_rigid
from .repeatability import (
    BandGains,
    band_cutoffs,
    band_gains,
    power,
    split,
    white_fractions,
)

FLAG_RATIO = 1.25  # a pass measuring this far above its prediction (RMS) is flagged


@dataclass
class LoopMemory:
    """What a loop carries from pass to pass, per band (mm^2): the non-repeatable power (with
    how many degrees of freedom it was measured), the power it predicted for this pass, the
    gain cap, and the last pass's repeatable power and gain, from which the repeatable power
    still in the part is counted again with what the loop now knows of its noise."""

    nonrepeatable: Optional[np.ndarray] = None
    degrees: int = 0
    predicted: Optional[np.ndarray] = None
    gain_cap: float = 1.0
    # the last pass's repeatable power, gain and measurement count: what the innovation of a
    # one-measurement pass is weighed against
    last_repeatable: Optional[np.ndarray] = None
    last_gain: Optional[np.ndarray] = None
    last_measurements: int = 1

    def as_dict(self) -> dict:
        def listed(a):
            return None if a is None else [float(v) for v in a]
        return {"nonrepeatable": listed(self.nonrepeatable), "degrees": self.degrees,
                "predicted": listed(self.predicted),
                "gain_cap": self.gain_cap, "last_repeatable": listed(self.last_repeatable),
                "last_gain": listed(self.last_gain),
                "last_measurements": self.last_measurements}

    @classmethod
    def from_dict(cls, d: dict) -> "LoopMemory":
        def array(v):
            return None if v is None else np.asarray(v, dtype=float)
        return cls(array(d.get("nonrepeatable")), int(d.get("degrees", 0)),
                   array(d.get("predicted")),
                   float(d.get("gain_cap", 1.0)), array(d.get("last_repeatable")),
                   array(d.get("last_gain")), int(d.get("last_measurements", 1)))


@dataclass
class StepResult:
    correction: np.ndarray          # accumulated, at the nominal points (mm)
    gains: BandGains
    memory: LoopMemory              # for the next pass
    registrations: list = field(default_factory=list)
    errors: Optional[np.ndarray] = None   # (n, N) each measurement's error (mm)
    flagged: bool = False
    report: dict = field(default_factory=dict)


def loop_step(nominal: Cloud, measured: list, correction: np.ndarray, memory: LoopMemory, *,
              cutoff: float = 0.8, filter: str = "robust", order: int = 2,
              repeatability_nm: Optional[float] = None, gain: float = 1.0,
              register: bool = True, adaptive: bool = True,
              progress: Optional[ProgressCallback] = None) -> StepResult:
    """The next correction from one pass's measurements (arrays (M, 3), mm) of parts cut
    with one program: their scatter is the machine's non-repeatability. (One part measured
    again shows only the instrument's; its scatter would call the machine's own error of that
    cut repeatable.) ``adaptive`` False: the fixed ``gain`` in every band, as a loop that
    does not look at its repeatability corrects. ``progress`` hears of each
    measurement's registration and of the filter."""
    xy = nominal.points[:, :2]
    area = np.isfinite(nominal.points[:, 2]) & (np.hypot(*xy.T) >= AXIS_EXCLUSION_MM)
    errors, registrations = measured_errors(nominal, measured, register, progress)
    area &= np.isfinite(errors).all(axis=0)

    def filtered_of(values):
        return filter_error(nominal, values, cutoff, filter, order)[0]

    with one_step(progress, "filter"):
        filtered = np.array([filtered_of(e) for e in errors])
    cutoffs = band_cutoffs(cutoff, nominal)
    stated = None
    if repeatability_nm is not None and not (np.isfinite(repeatability_nm)
                                             and repeatability_nm > 0):
        raise ToolpathParameterError(f"repeatability must be > 0 nm RMS, got {repeatability_nm}")
    if repeatability_nm is not None:
        stated = (repeatability_nm * 1e-6) ** 2 * white_fractions(nominal, area, cutoffs,
                                                                  filtered_of)
    mean_power = power(split(nominal, filtered.mean(axis=0), cutoffs), area)
    if adaptive:
        nonrep, degrees, source = pooled_nonrepeatable(nominal, filtered, area, cutoffs,
                                                       mean_power, memory, stated,
                                                       repeatability_nm)
        # the repeatable power still in the part: the last correction's leftover and the
        # noise it carried in, counted with what the loop now knows of that noise
        still = None
        if memory.last_gain is not None and memory.last_repeatable is not None:
            g = memory.last_gain
            still = ((1 - g) ** 2 * memory.last_repeatable
                     + g ** 2 * nonrep / memory.last_measurements)
        gains = band_gains(nominal, filtered, area, cutoffs, nonrepeatable=nonrep,
                           source=source, repeatable=still, cap=min(gain, memory.gain_cap))
    else:
        nonrep, degrees = np.zeros(len(mean_power)), 0
        gains = band_gains(nominal, filtered, area, cutoffs, nonrepeatable=nonrep,
                           source="not looked at (a fixed gain)", cap=gain)
    measured_power = gains.mean_power
    flagged = bool(memory.predicted is not None
                   and np.sqrt(measured_power.sum()) > FLAG_RATIO * np.sqrt(
                       memory.predicted.sum()))
    cap = memory.gain_cap * 0.5 if flagged and adaptive else min(1.0, memory.gain_cap * 2.0)
    step = np.where(np.isfinite(gains.correction), gains.correction, 0.0)
    accumulated = correction + np.where(np.isfinite(nominal.points[:, 2]), step, np.nan)
    report = {"gains": gains.as_report(), "flagged": flagged,
              "measured_error": [pv_rms(e, area) for e in errors],
              "mean_filtered_error": pv_rms(filtered.mean(axis=0), area),
              "registration": [r.as_report() for r in registrations]}
    if memory.predicted is not None:
        report["predicted_rms_nm"] = float(np.sqrt(memory.predicted.sum()) * 1e6)
    report["measured_rms_nm"] = float(np.sqrt(measured_power.sum()) * 1e6)
    return StepResult(accumulated, gains,
                      LoopMemory(nonrep, degrees, gains.predicted_next, cap,
                                 gains.repeatable, gains.gain, gains.measurements),
                      registrations, errors, flagged, report)


def measured_errors(nominal: Cloud, measured: list, register: bool,
                    progress: Optional[ProgressCallback] = None) -> tuple[np.ndarray, list]:
    """Each measurement's error at the nominal points (rows), registered in six degrees of
    freedom or with piston and tilt off, and the registrations."""
    lattice = grid_indices(nominal)
    found_errors, registrations = [], []
    for k, points in enumerate(measured):
        if progress is not None:
            progress("registration", k, len(measured))
        points = points[np.isfinite(points).all(axis=1)]
        if register:
            found = register_rigid(points, nominal.points, lattice)
            registrations.append(found)
            found_errors.append(_error(points, nominal, found))
        else:  # piston and tilt off, as a registration would take them
            from .form_error import form_error

            found_errors.append(form_error(Cloud(points), nominal,
                                           remove=("piston", "tilt")).error)
    if progress is not None:
        progress("registration", len(measured), len(measured))
    return np.array(found_errors), registrations


def pooled_nonrepeatable(nominal, filtered, area, cutoffs, mean_power, memory: LoopMemory,
                         stated, repeatability_nm) -> tuple[np.ndarray, int, str]:
    """S_n per band, pooled with the loop's earlier passes by degrees of freedom, and whence:
    a pass of n parts adds its scatter (n - 1 degrees); a pass of one adds what it measured
    beyond the repeatable power the loop expected (its innovation, one degree); before any
    of that, the stated repeatability spread as a white field spreads."""
    n = len(filtered)
    own, degrees = None, 0
    if n >= 2:
        mean = filtered.mean(axis=0)
        own = np.sum([power(split(nominal, f - mean, cutoffs), area) for f in filtered], axis=0)
        degrees = n - 1
        source = f"the scatter of {n} parts"
    elif memory.last_gain is not None and memory.last_repeatable is not None:
        # measured = (1 - G)^2 S_r + G^2 S_n / n' + S_n: the last correction's leftover, the
        # noise it carried in, this part's own; solved for S_n
        g, n_last = memory.last_gain, memory.last_measurements
        own = np.maximum(mean_power - (1 - g) ** 2 * memory.last_repeatable, 0.0) / (
            1 + g ** 2 / n_last)
        degrees = 1
        source = "what this pass measured beyond the last correction's leftover"
    if memory.nonrepeatable is not None and memory.degrees > 0:
        if own is None:
            return memory.nonrepeatable, memory.degrees, "the loop's earlier passes"
        own = own + memory.nonrepeatable * memory.degrees
        degrees += memory.degrees
        source += ", pooled with the loop's earlier passes"
    if own is not None:
        return own / degrees, degrees, source
    if stated is None:
        raise ToolpathParameterError(
            "one measurement cannot tell what repeats: give the machine's repeatability "
            "(--repeatability NM, the RMS by which parts cut with one program differ, / "
            "sqrt 2), measure parts cut with one program, or continue a loop that did")
    return stated, 0, f"the stated repeatability, {repeatability_nm:g} nm"


def _error(points: np.ndarray, nominal: Cloud, found: Registration) -> np.ndarray:
    """measured - nominal at the nominal points, the measurement registered onto them."""
    from .registration import NAMES, registered_error

    params = np.array([found.values[n] for n in NAMES])
    out = np.full(len(nominal.points), np.nan)
    finite = np.isfinite(nominal.points).all(axis=1)
    out[finite] = registered_error(points, nominal.points[finite], params)
    return out
