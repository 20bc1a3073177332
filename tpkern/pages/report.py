"""``report.html`` beside a run's outputs: one self-contained page (no network: every style,
script and picture inside it, and a Content-Security-Policy that forbids anything else).

A map is shown as an interferometer shows it: false colour in nm with its colour bar, PV, RMS
and PVr (the robust PV: the PV of the map's 37-term Fringe Zernike fit plus 3 times the RMS
of what the fit leaves, after Evans), the aperture and the masked area, and a profile
through any diameter, chosen on the page (a little script reads the map's own values). Maps
are matplotlib SVG inlined (the picture is the same as the PNGs beside it; its raster is a
data URI inside the SVG), the profile a polyline the script draws: no plotting library to ship.
"""
from __future__ import annotations

import html
import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..correction.figures import robust_pv_nm
from ..io.atomic import atomic_path
from ..io.digest import sha256
from .program import ZOOM_SCRIPT, svg_text

POLICY = ("default-src 'none'; img-src data:; style-src 'unsafe-inline'; "
          "script-src 'unsafe-inline'")
GRID = 160  # the map's raster for the page and its profile, a side
MASKED_RGBA = (0.78, 0.78, 0.78, 1.0)  # an unmeasured cell inside the aperture: grey


@dataclass
class MapPanel:
    """A height or error map (mm at ``xy``) over a disc of ``radius`` mm."""

    title: str
    xy: np.ndarray
    values: np.ndarray
    radius: float
    scale: float = 1e6   # the values' unit per mm: nm by default
    unit: str = "nm"
    # the figures (PV, RMS, PVr) leave out this radius about the axis, as the command's own
    # (tpkern.correction.form_error.AXIS_EXCLUSION_MM for a form error): one number, one name
    axis_excluded_mm: float = 0.0
    profile: bool = True  # the slider's profile through any diameter (its values inlined)


@dataclass
class Page:
    title: str
    command: list = field(default_factory=lambda: list(sys.argv))
    inputs: list = field(default_factory=list)        # files read: their SHA-256 shown
    outputs: list = field(default_factory=list)       # files written, linked
    maps: list = field(default_factory=list)
    tables: list = field(default_factory=list)        # (title, header, rows)
    facts: dict = field(default_factory=dict)
    figures: list = field(default_factory=list)       # (title, caption, inline SVG)


def raster(panel: MapPanel) -> tuple[np.ndarray, float]:
    """The map on a GRID x GRID raster over [-R, R]^2 (nm; NaN outside the data) and its
    step (mm): each pixel the mean of the values in it where they are dense (a few per pixel:
    a measured or nominal map, a spiral's points; in one pass), else the linear interpolant
    of the values (scipy's griddata, whose triangulation took 7 s of 196,000 points)."""
    step = 2.0 * panel.radius / (GRID - 1)
    ticks = -panel.radius + step * np.arange(GRID)
    gx, gy = np.meshgrid(ticks, ticks)
    ok = np.isfinite(panel.values)
    if ok.sum() >= 4 * GRID * GRID:
        column = np.rint((panel.xy[ok, 0] + panel.radius) / step).astype(np.int64)
        row = np.rint((panel.xy[ok, 1] + panel.radius) / step).astype(np.int64)
        inside = (column >= 0) & (column < GRID) & (row >= 0) & (row < GRID)
        pixel = row[inside] * GRID + column[inside]
        count = np.bincount(pixel, minlength=GRID * GRID)
        total = np.bincount(pixel, panel.values[ok][inside] * panel.scale,
                            minlength=GRID * GRID)
        with np.errstate(invalid="ignore", divide="ignore"):
            z = np.where(count > 0, total / np.maximum(count, 1), np.nan).reshape(GRID, GRID)
    else:
        from scipy.interpolate import griddata

        z = griddata(panel.xy[ok], panel.values[ok] * panel.scale, (gx, gy), method="linear")
    z = _filled(z, gx, gy, panel, ok, max(step, 1.5 * _spacing(panel.xy[ok])))
    z[np.hypot(gx, gy) > panel.radius] = np.nan
    return z, step


