"""The pages of `tpkern error`, `tpkern simulate` and `tpkern toolpath`, written for a sample
part and photographed by headless Chromium with name resolution off; each page's size and the
console's messages (there should be none).

    python bench/page_screenshots.py [OUT]   (default bench/out/pages)
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def main(out: Path) -> None:
    from typer.testing import CliRunner

    from tpkern.io.files import write_cloud
    from tpkern.surfaces.analytic import CosineSurface, Sphere
    from tpkern.surfaces.sampling import cartesian_disc
    from tpkern.testing import browser
    from tpkern.types import Cloud
    from tpkern_cli import app

    out.mkdir(parents=True, exist_ok=True)
    runner = CliRunner()
    xy, grid = cartesian_disc(3.0, spacing=0.05)
    nominal = Sphere(40.0).sample(xy)
    measured = nominal.copy()
    u, v = xy[:, 0] / 3.0, xy[:, 1] / 3.0
    measured[:, 2] += 1e-6 * (50.0 * (2 * (u * u + v * v) - 1) + 20.0 * (u * u - v * v))
    write_cloud(Cloud(nominal, kind="grid", grid=grid), out / "nominal.zarr")
    np.save(out / "measured.npy", measured)
    runner.invoke(app, ["error", str(out / "measured.npy"), str(out / "nominal.zarr"), "-o",
                        str(out / "error" / "form_error.png")], catch_exceptions=False)
    xy, _ = cartesian_disc(2.0, spacing=0.02)
    np.save(out / "z1.npy", CosineSurface(0.05).sample(xy))
    runner.invoke(app, ["toolpath", str(out / "z1.npy"), "-o", str(out / "path.csv"),
                        "--tool-radius", "0.5", "--feed", "0.02", "--r-out", "1.2",
                        "--angle-step", "2", "-q"], catch_exceptions=False)
    (out / "toolpath").mkdir(exist_ok=True)
    runner.invoke(app, ["toolpath", str(out / "z1.npy"), "-o",
                        str(out / "toolpath" / "part.pmc"),
                        "--dialect", "power-pmac", "--tool-radius", "0.5", "--feed", "0.02",
                        "--r-out", "1.2", "--angle-step", "2", "-q"], catch_exceptions=False)
    runner.invoke(app, ["simulate", str(out / "path.csv"), "--nominal", str(out / "z1.npy"),
                        "--spacing", "0.02", "-o", str(out / "simulate" / "cut.png")],
                  catch_exceptions=False)
    for name, page in (("error", out / "error" / "report.html"),
                       ("simulate", out / "simulate" / "report.html"),
                       ("toolpath", out / "toolpath" / "part.pmc.report.html")):
        messages, _ = browser.open_page(page, screenshot=out / f"{name}.png")
        print(f"{page}: {page.stat().st_size / 1e3:.0f} kB, console messages: {len(messages)}, "
              f"outside references: {len(browser.outside_references(page))}, screenshot "
              f"{out / f'{name}.png'}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("bench/out/pages"))
