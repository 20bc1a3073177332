"""tpkern demo: the whole chain on a built-in surface, with pictures."""
from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from tpkern.pages.paths import write_demo_page
from tpkern.paper.demo import run_demo

from ._common import handle_errors, progress_bar, start_backend
from .options import ArchOpt
from .summary import say


def demo(
    directory: Annotated[Path, typer.Argument(
        help="Folder for the outputs.")] = Path("tpkern-demo"),
    points: Annotated[float, typer.Option(help="Cloud size in the 12 mm disc.")] = 2.5e5,
    b: Annotated[float, typer.Option(
        help="Amplitude of z1 = b cos(pi x/8) cos(pi y/8), mm.")] = 1.0,
    arch: ArchOpt = None,
) -> None:
    """Run the whole chain on a built-in freeform and write the cloud, path and plots.

    The outputs: the cloud, the tool path, two PNG plots (tool-path Z over XY; error against
    the exact path) and report.html (open it in a browser: the maps with their profiles,
    the path over XY, what each controller's motion would add between the points).

    z1 is the seed's tool-center surface; the cloud to cut is its exact inverse offset for a
    1 mm nose, so the exact path is known: Z_center = z1(x, y).
    """
    with handle_errors():
        started = time.perf_counter()
        start_backend(arch)
        with progress_bar() as progress:
            summary = run_demo(directory, points, b, progress, page=write_demo_page)
    errors = summary["errors_nm"]
    say(f"cloud {summary['cloud_points']:,} points -> tool path {summary['path_points']:,} "
        f"points in {time.perf_counter() - started:.1f} s\n"
        f"error against the exact path: e_max {errors['e_max']:.3f} nm, "
        f"e_mean {errors['e_mean']:.3f} nm, sigma {errors['sigma']:.3f} nm\n"
        f"wrote {directory}/: " + ", ".join(summary["files"]))
