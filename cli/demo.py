"""tpkern demo: the whole chain on a built-in surface, with pictures."""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from tpkern import runtime
from tpkern.accuracy import path_errors, z1_cloud
from tpkern.io import write_cloud, write_toolpath
from tpkern.plots import plot_toolpath_error, plot_toolpath_z
from tpkern.surfaces import CosineSurface
from tpkern.toolpath import generate_toolpath
from tpkern.types import Cloud, Spiral, Tool

from ._common import err_console, handle_errors, progress_bar


def demo(
    directory: Annotated[Path, typer.Argument(help="Folder for the outputs.")] = Path("tpkern-demo"),
    points: Annotated[float, typer.Option(help="Cloud size in the 12 mm disc.")] = 2.5e5,
    b: Annotated[float, typer.Option(help="Amplitude of z1 = b cos(pi x/8) cos(pi y/8), mm.")] = 1.0,
    arch: Annotated[Optional[str], typer.Option(
        help="Kernel backend: cpu, cuda or auto (default: env TPKERN_ARCH, else cpu).")] = None,
) -> None:
    """Run the whole chain on a built-in freeform and write the cloud, path and plots.

    The outputs: the cloud, the tool path, and two PNG plots (tool-path Z over XY; error
    against the exact path).

    z1 is the seed's tool-center surface; the cloud to cut is its exact inverse offset for a
    1 mm nose, so the exact path is known: Z_center = z1(x, y).
    """
    with handle_errors():
        started = time.perf_counter()
        runtime.init(arch)
        directory.mkdir(parents=True, exist_ok=True)
        tool = Tool(radius=1.0)
        cloud = Cloud(z1_cloud(b, points, tool_radius=tool.radius),
                      attrs={"surface": f"z1 b={b} (seed Test B)", "disc_mm": 12.0})
        write_cloud(cloud, directory / "cloud.zarr")
        with progress_bar() as progress:
            path = generate_toolpath(cloud, tool=tool, spiral=Spiral(r_out=10.0),
                                     progress=progress)
        write_toolpath(path, directory / "toolpath.csv")
        exact = CosineSurface(b).height(path.x, path.y)
        errors = path_errors(path.z, exact)
        plot_toolpath_z(path, directory / "toolpath_z.png", title=f"z1, b = {b} mm")
        plot_toolpath_error(path, exact, directory / "toolpath_error.png",
                            title=f"z1, b = {b} mm, {len(cloud):,} points, "
                                  f"{path.stats['interp']}")
        (directory / "summary.json").write_text(json.dumps(
            {"errors_nm": errors, "stats": path.stats}, indent=2))
    err_console.print(
        f"cloud {len(cloud):,} points -> tool path {len(path):,} points in "
        f"{time.perf_counter() - started:.1f} s\n"
        f"error against the exact path: e_max {errors['e_max']:.3f} nm, "
        f"e_mean {errors['e_mean']:.3f} nm, sigma {errors['sigma']:.3f} nm\n"
        f"wrote {directory}/: cloud.zarr, toolpath.csv, toolpath_z.png, toolpath_error.png, "
        f"summary.json", highlight=False)
