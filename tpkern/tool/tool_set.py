"""The tool set: where the tool's tip really passes the spindle axis, and what it cuts there.

A tool set off by δx in X and δh in height has its tip, at programmed X and spindle angle C,
at (X + δx, δh) in the spindle's (machine) frame: δh along the machine's y, which at C = 0 is
the workpiece frame's +Y (above centre height where +Y is up). In the workpiece frame W
(``CONVENTIONS.md``: the point under an ideal tool has θ = −C) the tip lies at

    ρ = √((X + δx)² + δh²),   θ = −C + atan2(δh, X + δx).

What follows from it:

- :func:`tip_position` — that map; :func:`compensated` — its inverse applied to a path, the
  program for a tool known to be off (X from √(X² − δh²) − δx, C turned by the tip's angle);
- :func:`twin_heights` — what such a tool cuts: the nominal surface seen through the map
  (a radial shift δx, a turn by the tip's angle, a piston −f′ δh² / 2ρ), inside radius |δh| the
  uncut stock (the *pip*: the nose's plane never comes nearer the axis), and for a rotationally
  symmetric part near the axis the lower envelope of the nose's arc at X = 0 (with δh = 0,
  δx > 0 a cusp ≈ δx² / 2 r_T; δx < 0 an over-cut).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..errors import ToolpathParameterError


@dataclass(frozen=True)
class ToolSet:
    """A tool-set error, mm: ``dx`` where the tip passes the axis (X + dx), ``dh`` its height
    above (+) or below (−) centre, along the machine's y."""

    dx: float = 0.0
    dh: float = 0.0

    @property
    def is_zero(self) -> bool:
        return self.dx == 0.0 and self.dh == 0.0

    def check(self, tool_radius: float, what: str = "--tool-offset") -> "ToolSet":
        """Refuse an offset no program can compensate: NaN, or as large as the nose."""
        values = np.array([self.dx, self.dh])
        if not np.isfinite(values).all():
            raise ToolpathParameterError(f"{what} {self.dx},{self.dh} mm: not a number")
        big = np.abs(values) >= tool_radius
        if big.any():
            name = ("DX", "DH")[int(np.flatnonzero(big)[0])]
            raise ToolpathParameterError(
                f"{what} {self.dx:g},{self.dh:g} mm: {name} is not smaller than the nose radius "
                f"{tool_radius:g} mm; a tool set that far off is a set-up to redo, not a "
                "program to compensate (the option takes mm: 3 um is 0.003)")
        return self

    def describe(self) -> str:
        return (f"tool offset: the tip passes the axis at X {1e3 * self.dx:+.3f} um and "
                f"sits {1e3 * self.dh:+.3f} um off centre height (+Y)")


def parse_tool_offset(text: Optional[str]) -> Optional[ToolSet]:
    """'DX,DH' in mm (as --tool-offset takes it) -> ToolSet; None for None."""
    if text is None:
        return None
    parts = [p.strip() for p in str(text).split(",")]
    try:
        if len(parts) != 2:
            raise ValueError
        dx, dh = (float(p) for p in parts)
    except ValueError:
        raise ToolpathParameterError(
            f"--tool-offset {text!r}: give DX,DH in mm, e.g. 0.003,-0.008 (the tip 3 um past "
            "X, 8 um below centre)") from None
    return ToolSet(dx, dh)


def tip_position(X, C, tool_set: ToolSet):
    """Where the tip at programmed X (mm) and C (degrees) is in W: (ρ, θ in radians)."""
    X = np.asarray(X, dtype=np.float64)
    along = X + tool_set.dx
    rho = np.hypot(along, tool_set.dh)
    theta = -np.radians(np.asarray(C, dtype=np.float64)) + np.arctan2(tool_set.dh, along)
    return rho, theta


def programmed(X, C, tool_set: ToolSet):
    """The programmed X and C that put the offset tip at radius X and angle −C (the inverse
    of :func:`tip_position`). Inside radius |δh| no X reaches: X there is −δx, the tip's
    nearest approach to the axis."""
    X = np.asarray(X, dtype=np.float64)
    along = np.sqrt(np.maximum(X * X - tool_set.dh ** 2, 0.0))
    return along - tool_set.dx, np.asarray(C, dtype=np.float64) + np.degrees(
        np.arctan2(tool_set.dh, along))


def compensated(path, tool_set: Optional[ToolSet], three_axis: bool = True):
    """The path with its machine X (and, three-axis, C) programmed for ``tool_set``; the
    workpiece-frame columns (x, y, z, contact points) stay what the part needs. None or a zero
    offset: the path itself."""
    if tool_set is None or tool_set.is_zero:
        return path
    tool_set.check(path.tool.radius)
    X, C = programmed(path.X, path.c, tool_set)
    if not three_axis:
        return dataclasses.replace(path, X=X)
    return dataclasses.replace(path, X=X, c=_held_turning(path.c, C))


def _held_turning(nominal_c: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``c`` with every step at least half the path's own step: near radius |δh| the tip's
    angle turns faster than the spindle (up to 90° within a few steps, inside ~1.6 |δh| at
    finishing feeds), which would run C backwards; there, where the nose cuts nothing it
    could hit anyway, C is held to that pace."""
    step = np.diff(nominal_c)
    new = np.diff(c)
    slow = new * np.sign(step) < 0.5 * np.abs(step)
    if not slow.any():
        return c
    first = int(np.flatnonzero(slow)[0])
    new = np.where(slow, 0.5 * step, new)
    out = c.copy()
    out[first + 1:] = c[first] + np.cumsum(new[first:])
    return out


def twin_heights(height: Callable, xy: np.ndarray, tool_set: ToolSet, tool_radius: float,
                 stock: float, symmetric: bool = False) -> np.ndarray:
    """Heights (mm) a tool off by ``tool_set`` cuts at ``xy`` (N, 2) when its program is
    right for the surface ``height(x, y)``; ``stock`` (mm) the material the cut leaves where
    the nose never reaches (the pip inside |δh|). ``symmetric``: a rotationally symmetric
    part, whose centre takes the nose's envelope (cusp or over-cut); otherwise the map alone
    (exact away from the axis)."""
    x, y = np.asarray(xy[:, 0], float), np.asarray(xy[:, 1], float)
    rho = np.hypot(x, y)
    theta = np.arctan2(y, x)
    dx, dh = tool_set.dx, tool_set.dh
    reached = rho >= abs(dh)  # the nose plane touches radius |dh| itself
    along = np.sqrt(np.maximum(rho * rho - dh * dh, 0.0))  # the point's place on the nose plane
    uncut = height(x, y) + stock
    centre = float(np.asarray(height(np.zeros(1), np.zeros(1)))[0])
    best = np.full(rho.shape, np.inf)
    # the nose's plane meets the point twice a turn, at s = +along and s = -along; there the
    # tip at programmed X = s - dx cuts what the program meant for (X, the turned angle), and
    # where that X would be negative the nose's arc at X = 0 passes over the point
    for s in (along, -along):
        u = s - dx
        if symmetric:  # a radial profile: the turn changes nothing
            meant = height(np.abs(u), np.zeros_like(u))
        else:
            turn = theta - np.arctan2(dh, s)
            meant = height(np.abs(u) * np.cos(turn), np.abs(u) * np.sin(turn))
        arc = centre + tool_radius - np.sqrt(np.maximum(tool_radius ** 2 - u * u, 0.0))
        z = np.where(u >= 0, meant, np.where(np.abs(u) <= tool_radius, arc, np.inf))
        best = np.minimum(best, np.where(reached, z, np.inf))
    return np.minimum(best, uncut)
