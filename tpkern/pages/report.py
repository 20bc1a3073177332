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
import io
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from ..io.atomic import atomic_path
from ..io.digest import sha256

POLICY = ("default-src 'none'; img-src data:; style-src 'unsafe-inline'; "
          "script-src 'unsafe-inline'")
GRID = 160  # the map's raster for the page and its profile, a side


@dataclass
class MapPanel:
    """A height or error map (mm at ``xy``) over a disc of ``radius`` mm."""

    title: str
    xy: np.ndarray
    values: np.ndarray
    radius: float
    scale: float = 1e6   # the values' unit per mm: nm by default
    unit: str = "nm"


@dataclass
class Page:
    title: str
    command: list = field(default_factory=lambda: list(sys.argv))
    inputs: list = field(default_factory=list)        # files read: their SHA-256 shown
    outputs: list = field(default_factory=list)       # files written, linked
    maps: list = field(default_factory=list)
    tables: list = field(default_factory=list)        # (title, header, rows)
    facts: dict = field(default_factory=dict)


def robust_pv_nm(xy: np.ndarray, values: np.ndarray, radius: float) -> float:
    """PVr: PV of the 37-term Fringe Zernike fit + 3 x RMS of the fit's residual (nm)."""
    from ..correction.figures import fringe_basis

    ok = np.isfinite(values) & (np.hypot(xy[:, 0], xy[:, 1]) <= radius)
    basis = fringe_basis(xy[ok, 0] / radius, xy[ok, 1] / radius, 37)
    z = values[ok] * 1e6
    coef = np.linalg.lstsq(basis, z, rcond=None)[0]
    fit = basis @ coef
    return float(np.ptp(fit) + 3.0 * np.sqrt(np.mean((z - fit) ** 2)))


def raster(panel: MapPanel) -> tuple[np.ndarray, float]:
    """The map on a GRID x GRID raster over [-R, R]^2 (nm; NaN outside the data) and its
    step (mm)."""
    from scipy.interpolate import griddata

    step = 2.0 * panel.radius / (GRID - 1)
    ticks = -panel.radius + step * np.arange(GRID)
    gx, gy = np.meshgrid(ticks, ticks)
    ok = np.isfinite(panel.values)
    z = griddata(panel.xy[ok], panel.values[ok] * panel.scale, (gx, gy), method="linear")
    z[np.hypot(gx, gy) > panel.radius] = np.nan
    return z, step


def map_svg(panel: MapPanel, z: np.ndarray) -> str:
    from ..plots import _pyplot

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 4.4))
    r = panel.radius
    image = ax.imshow(z, origin="lower", extent=(-r, r, -r, r), cmap="jet")
    ax.set_xlabel("x mm")
    ax.set_ylabel("y mm")
    ax.set_title(panel.title, fontsize=10)
    fig.colorbar(image, ax=ax, label=panel.unit)
    buffer = io.StringIO()
    fig.savefig(buffer, format="svg", bbox_inches="tight", metadata={"Date": None})
    plt.close(fig)
    text = buffer.getvalue()
    return text[text.index("<svg"):]


def _figures(panel: MapPanel) -> dict:
    ok = np.isfinite(panel.values) & (np.hypot(*panel.xy.T) <= panel.radius)
    v = panel.values[ok] * panel.scale
    u = panel.unit
    figures = {f"PV {u}": float(np.ptp(v)),
               f"RMS {u}": float(np.sqrt(np.mean((v - v.mean()) ** 2)))}
    if panel.unit == "nm":  # an error map: its robust PV too
        figures["PVr nm"] = robust_pv_nm(panel.xy, panel.values, panel.radius)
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
    xs.push(t); zs.push((1 - v) * ((1 - u) * a + u * b) + v * ((1 - u) * c + u * d));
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
                "z": [None if not np.isfinite(v) else round(float(v), 4) for v in z.ravel()]}
        figures = _figures(panel)
        parts.append(f"<h2>{html.escape(panel.title)}</h2><div class=map>{map_svg(panel, z)}"
                     f"<div>{_table('', ['', ''], [[k, v] for k, v in figures.items()])}"
                     f"<p>profile through the diameter at <input class=angle id={ident}-angle "
                     f"type=range min=0 max=179 value=0> degrees</p>"
                     f"<svg id={ident}-profile width=600 height=210 "
                     f"style='border:1px solid #ccc'><polyline fill=none stroke='#2255aa' "
                     f"stroke-width=1.5 points=''/><text class=range x=20 y=14 "
                     f"font-size=12></text></svg></div></div>"
                     f"<script type='application/json' id={ident}-data>{json.dumps(data)}"
                     f"</script>")
    for title, header, rows in page.tables:
        parts.append(_table(title, header, rows))
    inputs = [[str(p), sha256(p)] for p in page.inputs if Path(p).exists()]
    links = "".join(f"<li><a href='{html.escape(_relative(p, folder))}'>"
                    f"{html.escape(_relative(p, folder))}</a></li>" for p in page.outputs)
    parts.append(f"<h2>Run</h2><p><code>{html.escape(' '.join(map(str, page.command)))}"
                 f"</code></p><p>tpkern {__version__}</p>"
                 + _table("Inputs", ["file", "SHA-256"], inputs)
                 + f"<h3>Written</h3><ul>{links}</ul>")
    parts.append(f"<script>{PROFILE_SCRIPT}</script></body></html>")
    return "".join(parts)


