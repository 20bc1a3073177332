"""Build clouds of the analytic surfaces: what `tpkern surface` and `tpkern demo` make."""
from __future__ import annotations

import numpy as np

from .errors import ToolpathParameterError
from .paper.accuracy import inverse_offset
from .sampling import cartesian_disc, halton_disc, spiral_scan
from .surfaces import (
    SURFACES,
    CosineSurface,
    EvenAsphere,
    Sphere,
    Surface,
    TiltedPlane,
    XYPolynomial,
    ZernikeSurface,
)
from .types import Cloud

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
        terms = {}
        for key in list(params):
            if len(key) == 3 and key[0] == "c" and key[1:].isdigit():
                terms[(int(key[1]), int(key[2]))] = number(key, 0.0)
        surface = XYPolynomial(terms) if terms else XYPolynomial()
    elif name == "zernike":
        terms = {}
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
    points = surface.sample(xy)
    if tool_center_radius is not None:
        points = inverse_offset(surface, xy, tool_center_radius)
    kind = {"cartesian": "grid", "halton": "scattered", "spiral": "spiral"}[grid]
    if tool_center_radius is not None:
        kind, info = "scattered", None  # the inverse offset moves points off the lattice
    attrs = {"surface": surface.name, "grid": grid, "aperture_mm": aperture}
    if tool_center_radius is not None:
        attrs["tool_center_surface_with_radius_mm"] = tool_center_radius
    return Cloud(np.ascontiguousarray(points), kind=kind, grid=info, attrs=attrs)


def run_demo(directory, points: float = 2.5e5, b: float = 1.0, progress=None) -> dict:
    """The whole chain on the seed's z1 (b cos(pi x/8) cos(pi y/8)), exact inverse offset for
    a 1 mm nose so that the exact path is known (Z_center = z1): writes the cloud, the tool
    path, a map of its Z and of its error, and ``summary.json``; returns the summary."""
    import json
    from pathlib import Path

    from .io.files import write_cloud, write_toolpath
    from .paper.accuracy import path_errors, z1_cloud
    from .pipeline.memory import generate_toolpath
    from .plots import plot_toolpath_error, plot_toolpath_z
    from .surfaces import CosineSurface
    from .types import Cloud, Spiral, Tool

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    tool = Tool(radius=1.0)
    cloud = Cloud(z1_cloud(b, points, tool_radius=tool.radius),
                  attrs={"surface": f"z1 b={b} (seed Test B)", "disc_mm": 12.0})
    write_cloud(cloud, directory / "cloud.zarr")
    path = generate_toolpath(cloud, tool=tool, spiral=Spiral(r_out=10.0), progress=progress)
    write_toolpath(path, directory / "toolpath.csv")
    exact = CosineSurface(b).height(path.x, path.y)
    errors = path_errors(path.z, exact)
    plot_toolpath_z(path, directory / "toolpath_z.png", title=f"z1, b = {b} mm")
    plot_toolpath_error(path, exact, directory / "toolpath_error.png",
                        title=f"z1, b = {b} mm, {len(cloud):,} points, {path.stats.interp}")
    summary = {"cloud_points": len(cloud), "path_points": len(path), "errors_nm": errors,
               "stats": path.stats.as_dict(),
               "files": ["cloud.zarr", "toolpath.csv", "toolpath_z.png", "toolpath_error.png",
                         "summary.json"]}
    (directory / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
