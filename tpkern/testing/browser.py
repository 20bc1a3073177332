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
    ``screenshot``, a PNG of it as well (1280 x 2600: a laptop's width)."""
    if CHROMIUM is None:
        raise FileNotFoundError("chromium is not installed (Debian's chromium)")
    url = Path(page).resolve().as_uri()
    done = subprocess.run([CHROMIUM, *FLAGS, "--dump-dom", url], capture_output=True,
                          text=True, timeout=timeout)
    messages = [m.group(1) for m in CONSOLE.finditer(done.stderr)]
    if screenshot is not None:
        subprocess.run([CHROMIUM, *FLAGS, f"--screenshot={screenshot}",
                        "--window-size=1280,2600", url], capture_output=True,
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



HOLES_SCRIPT = """
const srcs = JSON.parse(document.getElementById('maps').textContent);
const results = [];
let left = srcs.length;
if (!left) document.getElementById('out').textContent = 'holes';
srcs.forEach(function (src, k) {
  const im = new Image();
  im.onload = function () {
    const c = document.createElement('canvas');
    c.width = im.width; c.height = im.height;
    const g = c.getContext('2d');
    g.drawImage(im, 0, 0);
    const d = g.getImageData(0, 0, im.width, im.height).data;
    const r = Math.min(im.width, im.height) / 2 - MARGIN;
    let holes = im.width === im.height ? 0 : -1;  // a colour bar's strip is not a map
    for (let y = 0; y < im.height; y++) for (let x = 0; x < im.width; x++) {
      const inside = Math.hypot(x + 0.5 - im.width / 2, y + 0.5 - im.height / 2) <= r;
      if (holes >= 0 && inside && d[4 * (y * im.width + x) + 3] === 0) holes++;
    }
    results[k] = holes;
    if (--left === 0) document.getElementById('out').textContent = 'holes ' + results.join(' ');
  };
  im.src = src;
});
"""


def map_holes(page: Path, margin: int = 2, timeout: float = 120.0) -> list:
    """For every raster map on ``page`` (matplotlib's ``<image>`` inside its SVG), how many
    of its pixels inside the aperture's disc (less ``margin`` pixels at the rim) Chromium
    draws transparent, i.e. where the page's background shows through: each map drawn on a
    canvas in headless Chromium and its pixels read there."""
    import json
    import tempfile

    if CHROMIUM is None:
        raise FileNotFoundError("chromium is not installed (Debian's chromium)")
    text = Path(page).read_text(encoding="utf-8")
    sources = re.findall(r'<image[^>]*?href="(data:image/png;base64,[^"]+)"', text)
    harness = ("<html><body><pre id='out'>pending</pre><script type='application/json' "
               f"id='maps'>{json.dumps(sources)}</script><script>"
               f"{HOLES_SCRIPT.replace('MARGIN', str(int(margin)))}</script></body></html>")
    with tempfile.TemporaryDirectory(prefix="tpkern-holes-") as folder:
        path = Path(folder) / "holes.html"
        path.write_text(harness, encoding="utf-8")
        done = subprocess.run([CHROMIUM, *FLAGS, "--virtual-time-budget=20000", "--dump-dom",
                               path.as_uri()], capture_output=True, text=True, timeout=timeout)
    found = re.search(r"<pre id=\"out\">holes([ 0-9-]*)</pre>", done.stdout)
    if found is None:
        raise RuntimeError(f"{page}: Chromium did not read the maps' pixels")
    return [int(v) for v in found.group(1).split() if int(v) >= 0]