def write_report(page: Page, out: Path) -> Path:
    """The page, written under a temporary name and renamed."""
    out = Path(out)
    text = render(page, out.parent)
    with atomic_path(out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return out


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
    try:
        return str(Path(path).resolve().relative_to(Path(folder).resolve()))
    except ValueError:
        return str(path)


def error_page(report: dict, xy: np.ndarray, error: np.ndarray, inputs: list,
               outputs: list, title: str = "Form error") -> Page:
    """The page of `tpkern error`: the map, its Zernike terms and ISO 10110-5 figures."""
    radius = report.get("zernike_fringe", {}).get("normalisation_radius_mm") or float(
        np.hypot(*xy[np.isfinite(error)].T).max())
    page = Page(title, inputs=inputs, outputs=outputs,
                maps=[MapPanel("Form error (measured - nominal)", xy, error, radius)])
    zernike = report.get("zernike_fringe")
    if zernike:
        page.tables.append((f"Fringe Zernike terms (normalisation radius "
                            f"{zernike['normalisation_radius_mm']:.4g} mm, peak nm)",
                            ["term", "n", "m", "nm"],
                            [[t["term"], t["n"], t["m"], t["nm"]] for t in zernike["terms"]]))
    iso: Optional[dict] = report.get("iso10110_5")
    if iso:
        page.tables.append(("ISO 10110-5 figures (nm of surface)", ["figure", "value"],
                            [[k, v] for k, v in iso.items()]))
    return page


def form_error_with_page(measured: Path, nominal: Path, page: Path, **options) -> dict:
    """`tpkern error` with its page: the report (:func:`tpkern.correction.form_error_report`)
    and ``page`` beside the files it wrote."""
    from ..correction.corrective_pass import form_error_report

    report, xy, error = form_error_report(measured, nominal, with_map=True, **options)
    written = [p for p in (options.get("picture"),) if p is not None]
    write_report(error_page(report, xy, error, [measured, nominal], written), page)
    return report


def simulate_with_page(toolpath: Path, page: Path, **options) -> dict:
    """`tpkern simulate --nominal` with its page: the cut's error map and its figures."""
    from ..correction.corrective_pass import drawing_figures
    from ..correction.simulate import simulate_file

    report, xy, error = simulate_file(toolpath, with_map=True, **options)
    if error is not None:
        figures = drawing_figures(xy, error)
        written = [p for p in (options.get("picture"),) if p is not None]
        inputs = [toolpath] + [p for p in (options.get("nominal"),) if p is not None]
        view = error_page(figures, xy, error, inputs, written, title="Simulated cut")
        view.maps[0].title = "Simulated cut - nominal"
        view.facts = {k: v if not isinstance(v, dict) else ", ".join(
            f"{a} {b:.4g}" if isinstance(b, float) else f"{a} {b}" for a, b in v.items())
            for k, v in report.items()}
        write_report(view, page)
    return report


def toolpath_page(result, cloud: Path) -> Page:
    """The page of `tpkern toolpath`: the run's facts, the path's height over XY (in memory),
    what the program makes the controller do, and the axes against the machine's limits."""
    summary = result.summary
    stats = summary.stats
    facts = {"output": str(result.out), "spiral points": summary.points,
             "r_out mm": summary.spiral.r_out, "feed mm": summary.spiral.feed,
             "tool radius mm": summary.tool.radius, "rake angle deg": summary.tool.rake_angle,
             "method": f"{stats.interp}, {stats.normals} normals, k {stats.neighbours}",
             "points read / used": f"{stats.points_read:,} / {stats.points_used:,}",
             "seconds": round(float(result.seconds.get("total", 0.0)), 2)}
    execution = result.execution or {}
    for key in ("dialect", "trajectory", "decimals", "program_points", "cycle_s",
                "angle_step", "predicted_executed"):
        if key in execution:
            value = execution[key]
            facts[key] = value if not isinstance(value, dict) else ", ".join(
                f"{a} {b:.4g}" if isinstance(b, float) else f"{a} {b}" for a, b in value.items())
    page = Page("Tool path", inputs=[cloud], outputs=[result.out], facts=facts)
    if result.path is not None:
        path = result.path
        page.maps.append(MapPanel("Tool tip height Z over XY (the spiral's points)",
                                  np.column_stack([path.x, path.y]), path.Z,
                                  float(summary.spiral.r_out), scale=1e3, unit="um"))
    dynamics = execution.get("dynamics") or {}
    rows = [[axis, name, float(peak)] for axis, kinds in dynamics.get("peaks", {}).items()
            for name, peak in kinds.items()]
    if rows:
        over = dynamics.get("excess", []) + dynamics.get("jerk_over", [])
        title = ("The axes' peaks (no machine profile given)" if not dynamics.get("timed")
                 else f"The axes' peaks under the machine profile ({dynamics.get('profile')}): "
                 + ("; ".join(over) if over else "every limit kept"))
        page.tables.append((title, ["axis", "quantity", "peak (mm or deg, per s, s^2, s^3)"],
                            rows))
    return page


def write_toolpath_page(result, cloud: Path) -> Path:
    """``<output>.report.html`` beside the tool path or program."""
    out = Path(result.out)
    return write_report(toolpath_page(result, cloud), out.with_name(out.name + ".report.html"))