def _spacing(xy: np.ndarray, sample: int = 20_000) -> float:
    """The data's typical nearest-neighbour distance (mm), from an even sample of points."""
    from scipy.spatial import cKDTree

    if xy.shape[0] < 2:
        return 0.0
    some = xy[::max(1, xy.shape[0] // sample)]
    distance, _ = cKDTree(xy).query(some, k=2)
    return float(np.median(distance[:, 1]))


def _filled(z: np.ndarray, gx, gy, panel: MapPanel, ok: np.ndarray, reach: float) -> np.ndarray:
    """Empty pixels inside the aperture given the value of the nearest sample within
    ``reach`` (a pixel, or 1.5 data spacings where the data are coarser) of their centre:
    where the data are sparser than the raster (a spiral's arc step near the rim is coarser
    than a pixel) a bin holds no point, and a lattice's stepped rim leaves its hull short of
    the disc; either would show as a dropout. A true dropout, wider than that, stays empty
    (drawn grey: masked)."""
    from scipy.spatial import cKDTree

    empty = np.isnan(z) & (np.hypot(gx, gy) <= panel.radius)
    if not empty.any():
        return z
    distance, nearest = cKDTree(panel.xy[ok]).query(
        np.column_stack([gx[empty], gy[empty]]), distance_upper_bound=reach)
    found = np.isfinite(distance)
    z = z.copy()
    rows, cols = np.nonzero(empty)
    z[rows[found], cols[found]] = panel.values[ok][nearest[found]] * panel.scale
    return z


PROFILE_LEVELS = 5_000  # the profile's values: this many steps over the map's range


def _quantised(z: np.ndarray) -> dict:
    """The raster for the profile script as whole numbers of a quantum (1 / PROFILE_LEVELS
    of the map's range, or 1e-4 of its unit for a flat one): z = offset + quantum k, null
    where masked. A third of the text the values as decimals took (a page's maps were most
    of its MB)."""
    finite = z[np.isfinite(z)]
    offset = float(finite.min()) if finite.size else 0.0
    quantum = float(np.ptp(finite)) / PROFILE_LEVELS if finite.size else 1.0
    quantum = quantum if quantum > 0 else 1e-4
    steps = [None if not np.isfinite(v) else int(round((v - offset) / quantum))
             for v in z.ravel()]
    return {"offset": offset, "quantum": quantum, "z": steps}


def map_svg(panel: MapPanel, z: np.ndarray) -> str:
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    from ..plots import _pyplot

    fig, ax = _pyplot().subplots(figsize=(5.2, 4.4))
    r = panel.radius
    cmap = colormaps["jet"]
    finite = z[np.isfinite(z)]
    norm = Normalize(*(float(finite.min()), float(finite.max())) if finite.size else (0, 1))
    # one RGBA raster: masked (unmeasured) cells inside the aperture grey, never the page's
    # background; outside the aperture transparent
    ticks = np.linspace(-r, r, z.shape[0])
    gx, gy = np.meshgrid(ticks, ticks)
    rgba = cmap(norm(np.nan_to_num(z, nan=0.0)))
    rgba[np.isnan(z)] = MASKED_RGBA
    rgba[np.hypot(gx, gy) > r] = (0.0, 0.0, 0.0, 0.0)
    half = r / (z.shape[0] - 1)  # the raster's cells centred on its ticks, -r ... r
    # "none": the SVG carries the raster at its own GRID x GRID cells (a quarter of the bytes
    # of one resampled to the figure's dots) and the browser scales it
    ax.imshow(rgba, origin="lower", extent=(-r - half, r + half, -r - half, r + half),
              interpolation="none")
    image = ScalarMappable(norm=norm, cmap=cmap)
    ax.set_xlabel("x mm")
    ax.set_ylabel("y mm")
    ax.set_title(panel.title, fontsize=10)
    fig.colorbar(image, ax=ax, label=panel.unit)
    return svg_text(fig)


def _figures(panel: MapPanel) -> dict:
    rho = np.hypot(*panel.xy.T)
    ok = np.isfinite(panel.values) & (rho <= panel.radius) & (rho >= panel.axis_excluded_mm)
    v = panel.values[ok] * panel.scale
    u = panel.unit
    where = (f" (outside {panel.axis_excluded_mm:g} mm of the axis)"
             if panel.axis_excluded_mm else "")
    if u not in ("nm", "um"):  # a speed or a share of a limit: its range, not a form's PV
        return {f"largest {u}": float(v.max()) if v.size else 0.0,
                f"least {u}": float(v.min()) if v.size else 0.0,
                "aperture radius mm": panel.radius,
                "points": int(ok.sum())}
    figures = {f"PV {u}{where}": float(np.ptp(v)),
               f"RMS {u}{where}": float(np.sqrt(np.mean((v - v.mean()) ** 2)))}
    if panel.unit == "nm":  # an error map: its robust PV too
        outside = np.where(rho >= panel.axis_excluded_mm, panel.values, np.nan)
        figures[f"PVr nm{where}"] = robust_pv_nm(panel.xy, outside, panel.radius)
    return {**figures,
            "aperture radius mm": panel.radius,
            "points": int(ok.sum()), "masked points": int((~np.isfinite(panel.values)).sum())}


PROFILE_SCRIPT = """
function drawProfile(id) {
  const map = JSON.parse(document.getElementById(id + '-data').textContent);
  const angle = Number(document.getElementById(id + '-angle').value) * Math.PI / 180;
  const svg = document.getElementById(id + '-profile');
  const n = map.n, r = map.radius, step = map.step, samples = 2 * n;
  const xs = [], zs = [];
  for (let k = 0; k < samples; k++) {
    const t = -r + 2 * r * k / (samples - 1);
    const x = t * Math.cos(angle), y = t * Math.sin(angle);
    const i = (y + r) / step, j = (x + r) / step;
    const i0 = Math.floor(i), j0 = Math.floor(j);
    if (i0 < 0 || j0 < 0 || i0 >= n - 1 || j0 >= n - 1) continue;
    const a = map.z[i0 * n + j0], b = map.z[i0 * n + j0 + 1];
    const c = map.z[(i0 + 1) * n + j0], d = map.z[(i0 + 1) * n + j0 + 1];
    if (a === null || b === null || c === null || d === null) continue;
    const u = j - j0, v = i - i0;
    const level = (1 - v) * ((1 - u) * a + u * b) + v * ((1 - u) * c + u * d);
    xs.push(t); zs.push(map.offset + map.quantum * level);
  }
  const lo = Math.min(...zs), hi = Math.max(...zs), span = Math.max(hi - lo, 1e-9);
  const points = xs.map((t, k) =>
    (20 + 560 * (t + r) / (2 * r)).toFixed(1) + ',' + (190 - 170 * (zs[k] - lo) / span).toFixed(1));
  svg.querySelector('polyline').setAttribute('points', points.join(' '));
  svg.querySelector('text.range').textContent =
    'angle ' + (angle * 180 / Math.PI).toFixed(0) + ' deg: ' + lo.toFixed(2) + ' ... ' +
    hi.toFixed(2) + ' ' + map.unit;
}
document.querySelectorAll('input.angle').forEach(function (input) {
  const id = input.id.slice(0, -6);
  input.addEventListener('input', function () { drawProfile(id); });
  drawProfile(id);
});
"""


def render(page: Page, folder: Path) -> str:
    from .. import __version__

    parts = [f"<!doctype html><html><head><meta charset=utf-8>"
             f"<meta http-equiv='Content-Security-Policy' content=\"{POLICY}\">"
             f"<title>{html.escape(page.title)}</title><style>body{{font-family:sans-serif;"
             f"max-width:1150px;margin:1em auto}}table{{border-collapse:collapse;margin:.5em 0}}"
             f"td,th{{border:1px solid #aaa;padding:2px 8px;text-align:right}}"
             f"th{{background:#eee}}.map{{display:flex;gap:1em;align-items:flex-start}}"
             f"</style></head><body><h1>{html.escape(page.title)}</h1>"]
    if page.facts:
        parts.append(_table("Summary", ["", ""], [[k, v] for k, v in page.facts.items()]))
    for number, panel in enumerate(page.maps):
        z, step = raster(panel)
        ident = f"map{number}"
        data = {"n": GRID, "radius": panel.radius, "step": step, "unit": panel.unit,
                **_quantised(z)}
        figures = _figures(panel)
        table = _table('', ['', ''], [[k, v] for k, v in figures.items()])
        if not panel.profile:  # a speed map: the picture and its figures
            parts.append(f"<h2>{html.escape(panel.title)}</h2><div class=map>"
                         f"{map_svg(panel, z)}<div>{table}</div></div>")
            continue
        parts.append(f"<h2>{html.escape(panel.title)}</h2><div class=map>{map_svg(panel, z)}"
                     f"<div>{table}"
                     f"<p>profile through the diameter at <input class=angle id={ident}-angle "
                     f"type=range min=0 max=179 value=0> degrees</p>"
                     f"<svg id={ident}-profile width=600 height=210 "
                     f"style='border:1px solid #ccc'><polyline fill=none stroke='#2255aa' "
                     f"stroke-width=1.5 points=''/><text class=range x=20 y=14 "
                     f"font-size=12></text></svg></div></div>"
                     f"<script type='application/json' id={ident}-data>{json.dumps(data)}"
                     f"</script>")
    for title, caption, svg in page.figures:
        parts.append(f"<h2>{html.escape(title)}</h2><p>{html.escape(caption)}</p>{svg}")
    for title, header, rows in page.tables:
        parts.append(_table(title, header, rows))
    inputs = [[_relative(p, folder), sha256(p)] for p in page.inputs if Path(p).exists()]
    links = "".join(f"<li><a href='{html.escape(_relative(p, folder))}'>"
                    f"{html.escape(_relative(p, folder))}</a></li>" for p in page.outputs)
    parts.append(f"<h2>Run</h2><p><code>{html.escape(' '.join(map(str, page.command)))}"
                 f"</code></p><p>tpkern {__version__}</p>"
                 + _table("Inputs", ["file", "SHA-256"], inputs)
                 + f"<h3>Written</h3><ul>{links}</ul>")
    parts.append(f"<script>{PROFILE_SCRIPT}{ZOOM_SCRIPT}</script></body></html>")
    return "".join(parts)


def write_report(page: Page, out: Path) -> Path:
    """The page, written under a temporary name and renamed."""
    out = Path(out)
    text = render(page, out.parent)
    with atomic_path(out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return out


def one_line(value) -> object:
    """A report's value for a facts table: a dict as 'key value, ...', others as they are."""
    if not isinstance(value, dict):
        return value
    def word(key) -> str:  # a JSON key in words: "radius_mm" -> "radius mm"
        return str(key).replace("_", " ")

    return ", ".join(f"{word(a)} {b:.4g}" if isinstance(b, float) else f"{word(a)} {b}"
                     for a, b in value.items())


def _table(title: str, header: list, rows: list) -> str:
    def cell(v):
        if isinstance(v, float):
            return f"{v:.4g}"
        return html.escape(str(v))
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in row) + "</tr>"
                   for row in rows)
    caption = f"<h3>{html.escape(title)}</h3>" if title else ""
    return f"{caption}<table><tr>{head}</tr>{body}</table>"


def _relative(path, folder: Path) -> str:
    """``path`` as seen from the page's folder: the page and its files can move together (and a
    loop's pass recomputed elsewhere writes the same page)."""
    return Path(os.path.relpath(Path(path).resolve(), Path(folder).resolve())).as_posix()
