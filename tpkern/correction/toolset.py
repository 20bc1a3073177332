"""The tool set from the part: δx and δh (tpkern.tool.tool_set's model) fitted from measured form.

Two features, each read from the map that can show it:

- **δx from the whole map**, away from the axis: the measured surface is the nominal seen
  through the tool set, m(ρ, θ) = f(√(ρ² − δh²) − δx, θ − atan2(δh, ρ)), so to first order
  m − f = −f_ρ δx − g_t δh, f_ρ the radial slope and g_t = ∂f/∂θ / ρ the tangential one
  (zero on a rotationally symmetric part: there δh does not show). Least squares at the
  nominal's points beyond ``AXIS_EXCLUSION_MM``, with piston, tilt, the measurement's
  lateral placement and the low-order form errors a machine leaves anyway (power,
  astigmatism, coma, spherical) fitted alongside, and any of them the part cannot tell
  apart from the others dropped (a sphere's shift is a tilt). The model's higher orders
  (f_θθ (δh/ρ)² / 2, f_ρ δh² / 2ρ) come from the exact map, iterated. Uncertainty:
  s² (BᵀB)⁻¹, inflated by N / N_eff for correlated residuals
  (tpkern.correction.registration.effective_points).
- **|δh| from a fine map of the centre**: inside radius |δh| the nose's plane never reaches,
  so a cylinder of uncut stock (the pip) stands there. The connected region around the axis
  above half the pip's height holds N nodes: its wall lies between the N-th and (N+1)-th
  node distance from the region's centroid, the radius their mean; uncertainty from that
  bracket (uniform: width / √12), from the lattice's quantisation of its area (each edge
  node in or out as its share of the wall falls, a variance of at most 1/4 of a node's
  area: σ_A = s² √(edge / 4)) and from the half-height threshold (the radius at 1/4 and
  3/4 of the height), in quadrature. Its sign shows only where the whole-map fit sees the
  tangential term (a freeform).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from ..errors import CloudGeometryError
from .form_error import AXIS_EXCLUSION_MM

OBSERVABLE = 1e-3      # a column the nuisance leaves less of than this fraction: not shown
PIP_MIN_NM = 20.0      # a pip lower than this (or than 10 noise sigma) is not told from the noise
PIP_MIN_PIXELS = 12    # a pip's region of fewer nodes is below what the lattice resolves (r < 2 s)
NONLINEAR_ITERATIONS = 3  # the exact model's remainder settles below 1e-4 of dx in two
SIGNIFICANT = 2.0      # sigma: below this a fitted offset is reported as zero within its noise


@dataclass
class ToolSetFit:
    """What the maps show: offsets (mm) with their standard uncertainties, the centre feature,
    and one line for every parameter a map could not show."""

    dx: Optional[float] = None
    dx_sigma: float = math.nan
    dh: Optional[float] = None          # signed where the part shows the sign, else |dh|
    dh_sigma: float = math.nan
    dh_signed: bool = False
    dh_tangential: Optional[float] = None   # the whole map's signed estimate, where shown
    dh_tangential_sigma: float = math.nan
    pip: Optional[dict] = None
    maps: dict = field(default_factory=dict)
    refused: list = field(default_factory=list)

    def correction(self) -> list:
        """What to do at the machine, a line a parameter."""
        lines = []
        if self.dx is not None:
            if abs(self.dx) <= SIGNIFICANT * self.dx_sigma:
                lines.append(f"X: leave it (dx {_um(self.dx)} +/- {_um(self.dx_sigma)} um)")
            else:
                lines.append(f"X: move the tool {-1e3 * self.dx:+.1f} um in X (its tip "
                             f"passes the axis at X {1e3 * self.dx:+.1f} um)")
        if self.dh is not None:
            size = abs(self.dh)
            if self.dh_signed:
                verb = "raise" if self.dh < 0 else "lower"
                side = "below" if self.dh < 0 else "above"
                lines.append(f"height: {verb} the tool {1e3 * size:.1f} um (it sits "
                             f"{1e3 * size:.1f} um {side} centre, +Y up)")
            else:
                lines.append(f"height: bring the tool {1e3 * size:.1f} um nearer centre height "
                             "(this part does not show whether it sits above or below: a "
                             "rotationally symmetric part turns every side alike)")
        return lines

    def covers_axis(self) -> bool:
        """Whether any map reaches the spindle axis (its centre could show a pip)."""
        return any("does not cover the spindle axis" not in (
            m.get("centre", {}).get("why_not") or "") for m in self.maps.values())

    def nearest_axis_mm(self) -> float:
        return min((m["nearest_axis_mm"] for m in self.maps.values()), default=math.inf)

    def tool_offset_option(self) -> Optional[str]:
        """The --tool-offset that cuts the next part right with the tool as it is."""
        if self.dx is None and self.dh is None:
            return None
        dh = self.dh if (self.dh is not None and self.dh_signed) else None
        return f"{(self.dx or 0.0):.4f},{(dh or 0.0):.4f}"

    def as_report(self) -> dict:
        um = lambda v: None if v is None or math.isnan(v) else 1e3 * v  # noqa: E731
        return {"dx_um": um(self.dx), "dx_sigma_um": um(self.dx_sigma),
                "dh_um": um(self.dh), "dh_sigma_um": um(self.dh_sigma),
                "dh_sign_shown": self.dh_signed,
                "dh_tangential_um": um(self.dh_tangential),
                "dh_tangential_sigma_um": um(self.dh_tangential_sigma),
                "pip": self.pip, "maps": self.maps, "not_shown": self.refused,
                "correction": self.correction(),
                "tool_offset_option": self.tool_offset_option()}


def _um(value: float) -> str:
    return f"{round(1e3 * value, 3) + 0.0:+.3f}"  # never "-0.000"


def slopes(nominal: np.ndarray) -> np.ndarray:
    """(f_x, f_y) at the nominal points from their quadratic-fit normals."""
    from .registration import surface_normals

    n = surface_normals(nominal)
    return -n[:, :2] / n[:, 2:3]


def fit_offsets(measured: np.ndarray, nominal: np.ndarray, name: str = "the map",
                gradient: Optional[np.ndarray] = None, dh_known: float = 0.0) -> dict:
    """δx (and, where the part shows it, signed δh) from a whole map: see the module.
    ``dh_known``: |δh| from the pip, for the model's δh² terms where the map cannot fit δh.

    Returns {"dx": (value, sigma) or None, "dh": (value, sigma) or None, "points": n,
    "residual_rms_nm": ..., "why_not": {name: line}}."""
    from .deviation import deviation_at
    from .registration import effective_points

    nominal = nominal[np.isfinite(nominal).all(axis=1)]
    e = deviation_at(measured, nominal)
    rho = np.hypot(nominal[:, 0], nominal[:, 1])
    g = slopes(nominal) if gradient is None else gradient
    use = np.isfinite(e) & (rho >= AXIS_EXCLUSION_MM) & np.isfinite(g).all(axis=1)
    if use.sum() < 50:
        raise CloudGeometryError(
            f"{name}: fewer than 50 of its points meet the nominal beyond "
            f"{AXIS_EXCLUSION_MM} mm of the axis: nothing to fit the tool set from")
    x, y, r = nominal[use, 0], nominal[use, 1], rho[use]
    fx, fy = g[use, 0], g[use, 1]
    radial = (x * fx + y * fy) / r
    tangential = (-y * fx + x * fy) / r
    scale = max(float(np.max(r)), 1e-9)
    u, v, q = x / scale, y / scale, r / scale
    # piston, tilt and the map's placement; and the low-order form errors a machine leaves
    # whatever the tool set (power, astigmatism, coma, spherical: smooth across the axis,
    # where a tool set's cone is not), so that they are not taken for dx
    nuisance = np.column_stack([np.ones_like(x), u, v, fx, fy, q * q, u * u - v * v, 2 * u * v,
                                q * q * u, q * q * v, q ** 4])
    left_vectors, s, _ = np.linalg.svd(nuisance / np.linalg.norm(nuisance, axis=0),
                                       full_matrices=False)
    basis = left_vectors[:, s > 1e-8 * s[0]]
    project = lambda v: v - basis @ (basis.T @ v)  # noqa: E731
    target = project(e[use])
    columns, names, why = [], [], {}
    for label, column in (("dx", -radial), ("dh", -tangential)):
        left = project(column)
        size = np.linalg.norm(column)
        # shown: the nuisance leaves it, and 1 um of it moves the surface 0.01 nm RMS or more
        if (size == 0 or np.linalg.norm(left) < OBSERVABLE * size
                or np.linalg.norm(left) / np.sqrt(left.size) < 1e-5):
            why[label] = ("the part turns every side alike (no tangential slope): the map "
                          "cannot show the sign or size of dh" if label == "dh" else
                          "the part's radial slope is what piston, tilt and placement "
                          "already take (a flat): the map cannot show dx")
            continue
        columns.append(left)
        names.append(label)
    out: dict[str, Any] = {"dx": None, "dh": None, "points": int(use.sum()), "why_not": why}
    if not columns:
        return out
    B = np.column_stack(columns)
    coef, *_ = np.linalg.lstsq(B, target, rcond=None)
    # the model's higher orders (a freeform's f_θθ (δh/ρ)² / 2 and f_ρ δh² / 2ρ reach nm near
    # the axis): what the exact map adds to the linear terms, from the nominal's cubic fits,
    # taken off the data and the fit repeated until it settles
    for _ in range(NONLINEAR_ITERATIONS):
        shift = dict(zip(names, coef))
        remainder = (_seen_through(nominal[use], shift.get("dx", 0.0), shift.get("dh", dh_known),
                                   nominal)
                     - B @ coef)
        coef, *_ = np.linalg.lstsq(B, project(e[use] - remainder), rcond=None)
    resid = project(e[use] - remainder) - B @ coef
    dof = max(B.shape[0] - B.shape[1] - basis.shape[1], 1)
    s2 = float(resid @ resid) / dof
    ok = np.ones(resid.shape[0], dtype=bool)
    n_eff = effective_points(resid, ok, nominal[use], None)
    cov = s2 * np.linalg.inv(B.T @ B) * (resid.shape[0] / n_eff)
    for k, label in enumerate(names):
        out[label] = (float(coef[k]), float(np.sqrt(cov[k, k])))
    out["residual_rms_nm"] = float(np.sqrt(np.mean(resid ** 2)) * 1e6)
    out["effective_points"] = n_eff
    return out


def _seen_through(points: np.ndarray, dx: float, dh: float, nominal: np.ndarray) -> np.ndarray:
    """f(T(n)) - f(n) at the nominal points n: the nominal seen through the tool set
    (tpkern.tool.tool_set.twin_heights away from the axis), both from the nominal's local cubic
    fits, so that their own error cancels."""
    from ..method.cubic import cubic_weights

    rho = np.hypot(points[:, 0], points[:, 1])
    along = np.sqrt(np.maximum(rho * rho - dh * dh, 0.0))
    source = along - dx
    turn = np.arctan2(points[:, 1], points[:, 0]) - np.arctan2(dh, along)
    moved = np.column_stack([source * np.cos(turn), source * np.sin(turn)])
    both = cubic_weights(nominal, np.concatenate([moved, points[:, :2]]))
    heights = both.apply(nominal[:, 2])
    return heights[:len(points)] - heights[len(points):]


def fit_pip(measured: np.ndarray, nominal: np.ndarray, name: str = "the map") -> dict:
    """The centre feature of a fine map over the axis: the pip's radius (|δh|) and height,
    or why the map cannot show it. Returns {"radius": (value, sigma)} or {"why_not": line},
    with the map's spacing and the feature's figures."""
    from scipy import ndimage

    from ..method.lattice import detect_lattice
    from .deviation import measured_at

    finite = measured[np.isfinite(measured).all(axis=1)]
    lattice = detect_lattice(finite[:, :2])
    if lattice is None:
        return {"why_not": f"{name} is not a lattice map: the pip's area needs one (an "
                           "interferometer's or a microscope's height map)"}
    spacing = float(np.sqrt(np.prod(lattice.spacing)))
    nearest = float(np.min(np.hypot(finite[:, 0], finite[:, 1])))
    if nearest > 1.5 * spacing:
        return {"spacing_um": 1e3 * spacing,
                "why_not": f"{name} does not cover the spindle axis (its nearest point lies "
                           f"{nearest:.4g} mm from it): no centre, no pip to read dh from"}
    e = finite[:, 2] - measured_at(nominal[np.isfinite(nominal).all(axis=1)], finite[:, :2])
    keep = np.isfinite(e)
    # the background: a plane through what is not the pip (fitted twice, outliers dropped)
    design = np.column_stack([np.ones(len(e)), finite[:, 0], finite[:, 1]])
    rest = e - np.median(e[keep])  # a median first: the pip would pull a mean up
    for _ in range(4):
        sigma = 1.4826 * float(np.median(np.abs(rest[keep] - np.median(rest[keep]))))
        inlier = keep & (np.abs(rest) <= max(3 * sigma, 1e-9))
        plane, *_ = np.linalg.lstsq(design[inlier], e[inlier], rcond=None)
        rest = e - design @ plane
    image = lattice.image(np.where(keep, rest, np.nan))
    floor = max(10 * sigma, PIP_MIN_NM * 1e-6)
    axis = _axis_node(lattice)
    facts = {"spacing_um": 1e3 * spacing, "noise_nm": 1e6 * sigma}
    first = _region(image, floor, axis, ndimage)
    if first is None:
        return {**facts, "why_not":
                f"{name}: no pip taller than {1e6 * floor:.0f} nm at the axis, so |dh| is "
                f"below what a {1e3 * spacing:.3g} um lattice shows (~{2e3 * spacing:.3g} um); "
                "a cusp or dip there is the X set (dx)"}
    height = float(np.median(image[first]))
    radii = {}
    for level in (0.25, 0.5, 0.75):
        region = _region(image, level * height, axis, ndimage)
        if region is None:
            continue
        radii[level] = (region, float(np.sqrt(region.sum() * spacing ** 2 / np.pi)))
    region, radius = radii[0.5]
    if region.sum() < PIP_MIN_PIXELS:
        return {**facts, "why_not":
                f"{name}'s lattice ({1e3 * spacing:.3g} um) is coarser than the pip it shows "
                f"({int(region.sum())} node(s)): give a fine map of the centre (a white-light "
                f"interferometer's or a microscope's, <= {1e3 * radius / 3:.2g} um)"}
    if region[0, :].any() or region[-1, :].any() or region[:, 0].any() or region[:, -1].any():
        return {**facts, "why_not": f"{name}: the pip reaches the map's edge: map a wider "
                                    "centre"}
    edge = int((region & ~ndimage.binary_erosion(region)).sum())
    jj, ii = np.nonzero(region)
    centre = lattice.origin + ii.mean() * lattice.a + jj.mean() * lattice.b
    # the radius the lattice's own count gives: the pip holds the N nodes nearest its centre,
    # so its wall lies between the N-th and the (N+1)-th distance (a wide bracket where the
    # nodes sit symmetric about the centre, as on a map centred on the axis node)
    rows, cols = np.nonzero(np.isfinite(image))
    nodes = lattice.origin + cols[:, None] * lattice.a + rows[:, None] * lattice.b
    distance = np.sort(np.hypot(*(nodes - centre).T))
    count = int(region.sum())
    low, high = distance[count - 1], distance[min(count, distance.size - 1)]
    radius = 0.5 * (low + high)
    quantised = spacing ** 2 * np.sqrt(edge / 4.0) / (2 * np.pi * radius)
    spread = (abs(radii[0.25][1] - radii[0.75][1]) / 2 if 0.25 in radii and 0.75 in radii
              else spacing)
    bracket = (high - low) / np.sqrt(12.0)
    return {**facts, "radius": (radius, float(np.sqrt(quantised ** 2 + spread ** 2
                                                       + bracket ** 2))),
            "height_um": 1e3 * height, "centre_xy_um": (1e3 * centre).tolist(),
            "nodes": int(region.sum())}


def _axis_node(lattice) -> tuple:
    u, v = lattice.fractional(np.zeros((1, 2)))
    return (int(np.clip(np.rint(v[0]), 0, lattice.shape[0] - 1)),
            int(np.clip(np.rint(u[0]), 0, lattice.shape[1] - 1)))


def _region(image: np.ndarray, level: float, axis: tuple, ndimage) -> Optional[np.ndarray]:
    """The connected region above ``level`` that holds, or comes nearest, the axis node."""
    above = np.nan_to_num(image, nan=-np.inf) > level
    labels, count = ndimage.label(above)
    if not count:
        return None
    j, i = axis
    window = labels[max(j - 2, 0):j + 3, max(i - 2, 0):i + 3]
    found = window[window > 0]
    if not found.size:
        return None
    return labels == np.bincount(found).argmax()


def fit_tool_set(nominal: np.ndarray, maps: list) -> ToolSetFit:
    """The tool set from ``maps`` [(name, points)]: δx from the map with the most points
    beyond the axis zone, |δh| from the finest map over the axis; one line for each
    parameter no map shows."""
    fit = ToolSetFit()
    nominal = np.asarray(nominal, float)
    reach = []
    for name, points in maps:
        finite = points[np.isfinite(points).all(axis=1)]
        rho = np.hypot(finite[:, 0], finite[:, 1])
        reach.append(int((rho >= AXIS_EXCLUSION_MM).sum()))
        fit.maps[name] = {"points": int(finite.shape[0]),
                          "largest_radius_mm": float(rho.max()) if rho.size else 0.0,
                          "nearest_axis_mm": float(rho.min()) if rho.size else np.inf}
    pips = []
    for name, points in maps:
        pip = fit_pip(points, nominal, name)
        fit.maps[name]["centre"] = {k: v for k, v in pip.items() if k != "radius"}
        pips.append((pip.get("spacing_um", np.inf), name, pip))
    shown = [p for p in pips if "radius" in p[2]]
    finest_pip = min(shown, key=lambda p: p[0]) if shown else None
    whole = int(np.argmax(reach)) if reach and max(reach) >= 50 else None
    if whole is None:
        fit.refused.append("dx: no map reaches beyond the axis zone "
                           f"({AXIS_EXCLUSION_MM} mm): give a map of the whole part")
    else:
        name, points = maps[whole]
        offsets = fit_offsets(points, nominal, name, dh_known=(
            finest_pip[2]["radius"][0] if finest_pip else 0.0))
        fit.maps[name]["used_for"] = "dx"
        fit.maps[name]["residual_rms_nm"] = offsets.get("residual_rms_nm")
        if offsets["dx"] is not None:
            fit.dx, fit.dx_sigma = offsets["dx"]
        else:
            fit.refused.append(f"dx: {offsets['why_not']['dx']} ({name})")
        if offsets["dh"] is not None:
            fit.dh_tangential, fit.dh_tangential_sigma = offsets["dh"]
    if finest_pip is not None:
        _, name, pip = finest_pip
        radius, sigma = pip["radius"]
        fit.pip = {"radius_um": 1e3 * radius, "radius_sigma_um": 1e3 * sigma,
                   "height_um": pip["height_um"], "centre_xy_um": pip["centre_xy_um"],
                   "map": name}
        fit.maps[name]["used_for"] = "dh" if "used_for" not in fit.maps[name] else "dx, dh"
        fit.dh, fit.dh_sigma = radius, sigma
        if fit.dh_tangential is not None and abs(fit.dh_tangential) > 3 * fit.dh_tangential_sigma:
            # a freeform's turned features give δh signed and finer than the pip's area
            fit.dh, fit.dh_sigma = fit.dh_tangential, fit.dh_tangential_sigma
            fit.dh_signed = True
    elif fit.dh_tangential is not None:
        fit.dh, fit.dh_sigma, fit.dh_signed = fit.dh_tangential, fit.dh_tangential_sigma, True
    else:
        finest = min(pips, key=lambda p: p[0]) if pips else None
        fit.refused.append("dh: " + (finest[2]["why_not"] if finest else "no map given"))
    if fit.dh is not None and not fit.dh_signed and fit.dh_tangential is None:
        fit.refused.append("dh's sign: the part turns every side alike (rotationally "
                           "symmetric): only a freeform or a test face shows above or below")
    return fit
