"""What a page shows of a tool path and its program: the path over XY (decimated, zoomable in
the page), the executed error against the radius for each kind of controller motion, and
the axes' velocity and acceleration against the radius beside the machine profile's limits.

Every figure is an inline SVG (matplotlib's, or a plain polyline for the path: the page's
script zooms it by changing its viewBox), so the page needs nothing from outside.
"""
from __future__ import annotations

import io
from typing import Optional

import numpy as np

from ..types import ToolPath

PATH_POINTS = 24_000     # at most this many points of the path drawn one by one
NEAR_AXIS_TURNS = 5      # the turns nearest the axis drawn point by point
RADIUS_BINS = 120        # the executed error and the dynamics, as envelopes over this many rings
# one dialect per kind of motion the built-in controllers make between the points
MOTIONS = {"linear": "gcode", "bspline": "power-pmac", "hermite": "power-pmac-pvt"}


def svg_text(fig) -> str:
    """A matplotlib figure as inline SVG; no date and a fixed salt for its element ids, so the
    same figure writes the same text (a loop's pass is recomputed to the same bytes); its
    words as text, not glyph outlines (a third smaller, a third faster to write)."""
    import matplotlib

    from ..plots import _pyplot

    buffer = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": "tpkern", "svg.fonttype": "none"}):
        fig.savefig(buffer, format="svg", bbox_inches="tight", metadata={"Date": None})
    _pyplot().close(fig)
    text = buffer.getvalue()
    return text[text.index("<svg"):]


def drawn_points(path: ToolPath, turns: int = NEAR_AXIS_TURNS) -> tuple[np.ndarray, float]:
    """Indices of the path's points drawn one by one: every point of the ``turns`` turns
    nearest the axis (at most PATH_POINTS), and the radius they reach. The whole path is on
    the speed maps: drawn whole at this scale its turns beat against the pixels (a moire of
    spokes that shows nothing of the path)."""
    n = len(path)
    if n < 2:
        return np.arange(n), float(np.abs(path.X).max(initial=0.0))
    order = np.argsort(np.abs(path.X), kind="stable")
    step = abs(float(np.median(np.diff(path.c))))
    count = min(n, PATH_POINTS, int(np.ceil(turns * 360.0 / max(step, 1e-12))) + 1)
    pick = np.sort(order[:count])
    return pick, float(np.abs(path.X[pick]).max())


ZOOM_SCRIPT = """
document.querySelectorAll('svg.zoomable').forEach(function (svg) {
  const home = svg.getAttribute('viewBox').split(' ').map(Number);
  let box = home.slice(), drag = null;
  const show = function () { svg.setAttribute('viewBox', box.join(' ')); };
  const at = function (event) {
    const r = svg.getBoundingClientRect();
    return [box[0] + box[2] * (event.clientX - r.left) / r.width,
            box[1] + box[3] * (event.clientY - r.top) / r.height];
  };
  svg.addEventListener('wheel', function (event) {
    event.preventDefault();
    const p = at(event), f = event.deltaY > 0 ? 1.25 : 0.8;
    box = [p[0] - (p[0] - box[0]) * f, p[1] - (p[1] - box[1]) * f, box[2] * f, box[3] * f];
    show();
  });
  svg.addEventListener('mousedown', function (event) { drag = at(event); });
  svg.addEventListener('mousemove', function (event) {
    if (!drag) return;
    const p = at(event);
    box[0] += drag[0] - p[0]; box[1] += drag[1] - p[1]; show();
  });
  window.addEventListener('mouseup', function () { drag = null; });
  svg.addEventListener('dblclick', function () { box = home.slice(); show(); });
});
"""


def path_svg(path: ToolPath) -> tuple[str, str]:
    """(the caption, an SVG of the tool center over XY near the axis, mm, +y up: every point
    of the turns nearest it, a dot each, joined) for the page's zoom script: the wheel zooms
    about the pointer, a drag pans, a double click resets."""
    pick, reach = drawn_points(path)
    x, y = path.cx[pick], -path.cy[pick]  # SVG's y runs down
    r = 1.05 * max(reach, float(np.abs(x).max(initial=0.0)), float(np.abs(y).max(
        initial=0.0))) or 1.0
    points = " ".join(f"{a:.6g},{b:.6g}" for a, b in zip(x, y))
    pixel = "vector-effect='non-scaling-stroke' stroke-width='1'"  # a screen pixel at any zoom
    dot = r / 350.0
    dots = "".join(f"<circle cx='{a:.6g}' cy='{b:.6g}' r='{dot:.3g}'/>" for a, b in zip(x, y))
    svg = (f"<svg class=zoomable viewBox='{-r:.6g} {-r:.6g} {2 * r:.6g} {2 * r:.6g}' "
           f"width=700 height=700 style='border:1px solid #ccc;cursor:crosshair'>"
           f"<line x1='{-r:.6g}' y1=0 x2='{r:.6g}' y2=0 stroke='#bbb' {pixel}/>"
           f"<line x1=0 y1='{-r:.6g}' x2=0 y2='{r:.6g}' stroke='#bbb' {pixel}/>"
           f"<polyline class=path fill=none stroke='#2255aa' {pixel} points='{points}'/>"
           f"<g fill='#b22'>{dots}</g></svg>")
    caption = (f"The tool center over XY within {reach * 1e3:.4g} um of the axis: every point "
               f"of the {NEAR_AXIS_TURNS} turns nearest it ({len(pick):,} of {len(path):,}), "
               "a dot each. The whole path's speeds are on the maps above. The wheel zooms, "
               "a drag pans, a double click resets; x to the right, y up, mm.")
    return caption, svg


