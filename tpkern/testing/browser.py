"""A real browser reads a page: headless Chromium (Debian's ``chromium``) opens it from disk
with name resolution off, and says what its console said, what the page became once its
scripts ran, and what it looked like."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path
from typing import Optional

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr", "--v=0",
         "--host-resolver-rules=MAP * ~NOTFOUND", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-extensions", "--disable-default-apps"]
CONSOLE = re.compile(r":CONSOLE(?:\(\d+\))?[^\]]*\] (.*)")


def open_page(page: Path, screenshot: Optional[Path] = None,
              timeout: float = 120.0) -> tuple[list, str]:
    """(the console's messages, the DOM after the scripts ran) of ``page``; with
    ``screenshot``, a PNG of it as well (1200 x 2600)."""
    if CHROMIUM is None:
        raise FileNotFoundError("chromium is not installed (Debian's chromium)")
    url = Path(page).resolve().as_uri()
    done = subprocess.run([CHROMIUM, *FLAGS, "--dump-dom", url], capture_output=True,
                          text=True, timeout=timeout)
    messages = [m.group(1) for m in CONSOLE.finditer(done.stderr)]
    if screenshot is not None:
        subprocess.run([CHROMIUM, *FLAGS, f"--screenshot={screenshot}",
                        "--window-size=1200,2600", url], capture_output=True,
                       timeout=timeout, check=False)
    return messages, done.stdout


def outside_references(page: Path) -> list:
    """Every src or href of ``page`` that is neither a data: URI nor a file in its folder."""
    text = Path(page).read_text(encoding="utf-8")
    found = []
    for ref in re.findall(r"""(?:src|href)\s*=\s*['"]([^'"]*)['"]""", text):
        if ref.startswith(("data:", "#")):
            continue
        target = (Path(page).parent / ref).resolve()
        if "://" in ref or not target.is_relative_to(Path(page).parent.resolve()):
            found.append(ref)
    return found
