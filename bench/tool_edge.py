"""The measured tool edge and the fast tool servo's table, at the issue's sizes.

Edge: the issue's waviness delta(phi) = 40 nm cos(3 phi) + 20 nm phi / phi_max on a 0.5 mm
nose, on an asphere and on z1 (b = 1). Each path is cut in simulation along radial lines
(nodes every feed / 100, off the path's whole-degree points, the path between its points as
the points promise); the bottoms of the feed marks, where the edge touched, are compared
with the nominal surface. Printed: the largest |bottom - surface| of the round nose on the
nominal path, of the measured edge on the nominal path (uncompensated) and on the
compensated one, and the first-order bound of the lift.

FTS: the table of z1 (b = 1, r <= 10 mm, feed 0.01, N_theta 720) at --points, its
reconstruction at every spiral point and half a column away, stroke and band, and the time
of table and path against the tool path alone (same run).

    python bench/tool_edge.py                      # 1E6-point z1 table
    python bench/tool_edge.py --pictures docs      # also docs/tool_edge_*.png, fts_table_z1.png
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import tpkern
from tpkern.correction.simulate import ideal_toolpath, simulate_cut
from tpkern.fts.table import fts_table, servo_report
from tpkern.method.tool_edge import first_order_error
from tpkern.paper.accuracy import z1_cloud
from tpkern.surfaces.analytic import (
    CosineSurface,
    EvenAsphere,
    inverse_offset,
    inverse_offset_height,
)
from tpkern.surfaces.sampling import cartesian_disc
from tpkern.tool.edge import ToolEdge

R_T, HALF, NM = 0.5, np.radians(50.0), 1e-6
SPIRAL = tpkern.Spiral(r_out=2.0, feed=0.01, angle_step=1.0)
LINE_ANGLES = np.radians([12.3, 71.9, 131.7, 196.4, 253.1, 318.8])
LINE_RADII = np.arange(0.6, 1.9, 0.0001)


def issue_delta(phi):
    return (40.0 * np.cos(3 * phi) + 20.0 * phi / HALF) * NM


def issue_edge() -> ToolEdge:
    phi = np.linspace(-HALF, HALF, 401)
    return ToolEdge.from_samples(R_T, 100.0, phi, issue_delta(phi))


def bottoms(values):
    inner = values[1:-1]
    keep = (inner <= values[:-2]) & (inner <= values[2:])
    return inner[keep], np.flatnonzero(keep) + 1


def cut_bottoms(path, height, edge=None):
    """(radius, bottom - surface) of the feed marks' bottoms along the radial lines."""
    between = ideal_toolpath(path, 16)
    radius, value = [], []
    for angle in LINE_ANGLES:
        xy = np.column_stack([LINE_RADII * np.cos(angle), LINE_RADII * np.sin(angle)])
        found, at = bottoms(simulate_cut(between, xy, edge) - height(xy))
        radius.append(LINE_RADII[at])
        value.append(found)
    return np.concatenate(radius), np.concatenate(value)


def edge_cases(pictures):
    edge = issue_edge()
    asphere, z1 = EvenAsphere(radius=-8.0, conic=-0.5), CosineSurface(1.0)
    xy, _ = cartesian_disc(2.6, spacing=0.01)
    cases = {"asphere R -8 mm, k -0.5": (asphere.sample(xy),
                                         lambda q: asphere.height(q[:, 0], q[:, 1])),
             "z1 b = 1": (inverse_offset(z1, xy, R_T),
                          lambda q: inverse_offset_height(z1, q, R_T))}
    phi = np.radians(np.linspace(-45, 45, 901))
    print(f"edge: 40 nm cos 3phi + 20 nm phi/phi_max, r_T {R_T} mm; first-order bound of the "
          f"lift <= {first_order_error(edge, phi).max() / NM:.4f} nm")
    print("| Surface | cloud points | round nose nm | uncompensated nm | compensated nm | "
          "path s / with edge s |")
    print("|---|---|---|---|---|---|")
    shown = {}
    tpkern.generate_toolpath(cases["z1 b = 1"][0][::50], tool=tpkern.Tool(R_T),
                             spiral=tpkern.Spiral(r_out=1.0, feed=0.1), tool_edge=edge)  # warm
    for name, (cloud, height) in cases.items():
        started = time.perf_counter()
        nominal = tpkern.generate_toolpath(cloud, tool=tpkern.Tool(R_T), spiral=SPIRAL)
        plain_s = time.perf_counter() - started
        started = time.perf_counter()
        compensated = tpkern.generate_toolpath(cloud, tool=tpkern.Tool(R_T), spiral=SPIRAL,
                                               tool_edge=edge)
        edge_s = time.perf_counter() - started
        rows = [cut_bottoms(nominal, height), cut_bottoms(nominal, height, edge),
                cut_bottoms(compensated, height, edge)]
        worst = [np.abs(v).max() / NM for _, v in rows]
        print(f"| {name} | {len(cloud):,} | {worst[0]:.4f} | {worst[1]:.2f} | {worst[2]:.4f} "
              f"| {plain_s:.2f} / {edge_s:.2f} |")
        shown[name] = rows
    if pictures:
        picture_cut(shown, pictures / "tool_edge_cut.png")
        picture_edge(pictures / "tool_edge_delta.png")