def ring_envelope(radius: np.ndarray, values: np.ndarray, r_max: float,
                  bins: int = RADIUS_BINS) -> tuple[np.ndarray, np.ndarray]:
    """(ring centers, the largest value in each ring) over [0, r_max]; empty rings left out."""
    edges = np.linspace(0.0, r_max, bins + 1)
    ring = np.clip(np.searchsorted(edges, radius, side="right") - 1, 0, bins - 1)
    peak = np.full(bins, -np.inf)
    np.maximum.at(peak, ring, values)
    kept = np.isfinite(peak)
    return 0.5 * (edges[1:] + edges[:-1])[kept], peak[kept]


def executed_by_radius(path: ToolPath, options, written: Optional[str] = None,
                       written_program=None) -> dict:
    """The largest executed error (nm) in each ring of radius, for the written dialect (8
    samples a segment, as its execution report: the curve's peak is its e_max) and one
    built-in dialect of every other kind of motion (2 samples a segment, the middle one where
    chords and spline errors peak: a quarter of the time), with the same options.
    ``written_program``: the written dialect's program where the caller has it already."""
    from ..controller.trajectory import segment_errors
    from ..io.nc import program_for
    from ..plugin.registry import get_registry

    registry = get_registry()
    names = [written] if written else []
    kinds = {registry.dialect(written).trajectory} if written else set()
    for trajectory, name in MOTIONS.items():
        if trajectory not in kinds and name in registry.dialects:
            names.append(name)
            kinds.add(trajectory)
    r_max = float(np.abs(path.X).max(initial=0.0)) or 1.0
    curves = {}
    for name in names:
        dialect = registry.dialect(name)  # (its pre-compensation ignored but by B-splines)
        program = written_program if name == written and written_program is not None else (
            program_for(path, dialect, options))
        errors = segment_errors(path, program,
                                subsamples=8 if name == written else 2,
                                decimals=options.decimals)
        # segment i runs from the path's point i to point i + 1
        radius = np.abs(path.X[:errors.size])
        curves[f"{name} ({dialect.trajectory})"] = ring_envelope(radius, errors[:radius.size],
                                                                 r_max)
    return curves


def executed_svg(curves: dict, written: Optional[str]) -> str:
    from ..plots import _pyplot

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    for label, (rings, peak) in curves.items():
        bold = written is not None and label.startswith(written + " ")
        ax.semilogy(rings, np.maximum(peak, 1e-4), lw=2.2 if bold else 1.2,
                    label=label + (" - written" if bold else ""))
    ax.set(xlabel="radius X mm", ylabel="largest executed error nm",
           title="What the controller's motion between the points adds, by radius")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return svg_text(fig)


def axis_series(program) -> dict:
    """Per axis, (X at the samples, |velocity|, |acceleration|) over the cut: the executed
    motion's derivatives, or for straight lines (G01) the steps spread over one segment."""
    from ..controller.trajectory import executed

    k0, k1 = program.cut
    out = {}
    if program.stepped:
        s = slice(int(k0), int(k1) + 1)
        t = program.knot_times()[s]
        X = program.positions("X")[s]
        for axis in ("X", "Z", "C"):
            v = np.diff(program.positions(axis)[s]) / np.diff(t)
            a = np.diff(v) / np.diff(0.5 * (t[1:] + t[:-1])) if v.size > 1 else np.zeros(1)
            out[axis] = (X[1:], np.abs(v), np.abs(np.concatenate([a, a[-1:]])))
        return out
    knots = np.linspace(k0, k1, min(200_000, 4 * (k1 - k0) + 1))
    X = executed(program, knots, "X")
    for axis in ("X", "Z", "C"):
        out[axis] = (X, np.abs(executed(program, knots, axis, 1)),
                     np.abs(executed(program, knots, axis, 2)))
    return out


def dynamics_svg(program, profile=None) -> str:
    """Velocity and acceleration of X, Z and C against the radius (envelopes by ring), the
    machine profile's limits dashed."""
    from ..controller.machine import unit
    from ..plots import _pyplot

    plt = _pyplot()
    series = axis_series(program)
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.2))
    r_max = float(max(np.abs(x).max(initial=0.0) for x, _, _ in series.values())) or 1.0
    for column, axis in enumerate(("X", "Z", "C")):
        x, v, a = series[axis]
        limits = profile.axes.get(axis) if profile is not None else None
        for row, (values, name, power) in enumerate(((v, "velocity", 1),
                                                     (a, "acceleration", 2))):
            ax = axes[row, column]
            rings, peak = ring_envelope(np.abs(x[:values.size]), values, r_max)
            ax.plot(rings, peak, color="#2255aa", lw=1.2)
            limit = getattr(limits, name, None) if limits is not None else None
            if limit is not None:
                ax.axhline(limit, color="#b22", ls="--", lw=1.2, label=f"limit {limit:.4g}")
                ax.legend(fontsize=7)
            ax.set_title(f"{axis} {name}, {unit(axis, power)}", fontsize=9)
            ax.set_ylim(bottom=0.0, top=max(1.1 * float(np.max(peak, initial=0.0)),
                                           1.1 * (limit or 0.0), 1e-12))  # magnitudes from 0
            ax.set_ylabel(unit(axis, power), fontsize=8)
            ax.grid(alpha=0.3)
            if row == 1:
                ax.set_xlabel("radius X mm")
    fig.tight_layout()
    return svg_text(fig)
