"""Every command's page (demo, error, toolpath, toolpath --dialect, export, simulate, correct,
fts-table, loop next), written for sample parts and photographed by headless Chromium with
name resolution off; each page's size, the console's messages (there should be none) and
the references that leave the page's folder (none).

    python bench/page_screenshots.py [OUT]   (default bench/out/pages)
"""
from __future__ import annotations

import sys
from pathlib import Path


def main(out: Path) -> None:
    from tpkern.testing import browser
    from tpkern.testing.sample_pages import write_sample_pages

    pages = write_sample_pages(out)
    for command, page in pages.items():
        shot = out / f"{command.replace(' ', '_')}.png"
        messages, _ = browser.open_page(page, screenshot=shot)
        print(f"tpkern {command:20s} {page.relative_to(out)}: {page.stat().st_size / 1e3:5.0f} "
              f"kB, console messages {len(messages)}, outside references "
              f"{len(browser.outside_references(page))}, screenshot {shot}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("bench/out/pages"))