def fts_case(points: float, pictures):
    cloud = z1_cloud(1.0, points, tool_radius=1.0)
    spiral = tpkern.Spiral(r_out=10.0, feed=0.01)
    started = time.perf_counter()
    tpkern.generate_toolpath(cloud, tool=tpkern.Tool(1.0), spiral=spiral)
    path_s = time.perf_counter() - started
    started = time.perf_counter()
    table, path, check = fts_table(cloud, tpkern.Tool(1.0), spiral, n_theta=720)
    table_s = time.perf_counter() - started
    servo = servo_report(table, 20.0)
    print(f"\nFTS table of z1 (b = 1, r <= 10 mm, feed 0.01 mm, N_theta 720), {len(cloud):,} "
          f"points: {table.dz.shape[0]:,} rings x {table.n_theta}")
    print(f"  base + table vs the path: max {check['max_abs_nm']:.4f} nm at its "
          f"{check['spiral_points']:,} points, {check['between_columns_max_abs_nm']:.4f} nm "
          f"half a column away")
    print(f"  stroke {servo['stroke_um']:.1f} um, harmonics >= 1 nm up to k = "
          f"{servo['highest_harmonic']}: {servo['band_hz']:.2f} Hz at 20 rpm")
    print(f"  time: table and path {table_s:.2f} s, the path alone {path_s:.2f} s "
          f"({table_s / path_s:.2f}x)")
    if pictures:
        from tpkern.plots import plot_fts_table

        plot_fts_table(table, pictures / "fts_table_z1.png")


def picture_cut(shown, out: Path):
    from tpkern.plots import _pyplot, _save

    plt = _pyplot()
    fig, axes = plt.subplots(1, len(shown), figsize=(11.0, 3.8), dpi=110, sharey=True)
    for ax, (name, rows) in zip(axes, shown.items()):
        for (r, v), label in zip(rows, ("round nose, nominal path",
                                        "measured edge, nominal path",
                                        "measured edge, compensated path")):
            order = np.argsort(r)
            ax.plot(r[order], v[order] / NM, ".", ms=1.5, label=label)
        ax.set(xlabel="radius [mm]", title=name)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("feed-mark bottom - surface [nm]")
    axes[0].legend(fontsize=8, markerscale=6)
    fig.tight_layout()
    _save(fig, out)


def picture_edge(out: Path):
    """The edge as a microscope gives it: 5000 points of the issue's edge with 2 nm noise,
    fitted (arc, then delta(phi))."""
    from tpkern.plots import plot_tool_edge

    rng = np.random.default_rng(7)
    phi = rng.uniform(-HALF, HALF, 5000)
    r = R_T + issue_delta(phi) + rng.normal(0.0, 2 * NM, phi.size)
    points = np.column_stack([r * np.sin(phi), -r * np.cos(phi)]) + [0.013, 0.42]
    edge, fit = ToolEdge.from_points(points, 100.0)
    plot_tool_edge(edge, out, title=f"Measured edge, arc fit rms {fit.rms / NM:.1f} nm")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=float, default=1e6, help="z1 cloud for the table")
    parser.add_argument("--pictures", type=Path, default=None, help="folder for the PNGs")
    args = parser.parse_args()
    edge_cases(args.pictures)
    fts_case(args.points, args.pictures)


if __name__ == "__main__":
    main()
