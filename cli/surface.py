"""tpkern surface: clouds of analytic surfaces."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from tpkern.io import write_cloud
from tpkern.surfaces.examples import make_surface, sample_cloud

from ._common import err_console, handle_errors


def surface(
    name: Annotated[str, typer.Argument(help="z0 (tilted plane), z1 (b cos cos), sphere, "
                                        "asphere, xypoly or zernike.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Cloud to write: .npy, .xyz, .csv, "
                                      ".txt or .zarr.")],
    param: Annotated[Optional[list[str]], typer.Option(
        "--param", "-p", help="Surface parameter KEY=VALUE, repeatable. z0: alpha (deg); z1: b "
        "(mm); sphere: radius (mm, >0 concave, <0 convex); asphere: radius, conic, a4...a12; "
        "xypoly: cIJ for the x^I y^J coefficient; zernike: zJ (mm) for term J, ordering "
        "(fringe or noll), norm_radius (mm) and a base conic radius, conic.")] = None,
    points: Annotated[Optional[float], typer.Option(
        help="Number of points in the aperture (cartesian: sets h = sqrt(pi R^2 / N)).")] = None,
    spacing: Annotated[Optional[float], typer.Option(help="Cartesian grid spacing, mm.")] = None,
    grid: Annotated[str, typer.Option(help="cartesian, halton or spiral.")] = "cartesian",
    aperture: Annotated[float, typer.Option(help="Radius of the sampled disc, mm. The seed's "
                                            "N points fill a disc of 12 mm.")] = 12.0,
    dr: Annotated[float, typer.Option(help="Spiral scan: radial pitch per turn, mm.")] = 0.0087,
    ds: Annotated[float, typer.Option(help="Spiral scan: arc spacing, mm.")] = 0.0087,
    as_tool_center: Annotated[Optional[float], typer.Option(
        help="Read the surface as the tool-center surface of a tool of this radius (mm) and "
             "write its exact inverse offset: the seed's Test B cloud.")] = None,
) -> None:
    """Sample an analytic surface into a cloud.

    Example: tpkern surface z1 -p b=3 --points 1e6 --as-tool-center 1.0 -o z1.npy
    """
    with handle_errors():
        params = {}
        for item in param or []:
            key, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"--param {item!r}: expected KEY=VALUE")
            params[key.strip().lower()] = value.strip()
        cloud = sample_cloud(make_surface(name, params), grid=grid, aperture=aperture,
                             n_points=points, spacing=spacing, dr=dr, ds=ds,
                             tool_center_radius=as_tool_center)
        write_cloud(cloud, out)
    err_console.print(f"wrote {len(cloud):,} points of {name} ({grid}) to {out}", highlight=False)
