"""Build clouds of the analytic surfaces: what `tpkern surface` and `tpkern demo` make."""
from __future__ import annotations

import numpy as np

from ..errors import ToolpathParameterError
from ..types import Cloud, CloudKind
from .analytic import (
    SURFACES,
    CosineSurface,
    EvenAsphere,
    Sphere,
    Surface,
    TiltedPlane,
    XYPolynomial,
    ZernikeSurface,
    inverse_offset,
)
from .sampling import cartesian_disc, halton_disc, spiral_scan

GRIDS = ("cartesian", "halton", "spiral")


def make_surface(name: str, params: dict[str, str]) -> Surface:
    """An analytic surface by name with parameters given as strings (from the command line).

    z0: alpha (deg). z1: b (mm). sphere: radius (mm, > 0 concave). asphere: radius, conic,
    a4, a6, a8, a10, a12. xypoly: terms "c20=1e-3,c02=-1e-3,c21=..." as keys cIJ. zernike:
    zJ (mm, term J), ordering (fringe or noll), norm_radius (mm), and a base conic: radius,
    conic.
    """
    def number(key, default):
        try:
            return float(params.pop(key, default))
        except ValueError:
            raise ToolpathParameterError(f"surface parameter {key!r} must be a number") from None

    params = dict(params)
    surface: Surface
    if name == "z0":
        surface = TiltedPlane(number("alpha", 5.0))
    elif name == "z1":
        surface = CosineSurface(number("b", 3.0))
    elif name == "sphere":
        surface = Sphere(number("radius", 50.0))
    elif name == "asphere":
        coeffs = tuple(number(f"a{i}", 0.0) for i in (4, 6, 8, 10, 12))
        while coeffs and coeffs[-1] == 0.0:
            coeffs = coeffs[:-1]
        surface = EvenAsphere(number("radius", 50.0), number("conic", 0.0), coeffs)
    elif name == "xypoly":
        powers: dict[tuple[int, int], float] = {}
        for key in list(params):
            if len(key) == 3 and key[0] == "c" and key[1:].isdigit():
                powers[(int(key[1]), int(key[2]))] = number(key, 0.0)
        surface = XYPolynomial(powers) if powers else XYPolynomial()
    elif name == "zernike":
        terms: dict[int, float] = {}
        for key in list(params):
            if key[0] == "z" and key[1:].isdigit():
                terms[int(key[1:])] = number(key, 0.0)
        base = params.pop("radius", None)
        ordering = params.pop("ordering", "fringe").lower()
        try:
            surface = ZernikeSurface(terms, number("norm_radius", 10.0), ordering,
                                     None if base is None else float(base),
                                     number("conic", 0.0))
        except ValueError as exc:
            raise ToolpathParameterError(f"zernike surface: {exc}") from None
    else:
        raise ToolpathParameterError(f"unknown surface {name!r}; choose one of "
                                     f"{', '.join(SURFACES)}")
    if params:
        raise ToolpathParameterError(f"surface {name} has no parameter(s) {', '.join(params)}")
    return surface


SAMPLE_BYTES_PER_POINT = 120.0  # xy, the points and the temporaries of a surface's heights


def estimated_points(grid: str, aperture: float, n_points, spacing, dr: float,
                     ds: float) -> float:
    """How many points a sampling will hold, before any is made."""
    import math

    if grid == "cartesian" and spacing:
        return math.pi * aperture ** 2 / spacing ** 2
    if grid == "spiral":
        return math.pi * aperture ** 2 / (dr * ds)
    return float(n_points or 2.5e5)


def available_bytes() -> float:
    """Memory this process may still take: MemAvailable (Linux), else the physical size."""
    import os

    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return float("inf")


def check_memory(points: float, bytes_per_point: float) -> None:
    """Refuse, in one line, a sampling that cannot fit in memory (before allocating it)."""
    need, have = points * bytes_per_point, available_bytes()
    if need > have:
        raise ToolpathParameterError(
            f"{points:.3g} points need about {need / 2 ** 30:.1f} GiB in memory and "
            f"{have / 2 ** 30:.1f} GiB are available: ask for at most "
            f"{have / bytes_per_point:.2g} points, or sample tiles of the surface and "
            "ingest them as a chunked store")


def sample_cloud(surface: Surface, grid: str = "cartesian", aperture: float = 12.0,
                 n_points: float | None = None, spacing: float | None = None,
                 dr: float = 0.0087, ds: float = 0.0087,
                 tool_center_radius: float | None = None) -> Cloud:
    """Sample ``surface`` in a disc of radius ``aperture`` (mm).

    ``tool_center_radius`` set: the surface is read as the tool-center surface (the seed's
    Test B) and the cloud is its exact inverse offset w = v - r_T n_tilde(v), rake angle 0.
    """
    if grid not in GRIDS:
        raise ToolpathParameterError(f"unknown grid {grid!r}; choose one of {', '.join(GRIDS)}")
    check_memory(estimated_points(grid, aperture, n_points, spacing, dr, ds),
                 SAMPLE_BYTES_PER_POINT * (2 if tool_center_radius is not None else 1))
    info = None
    if grid == "cartesian":
        xy, info = cartesian_disc(aperture, spacing=spacing, n_points=None if spacing else
                                  (n_points or 2.5e5))
    elif grid == "halton":
        xy = halton_disc(aperture, int(n_points or 2.5e5))
    else:
        xy = spiral_scan(aperture, dr=dr, ds=ds)
    try:
        points = surface.sample(xy)
    except ValueError as exc:  # the surface has no height there (a sphere smaller than it)
        raise ToolpathParameterError(f"{surface.name} over an aperture of {aperture} mm: "
                                     f"{exc}") from None
    if tool_center_radius is not None:
        points = inverse_offset(surface, xy, tool_center_radius)
    kinds: dict[str, CloudKind] = {"cartesian": "grid", "halton": "scattered",
                                   "spiral": "spiral"}
    kind = kinds[grid]
    if tool_center_radius is not None:
        kind, info = "scattered", None  # the inverse offset moves points off the lattice
    attrs = {"surface": surface.name, "grid": grid, "aperture_mm": aperture}
    if tool_center_radius is not None:
        attrs["tool_center_surface_with_radius_mm"] = tool_center_radius
    return Cloud(np.ascontiguousarray(points), kind=kind, grid=info, attrs=attrs)
