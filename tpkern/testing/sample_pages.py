"""Every command that writes files, run through the command line on small sample parts, so
that each page it writes can be opened in a browser (tests/test_pages.py,
bench/page_screenshots.py). Returns the pages by command."""
from __future__ import annotations

from importlib.resources import files
from pathlib import Path

import numpy as np

# a small cosine part: quick to path, with Z moving in every direction
PATH_OPTIONS = ["--tool-radius", "0.5", "--feed", "0.02", "--r-out", "1.2",
                "--angle-step", "2", "-q"]


def run(*args) -> None:
    """``tpkern ARGS`` in this process; its pages show the command as typed."""
    import sys

    from typer.testing import CliRunner

    from tpkern_cli import app

    words = [str(a) for a in args]
    typed, sys.argv = sys.argv, ["tpkern", *words]
    try:
        result = CliRunner().invoke(app, words, catch_exceptions=False)
    finally:
        sys.argv = typed
    if result.exit_code != 0:
        raise RuntimeError(f"tpkern {' '.join(map(str, args))} failed:\n{result.output}")


def measured_parts(folder: Path) -> tuple[Path, list]:
    """A sphere's nominal height map with NaN dropouts in its measurements: two parts cut with
    a repeating astigmatism and power, each measured with its own noise."""
    from ..io.files import write_cloud
    from ..surfaces.analytic import Sphere
    from ..surfaces.sampling import cartesian_disc
    from ..types import Cloud

    xy, grid = cartesian_disc(3.0, spacing=0.05)
    nominal = Sphere(40.0).sample(xy)
    write_cloud(Cloud(nominal, kind="grid", grid=grid), folder / "nominal.zarr")
    u, v = xy[:, 0] / 3.0, xy[:, 1] / 3.0
    rng = np.random.default_rng(3)
    measured = []
    for i in range(2):
        part = nominal.copy()
        part[:, 2] += 1e-6 * (50.0 * (2 * (u * u + v * v) - 1) + 20.0 * (u * u - v * v)
                              + rng.normal(0.0, 1.5, len(part)))
        part[i::97, 2] = np.nan  # dropouts: masked on the maps
        np.save(folder / f"measured{i}.npy", part)
        measured.append(folder / f"measured{i}.npy")
    return folder / "nominal.zarr", measured


def write_sample_pages(folder: Path) -> dict:
    """Run demo, error, simulate, toolpath, export, correct, fts-table and a loop's next pass
    into ``folder``; returns {command: its report.html}."""
    from ..surfaces.analytic import CosineSurface
    from ..surfaces.sampling import cartesian_disc

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    nominal, measured = measured_parts(folder)
    xy, _ = cartesian_disc(2.0, spacing=0.02)
    np.save(folder / "cosine.npy", CosineSurface(0.05).sample(xy))
    profile = folder / "lathe.toml"
    profile.write_bytes(files("tpkern").joinpath("data/machine-example.toml").read_bytes())
    pages = {}
    run("demo", folder / "demo", "--points", "3e4")
    pages["demo"] = folder / "demo" / "report.html"
    run("error", measured[0], nominal, "-o", folder / "error" / "form_error.png")
    pages["error"] = folder / "error" / "report.html"
    run("toolpath", folder / "cosine.npy", "-o", folder / "path.zarr", *PATH_OPTIONS)
    pages["toolpath"] = folder / "path.zarr.report.html"
    (folder / "program").mkdir(exist_ok=True)
    run("toolpath", folder / "cosine.npy", "-o", folder / "program" / "part.pmc", "--dialect",
        "power-pmac-pvt", "--machine", profile, *PATH_OPTIONS)
    pages["toolpath --dialect"] = folder / "program" / "part.pmc.report.html"
    run("export", folder / "path.zarr", "--dialect", "gcode", "-o", folder / "part.nc",
        "--machine", profile, "-q")
    pages["export"] = folder / "part.nc.report.html"
    run("simulate", folder / "path.zarr", "--nominal", folder / "cosine.npy", "--spacing",
        "0.02", "-o", folder / "simulate" / "cut.png")
    pages["simulate"] = folder / "simulate" / "report.html"
    run("correct", nominal, *measured, "-o", folder / "pass2", "--tool-radius", "0.5",
        "--feed", "0.05", "--r-out", "2.8", "--angle-step", "3", "--dialect", "power-pmac")
    pages["correct"] = folder / "pass2" / "report.html"
    run("fts-table", folder / "cosine.npy", "-o", folder / "fts", "--tool-radius", "0.5",
        "--r-out", "1.2", "--feed", "0.02", "--angle-step", "2", "--n-theta", "64", "-q")
    pages["fts-table"] = folder / "fts" / "report.html"
    run("loop", "init", nominal, "-o", folder / "loop", "--tool-radius", "0.5", "--feed",
        "0.1", "--r-out", "2.8", "--angle-step", "5", "--dialect", "gcode")
    run("loop", "add", folder / "loop", *measured)
    run("loop", "next", folder / "loop")
    pages["loop next"] = folder / "loop" / "pass-01" / "report.html"
    pages["loop"] = folder / "loop" / "report.html"  # every pass in one page (loop next)
    return pages
