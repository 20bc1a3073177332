"""Corrective machining: form error of a measurement, its filtering, the compensated cloud.

measured - nominal in Z at the nominal points (the measurement interpolated linearly onto
them, after an optional lateral registration), with optional piston and tilt removal; the
error filtered on the nominal grid; corrected cloud = nominal - gain * filtered error.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import CloudGeometryError, ToolpathParameterError
from ..pipeline.memory import clean_points
from ..types import Cloud
from .deviation import deviation_at, measured_at
from .filters import gaussian_filter, robust_gaussian_filter

REMOVABLE = ("piston", "tilt")
FILTERS = ("robust", "gaussian", "none")

AXIS_EXCLUSION_MM = 0.5  # PV figures leave out the axis, where turning leaves its centre mark


@dataclass
class FormError:
    """Form error at the nominal points (mm), NaN where the measurement has no data."""

    xy: np.ndarray
    error: np.ndarray
    removed: dict = field(default_factory=dict)       # piston (mm), tilt_x, tilt_y (mm/mm)
    # where the measurement sits relative to the nominal: m(R n + t) matches n
    # (tpkern.correction.registration): dx, dy (mm), rotation_deg, and all six with their
    # uncertainties under "rigid"
    registration: dict = field(default_factory=dict)


def mean_of_parts(errors: np.ndarray) -> np.ndarray:
    """The mean over measurements (rows) at every point, NaN where none measured it (no
    warning: a point outside every measurement is normal)."""
    known = np.isfinite(errors)
    count = known.sum(axis=0)
    total = np.where(known, errors, 0.0).sum(axis=0)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def form_error(measured: Cloud, nominal: Cloud, remove=(), register: bool = False) -> FormError:
    """measured - nominal (mm) at the nominal points."""
    unknown = [r for r in remove if r not in REMOVABLE]
    if unknown:
        raise ToolpathParameterError(f"cannot remove {', '.join(unknown)}; choose from "
                                     f"{', '.join(REMOVABLE)}")
    meas, _ = clean_points(measured.points)
    nom = nominal.points
    xy = nom[:, :2]
    registration: dict[str, Any] = {}
    if register:  # six degrees of freedom, each with its uncertainty
        from .registration import NAMES, register_rigid, registered_error

        lattice = grid_indices(nominal) if nominal.grid is not None else None
        found = register_rigid(meas, nom, lattice)
        registration = {"dx": found.values["dx"], "dy": found.values["dy"],
                        "rotation_deg": float(np.degrees(found.values["clocking"])),
                        "rigid": found.as_report(),
                        "unobservable": list(found.unobservable)}
        error = np.full(len(nom), np.nan)
        finite = np.isfinite(nom).all(axis=1)
        error[finite] = registered_error(meas, nom[finite],
                                         np.array([found.values[n] for n in NAMES]))
    else:
        error = deviation_at(meas, nom)
    removed: dict[str, Any] = {}
    ok = np.isfinite(error)
    if not ok.any():
        raise CloudGeometryError("the measurement does not overlap the nominal cloud")
    if "tilt" in remove:
        basis = np.column_stack([np.ones(ok.sum()), xy[ok]])
        coef = np.linalg.lstsq(basis, error[ok], rcond=None)[0]
        error = error - (coef[0] + xy[:, 0] * coef[1] + xy[:, 1] * coef[2])
        removed.update(piston=float(coef[0]), tilt_x=float(coef[1]), tilt_y=float(coef[2]))
    elif "piston" in remove:
        removed["piston"] = float(np.nanmean(error))
        error = error - removed["piston"]
    return FormError(xy, error, removed, registration)


def grid_indices(nominal: Cloud) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """Row and column of every point of a gridded cloud on its lattice."""
    if nominal.grid is None:
        raise ToolpathParameterError("filtering needs a gridded nominal cloud (kind grid with "
                                     "its lattice); resample scattered clouds first")
    (x0, y0), (dx, dy), shape = nominal.grid.origin, nominal.grid.spacing, nominal.grid.shape
    col = np.rint((nominal.points[:, 0] - x0) / dx).astype(int)
    row = np.rint((nominal.points[:, 1] - y0) / dy).astype(int)
    if (col.min() < 0 or row.min() < 0 or col.max() >= shape[1] or row.max() >= shape[0]
            or np.abs(x0 + col * dx - nominal.points[:, 0]).max() > 1e-6 * dx):
        raise CloudGeometryError("the nominal cloud's points are not on its stated lattice")
    return row, col, shape


def filter_error(nominal: Cloud, error: np.ndarray, cutoff: float, method: str = "robust",
                 order: int = 0) -> tuple[np.ndarray, dict]:
    """The form error filtered on the nominal lattice, dropouts filled; and a report.

    The report's ``rejected`` (not JSON) marks the points the robust filter gave no weight.
    """
    if method not in FILTERS:
        raise ToolpathParameterError(f"filter {method!r} unknown; choose one of {FILTERS}")
    if method == "none":
        return error.copy(), {"filter": "none", "rejected": np.zeros(len(error), bool)}
    if nominal.grid is None:
        return _filter_scattered(nominal, error, cutoff, method, order)
    row, col, shape = grid_indices(nominal)
    image = np.full(shape, np.nan)
    image[row, col] = error
    if method == "gaussian":
        mean = gaussian_filter(image, nominal.grid.spacing, cutoff, order=order, fill=True)
        report: dict[str, Any] = {"filter": "gaussian",
                                  "rejected": np.zeros(len(error), bool)}
    else:
        mean, report = robust_gaussian_filter(image, nominal.grid.spacing, cutoff, order=order,
                                              fill=True)
        report["filter"] = "robust"
        report["rejected"] = (report.pop("weights")[row, col] == 0) & np.isfinite(error)
    report.update(cutoff_mm=cutoff, order=order,
                  dropouts=int(np.isnan(error).sum()), dropouts_filled=True)
    return mean[row, col], report


def _filter_scattered(nominal: Cloud, error: np.ndarray, cutoff: float, method: str,
                      order: int) -> tuple[np.ndarray, dict]:
    """A scattered nominal's error filtered on a lattice: the error interpolated linearly
    onto a Cartesian lattice at the cloud's point spacing (NaN where no measured nominal
    point surrounds a node), filtered there like a gridded nominal's, and read back at the
    nominal points by bilinear interpolation of the filtered lattice."""
    from scipy.interpolate import RegularGridInterpolator

    from ..method.neighbours import typical_spacing
    from ..types import GridInfo

    finite = np.isfinite(nominal.points).all(axis=1)
    xy = nominal.points[finite, :2]
    h = typical_spacing(nominal.points[finite])
    lo = xy.min(axis=0) - h
    shape = (int(np.ceil((xy[:, 1].max() + h - lo[1]) / h)) + 1,
             int(np.ceil((xy[:, 0].max() + h - lo[0]) / h)) + 1)
    gx, gy = np.meshgrid(lo[0] + h * np.arange(shape[1]), lo[1] + h * np.arange(shape[0]))
    nodes = np.column_stack([gx.ravel(), gy.ravel()])
    known = finite & np.isfinite(error)
    samples = np.column_stack([nominal.points[known, :2], error[known]])
    lattice_error = measured_at(samples, nodes)
    lattice = Cloud(np.column_stack([nodes, np.zeros(len(nodes))]), kind="grid",
                    grid=GridInfo((float(lo[0]), float(lo[1])), (h, h), shape))
    filtered_nodes, report = filter_error(lattice, lattice_error, cutoff, method, order)
    image = filtered_nodes.reshape(shape)
    back = RegularGridInterpolator((gy[:, 0], gx[0]), image, bounds_error=False,
                                   fill_value=np.nan)
    filtered = np.full(len(error), np.nan)
    filtered[finite] = back(nominal.points[finite][:, [1, 0]])
    rejected = np.zeros(len(error), bool)
    report["rejected"] = rejected
    report["scattered"] = {"lattice_spacing_mm": h, "lattice_shape": list(shape)}
    return filtered, report


def correction_on_part(nominal: Cloud, error: np.ndarray, filtered: np.ndarray,
                       taper: float) -> tuple[np.ndarray, dict]:
    """The correction to take off every point of the part, and where it was measured.

    The part is the nominal's finite points: a NaN node of a nominal height map lies outside
    the part (the layout of a circular aperture on a square map), not in a dropout, and stays
    as it is. Part points the measurement covers take the filtered error; part points beyond
    it keep their nominal height with the correction tapered from its value at the measured
    edge to zero over ``taper`` mm (one filter cut-off), by a raised cosine of the distance
    to the nearest measured point (so the next pass has no step at the edge). Returns the
    correction (mm, NaN only outside the part) and the coverage report (areas in mm^2).
    """
    from scipy.spatial import cKDTree

    part = np.isfinite(nominal.points[:, 2])
    measured = part & np.isfinite(error)
    if not measured.any():
        raise CloudGeometryError("the measurement covers no point of the nominal part")
    usable = measured & np.isfinite(filtered)
    correction = np.full(len(error), np.nan)
    correction[usable] = filtered[usable]
    rest = np.flatnonzero(part & ~usable)
    xy = nominal.points[:, :2]
    if rest.size:
        # the value at the nearest measured point, faded by the distance to it
        distance, nearest = cKDTree(xy[usable]).query(xy[rest])
        fade = np.where(distance < taper, 0.5 * (1.0 + np.cos(np.pi * distance / taper)), 0.0)
        correction[rest] = fade * filtered[np.flatnonzero(usable)[nearest]]
    cell = (float(np.prod(nominal.grid.spacing)) if nominal.grid is not None
            else float(np.pi * np.ptp(xy[part, 0]) * np.ptp(xy[part, 1]) / 4 / part.sum()))
    report = {"part_points": int(part.sum()), "measured_points": int(measured.sum()),
              "uncovered_points": int((part & ~measured).sum()),
              "corrected_area_mm2": float(measured.sum() * cell),
              "uncovered_area_mm2": float((part & ~measured).sum() * cell),
              "measured_fraction": float(measured.sum() / part.sum()),
              "taper_mm": float(taper)}
    return correction, report


def compensate(nominal: Cloud, correction: np.ndarray, gain: float = 1.0) -> Cloud:
    """corrected = nominal - gain * correction (Z only) on the part (the nominal's finite
    points); the points outside the part stay as they are; no NaN may reach the part."""
    part = np.isfinite(nominal.points[:, 2])
    if not np.isfinite(correction[part]).all():
        raise CloudGeometryError(f"{int((~np.isfinite(correction[part])).sum())} nominal "
                                 "point(s) have no correction (no measurement near them)")
    points = nominal.points.copy()
    points[part, 2] -= gain * correction[part]
    attrs = dict(nominal.attrs, compensated_with_gain=gain)
    return Cloud(points, kind=nominal.kind, grid=nominal.grid, attrs=attrs)


def pv_rms(values: np.ndarray, mask=None) -> dict:
    """PV and RMS in nm of finite values (mm) within ``mask``."""
    v = np.asarray(values, float)
    keep = np.isfinite(v) if mask is None else (np.isfinite(v) & mask)
    v = v[keep] * 1e6
    return {"pv_nm": float(v.max() - v.min()),
            "rms_nm": float(np.sqrt(np.mean((v - v.mean()) ** 2)))}
