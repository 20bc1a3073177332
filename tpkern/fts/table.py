"""The fast tool servo's table: a rotationally symmetric base and the Z offsets on a polar grid.

A fast tool servo (FTS) machine cuts a freeform surface in two parts: the CNC runs a
rotationally symmetric X-Z base program, and a separate servo controller adds a Z offset read
from a table indexed by the spindle angle and the radius (research notes section 2). The table
here is the tool-center height z(r_i, theta_j) of the method (the same heights as the tool
path's) less its mean over each ring, the base:

    base(r_i) = mean_j z(r_i, theta_j),        dz[i, j] = z(r_i, theta_j) - base(r_i),

with r_i = i * radial_step (i = 0 ... n_r - 1, ring 0 on the axis) and theta_j = j * 360 / N_theta
degrees (the workpiece frame's polar angle, counter-clockwise from +x seen from +z; the point
at theta is under the tool at C = -theta, conventions).

The table's interpolation is a tensor 4-point Lagrange cubic: in theta periodic over the
ring; in r over the 4 rings around (one-sided at the outer rim), a ring at -r_i being ring
r_i turned by 180 deg (the surface through the axis), so rings 0 and 1 need no special case.
It reproduces cubics; its error is below (9/16) / 24 h^4 max|f''''| per direction (h the
step): measured on z1 (b = 1) at 1E6 points, r <= 10 mm, radial_step 0.01 mm, half a column
off the nodes (its worst place in theta), 0.07 nm with N_theta = 720. The
base between rings is the same cubic of the ring means, so base + dz is exactly the cubic of z:
:func:`reconstructed` is what the servo and the CNC together play.

Stroke is max - min of dz; the servo's band is read per harmonic: dz over ring i is
sum_k A_k cos(k theta + phi_k), played at spindle speed n as k n / 60 Hz, and the servo
must follow the highest harmonic that matters (A_k >= ``significant``, 1 nm by default).
Peak velocity and acceleration are bounded by sum_k k Omega A_k and sum_k (k Omega)^2 A_k.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from ..errors import ToolpathParameterError
from ..types import Spiral, Tool, ToolPath

SIGNIFICANT_NM = 1.0  # a harmonic smaller than this is no part of the band


@dataclass
class FtsTable:
    """The base (n_r,) and the offsets dz (n_r, N_theta) of the tool-center height, mm, on
    rings r_i = i * radial_step and angles theta_j = j * 360 / N_theta degrees."""

    radial_step: float
    base: np.ndarray
    dz: np.ndarray
    tool: Tool = field(default_factory=Tool)
    spiral: Spiral = field(default_factory=Spiral)

    @property
    def radii(self) -> np.ndarray:
        return self.radial_step * np.arange(len(self.base))

    @property
    def n_theta(self) -> int:
        return self.dz.shape[1]

    @property
    def theta_deg(self) -> np.ndarray:
        return np.arange(self.n_theta) * (360.0 / self.n_theta)


def polar_grid(r_max: float, radial_step: float, n_theta: int) -> np.ndarray:
    """The table's nodes (n_r * N_theta, 2), ring after ring, up to the last ring within
    ``r_max``."""
    if not radial_step > 0 or n_theta < 8 or n_theta % 2:
        raise ToolpathParameterError(f"an FTS table needs radial_step > 0 and an even N_theta "
                                     f">= 8, got {radial_step} and {n_theta}")
    rings = int(np.floor(r_max / radial_step * (1 + 1e-12))) + 1
    if rings < 4:
        raise ToolpathParameterError(f"an FTS table needs 4 or more rings: r_out {r_max} mm "
                                     f"at radial step {radial_step} mm gives {rings}")
    r = radial_step * np.arange(rings)
    theta = np.radians(np.arange(n_theta) * (360.0 / n_theta))
    return np.column_stack([(r[:, None] * np.cos(theta)).ravel(),
                            (r[:, None] * np.sin(theta)).ravel()])


def fts_table(cloud, tool: Tool = Tool(), spiral: Spiral = Spiral(), *, method=None,
              n_theta: int = 720, radial_step: Optional[float] = None,
              tool_edge=None) -> tuple[FtsTable, ToolPath, dict]:
    """The FTS table of a cloud, the tool path it stands for (the spiral's: the base
    program's C and X) and how well the table reconstructs the method's heights (nm): at
    every spiral point, and half a column away from each (the table's worst place in theta).
    The heights on the grid come from the same method (:func:`tpkern.generate_toolpath` at
    the grid's nodes)."""
    from ..pipeline.memory import generate_toolpath

    path = generate_toolpath(cloud, tool=tool, spiral=spiral, method=method,
                             tool_edge=tool_edge)
    step = radial_step or path.spiral.feed
    grid = polar_grid(path.spiral.outer, step, n_theta)
    half = np.radians(180.0 / n_theta)  # the spiral turned by half a column
    between = np.column_stack([path.x * np.cos(half) - path.y * np.sin(half),
                               path.x * np.sin(half) + path.y * np.cos(half)])
    nodes = generate_toolpath(cloud, tool=tool, spiral=path.spiral, method=method,
                              at=np.vstack([grid, between]), tool_edge=tool_edge)
    z = nodes.z[:len(grid)].reshape(-1, n_theta)
    base = z.mean(axis=1)
    table = FtsTable(step, base, z - base[:, None], tool, path.spiral)
    on_path = reconstructed(table, np.column_stack([path.x, path.y])) - path.z
    off_grid = reconstructed(table, between) - nodes.z[len(grid):]
    return table, path, {"spiral_points": len(path),
                         "max_abs_nm": float(np.abs(on_path).max() * 1e6),
                         "between_columns_max_abs_nm": float(np.abs(off_grid).max() * 1e6)}


def _lagrange_weights(t: np.ndarray) -> np.ndarray:
    """Weights (M, 4) of the cubic through nodes 0, 1, 2, 3 at t."""
    return np.column_stack([-(t - 1) * (t - 2) * (t - 3) / 6, t * (t - 2) * (t - 3) / 2,
                            -t * (t - 1) * (t - 3) / 2, t * (t - 1) * (t - 2) / 6])


def _ring_stencil(table: FtsTable, rho: np.ndarray):
    """First ring (may be -1) and weights of the 4 rings around each radius."""
    u = rho / table.radial_step
    first = np.clip(np.floor(u).astype(int) - 1, -1, len(table.base) - 4)
    return first, _lagrange_weights(u - first)


def base_at(table: FtsTable, rho: np.ndarray) -> np.ndarray:
    """The base at radii ``rho``, mm: the cubic of the ring means (ring -1 is ring 1)."""
    first, weights = _ring_stencil(table, np.asarray(rho, dtype=np.float64))
    rings = np.abs(first[:, None] + np.arange(4))
    return np.einsum("ij,ij->i", weights, table.base[rings])


def dz_at(table: FtsTable, xy: np.ndarray) -> np.ndarray:
    """The table's offset at positions ``xy`` (M, 2), mm, by its own interpolation."""
    xy = np.asarray(xy, dtype=np.float64)
    rho = np.hypot(xy[:, 0], xy[:, 1])
    theta = np.mod(np.degrees(np.arctan2(xy[:, 1], xy[:, 0])), 360.0)
    first, w_r = _ring_stencil(table, rho)
    v = theta / (360.0 / table.n_theta)
    column = np.floor(v).astype(int) - 1
    w_t = _lagrange_weights(v - column)
    rings = first[:, None] + np.arange(4)                          # (M, 4)
    turn = np.where(rings < 0, table.n_theta // 2, 0)              # ring -i: ring i at +180
    columns = (column[:, None, None] + np.arange(4)[None, None, :]
               + turn[:, :, None]) % table.n_theta                 # (M, 4, 4)
    values = table.dz[np.abs(rings)[:, :, None], columns]
    return np.einsum("ij,ijk,ik->i", w_r, values, w_t)


def reconstructed(table: FtsTable, xy: np.ndarray) -> np.ndarray:
    """The tool-center height the base program and the servo play together at ``xy``, mm."""
    return base_at(table, np.hypot(xy[:, 0], xy[:, 1])) + dz_at(table, xy)


def base_program_path(table: FtsTable, path: ToolPath) -> ToolPath:
    """The base X-Z program as a tool path: the spiral's C and X, Z the base at X (the CNC
    moves Z with X only; the contacts are not the base's, so NaN)."""
    z = base_at(table, path.X)
    nan = np.full_like(z, np.nan)
    return ToolPath(c=path.c, x=path.x, y=path.y, z=z, X=path.X, Z=z - path.tool.radius,
                    cx=nan, cy=nan, cz=nan, tool=path.tool, spiral=path.spiral,
                    stats=path.stats)


def harmonics(table: FtsTable) -> np.ndarray:
    """Amplitudes A_k (n_r, N_theta / 2 + 1) of dz over every ring, mm (A_0 ~ 0)."""
    spectrum = np.abs(np.fft.rfft(table.dz, axis=1)) * (2.0 / table.n_theta)
    spectrum[:, 0] /= 2.0
    return spectrum


def servo_report(table: FtsTable, spindle_rpm: float, profile=None,
                 significant_nm: float = SIGNIFICANT_NM) -> dict:
    """Stroke, band and peak dynamics the table asks of the servo at ``spindle_rpm``, and,
    with a machine profile's ``[fts]`` limits, whether they hold."""
    amplitude = harmonics(table)
    peak = amplitude.max(axis=0)
    k = np.arange(len(peak))
    carried = np.flatnonzero(peak[1:] >= significant_nm * 1e-6) + 1
    highest = int(carried.max()) if carried.size else 0
    omega = 2 * np.pi * spindle_rpm / 60.0
    report: dict[str, Any] = {
        "stroke_um": float(np.ptp(table.dz) * 1e3), "spindle_rpm": spindle_rpm,
        "significant_nm": significant_nm, "highest_harmonic": highest,
        "band_hz": highest * spindle_rpm / 60.0,
        "largest_harmonic": int(k[1:][np.argmax(peak[1:])]),
        "largest_amplitude_um": float(peak[1:].max() * 1e3),
        "peak_velocity_mm_s": float((amplitude * k * omega).sum(axis=1).max()),
        "peak_acceleration_mm_s2": float((amplitude * (k * omega) ** 2).sum(axis=1).max()),
    }
    limits = getattr(profile, "fts", None) or {}
    if limits.get("stroke") is not None:
        report["stroke_limit_um"] = limits["stroke"] * 1e3
        report["stroke_ok"] = report["stroke_um"] <= report["stroke_limit_um"]
    if limits.get("bandwidth") is not None:
        report["bandwidth_hz"] = limits["bandwidth"]
        report["band_ok"] = report["band_hz"] <= limits["bandwidth"]
        report["rpm_max_for_band"] = (60.0 * limits["bandwidth"] / highest if highest
                                      else None)
    return report
