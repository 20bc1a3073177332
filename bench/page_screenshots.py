"""Every command's page (demo, error, toolpath, toolpath --dialect, export, simulate, correct,
fts-table, loop next, the loop's own page and a tiled run's), written for sample parts and
photographed by headless Chromium (1280 px wide) with name resolution off; each page's size,
the console's messages (there should be none), the references that leave the page's folder
(none) and, for every map, the pixels inside its aperture Chromium draws transparent (none).

    python bench/page_screenshots.py [OUT]   (default bench/out/pages)
"""
from __future__ import annotations

import sys
from pathlib import Path


def tiled_page(out: Path) -> Path:
    """A tiled run (z1 b = 1 on a 1201^2 map, NaN outside the disc, 4 x 4 tiles) and its
    page, drawn from the path as written."""
    import numpy as np

    from tpkern.io.chunked import write_height_map
    from tpkern.surfaces.analytic import CosineSurface
    from tpkern.testing.sample_pages import run
    from tpkern.types import GridInfo

    n, radius = 1201, 6.0
    h = 2 * radius / (n - 1)
    x = -radius + np.arange(n) * h

    def rows():
        for i in range(0, n, 100):
            yy = x[i:i + 100, None]
            z = CosineSurface(1.0).height(x[None, :], yy)
            z[np.hypot(x[None, :], yy) > radius] = np.nan
            yield z

    store = out / "tiled" / "map.zarr"
    store.parent.mkdir(parents=True, exist_ok=True)
    write_height_map(store, rows(), GridInfo((-radius, -radius), (h, h), (n, n)), chunk=300)
    program = out / "tiled" / "part.pmc"
    run("toolpath", store, "-o", program, "--tiled", "--tile-chunks", "1", "--dialect",
        "power-pmac", "--tool-radius", "1", "--feed", "0.02", "--r-out", "5.5")
    return program.with_name(program.name + ".report.html")


def main(out: Path) -> None:
    from tpkern.testing import browser
    from tpkern.testing.sample_pages import write_sample_pages

    pages = write_sample_pages(out)
    pages["toolpath --tiled"] = tiled_page(out)
    for command, page in pages.items():
        shot = out / f"{command.replace(' ', '_')}.png"
        messages, _ = browser.open_page(page, screenshot=shot)
        print(f"tpkern {command:20s} {page.relative_to(out)}: {page.stat().st_size / 1e3:5.0f} "
              f"kB, console messages {len(messages)}, outside references "
              f"{len(browser.outside_references(page))}, map pixels showing the background "
              f"{browser.map_holes(page, margin=1)}, screenshot {shot}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("bench/out/pages"))
