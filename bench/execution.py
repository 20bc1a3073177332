"""What the machine cuts: each dialect's program, as written, executed as its controller runs it.

    python bench/execution.py [--points 1e6] [--steps 2 1 0.5 0.25]
                              [--plot docs/execution_vs_radius.png]

The case of the issue: z1 b = 1 (the seed's Test B: z1 is the tool-center surface, the cloud
its exact inverse offset), a disc-12 grid, r_T = 1 mm, r_out = 10 mm, feed 0.1 mm/rev. For
every dialect and pre-compensation and every angle step the program is written to a file,
read back with a regex parser of this script (not tpkern's writer), run through the
controller's documented motion (tpkern.controller.trajectory: G01 lines, the uniform B-spline of the
programmed points with duplicated ends, PVT Hermite cubics with the programmed velocities),
and the executed Z is compared with the exact tool-center height at the executed X and C,
8 samples per segment, over the whole cut except the first turn. Beside it: the figure tpkern
predicts from the path alone (what the summary prints), and the program's lines.
Last, gcode --tolerance 1: the step it picks and what that program cuts.
"""
from __future__ import annotations

import argparse
import dataclasses
import re
import tempfile
import time
from pathlib import Path

import numpy as np

import tpkern
from tpkern.controller import trajectory as tr
from tpkern.controller.tolerance import fit_to_tolerance
from tpkern.io.nc import program_for, write_program
from tpkern.paper.accuracy import z1_cloud
from tpkern.plugin.dialects import NCOptions
from tpkern.plugin.registry import get_registry
from tpkern.surfaces.analytic import CosineSurface

NUMBER = r"(-?\d+(?:\.\d+)?)"
XZC = re.compile(rf"X{NUMBER} Z{NUMBER} C{NUMBER}")
PVT = re.compile(rf"X{NUMBER}:{NUMBER} Z{NUMBER}:{NUMBER} C{NUMBER}:{NUMBER}")
CASES = [("gcode", "none"), ("power-pmac", "none"), ("power-pmac", "3pt"),
         ("power-pmac", "exact"), ("power-pmac-pvt", "none")]
SURFACE = CosineSurface(1.0)
TOOL = tpkern.Tool(1.0)


def read_back(text: str, dialect: str):
    """Positions (and velocities) of the interpolated section, parsed from the program."""
    lines = text.splitlines()
    if dialect == "gcode":
        rows = [XZC.search(line).groups() for line in lines if line.startswith("G01 X")]
        return np.array(rows, float).T, None
    start = next(i for i, line in enumerate(lines) if line.endswith("// plunge"))
    first = np.array(XZC.match(lines[start]).groups(), float)
    body = lines[start + 2:lines.index("linear", start + 2)]
    if dialect == "power-pmac-pvt":
        rows = np.array([PVT.fullmatch(line).groups() for line in body], float).T
        positions = np.column_stack([first, rows[0::2]])
        velocities = np.column_stack([np.zeros(3), rows[1::2]])
        return positions, velocities
    rows = np.array([XZC.fullmatch(line).groups() for line in body], float).T
    return np.column_stack([first, rows]), None


def evaluate(path, dialect, precompensate, decimals, folder: Path):
    writer = get_registry().dialect(dialect)
    options = NCOptions(decimals=decimals, precompensate=precompensate, spindle_rpm=20.0)
    out = folder / f"{dialect}-{precompensate}{writer.suffix}"
    write_program(path, writer, out, options)
    positions, velocities = read_back(out.read_text(), dialect)
    expected = program_for(path, writer, options)  # for the knots of the cut only
    fields = dict(zip(("X", "Z", "C"), positions))
    if velocities is not None:
        fields.update(zip(("VX", "VZ", "VC"), velocities))
    as_written = dataclasses.replace(expected, **fields)
    knots = tr.cut_knots(as_written, 8, 360.0, path.c)
    x, c, z = (tr.executed(as_written, knots, a) for a in ("X", "C", "Z"))
    theta = -np.radians(c)
    error = (z + TOOL.radius - SURFACE.height(x * np.cos(theta), x * np.sin(theta))) * 1e6
    # the prediction from the path alone, over the same stretch (the summary gives it over
    # the whole cut)
    predicted = tr.executed_errors(path, expected, decimals=decimals, skip_degrees=360.0)
    return {"e_max": float(np.abs(error).max()), "e_mean": float(np.abs(error).mean()),
            "predicted": predicted, "lines": len(out.read_text().splitlines()),
            "radius": x, "error": error}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=float, default=1e6)
    parser.add_argument("--steps", type=float, nargs="+", default=[2.0, 1.0, 0.5, 0.25])
    parser.add_argument("--decimals", type=int, default=7)
    parser.add_argument("--plot", type=Path, default=None)
    args = parser.parse_args()
    tpkern.init("cpu")
    cloud = z1_cloud(1.0, args.points)
    print(f"z1 b = 1, {len(cloud):,} grid points, r_T 1 mm, r_out 10 mm, feed 0.1 mm/rev, "
          f"{args.decimals} decimals; executed vs exact over the cut except the first turn")
    print("| dialect | pre-comp. | step (deg) | executed e_max (nm) | e_mean (nm) | "
          "predicted e_max / e_mean (nm) | program lines |")
    print("|---|---|---|---|---|---|---|")
    curves = {}
    with tempfile.TemporaryDirectory() as tmp:
        for step in args.steps:
            path = tpkern.generate_toolpath(cloud, tool=TOOL, spiral=tpkern.Spiral(
                r_out=10.0, feed=0.1, angle_step=step))
            points = np.abs(path.z - SURFACE.height(path.x, path.y)).max() * 1e6
            for dialect, precompensate in CASES:
                r = evaluate(path, dialect, precompensate, args.decimals, Path(tmp))
                p = r["predicted"]
                print(f"| {dialect} | {precompensate} | {step:g} | {r['e_max']:.4g} | "
                      f"{r['e_mean']:.4g} | {p['e_max']:.4g} / {p['e_mean']:.4g} | "
                      f"{r['lines']:,} |", flush=True)
                if step == 1.0:
                    curves[f"{dialect} ({precompensate})" if dialect == "power-pmac"
                           else dialect] = (r["radius"], r["error"])
            print(f"|  | (path points themselves) | {step:g} | {points:.4g} |  |  |  |")
        t = time.perf_counter()
        fitted = fit_to_tolerance(
            lambda s: tpkern.generate_toolpath(cloud, tool=TOOL, spiral=s),
            tpkern.Spiral(r_out=10.0, feed=0.1, angle_step=1.0), "linear", "none", 1.0,
            6, "gcode")
        seconds = time.perf_counter() - t
        r = evaluate(fitted.path, "gcode", "none", fitted.decimals, Path(tmp))
        s = fitted.path.spiral
        print(f"\ngcode --tolerance 1: angle step {s.angle_step:.4g} deg, arc <= "
              f"{s.max_arc_length * 1e3:.4g} um, {fitted.decimals} decimals, "
              f"{len(fitted.path):,} points ({r['lines']:,} lines), {fitted.rounds} rounds, "
              f"{seconds:.1f} s: executed e_max {r['e_max']:.4g} nm, e_mean {r['e_mean']:.4g} nm "
              f"(predicted {fitted.predicted['e_max']:.4g} / {fitted.predicted['e_mean']:.4g})")
    if args.plot:
        plot(curves, args.plot)
        print(f"wrote {args.plot}")


def plot(curves, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    bins = np.linspace(0.0, 10.0, 101)
    for label, (radius, error) in curves.items():
        which = np.digitize(radius, bins)
        peak = [np.abs(error[which == i]).max() if np.any(which == i) else np.nan
                for i in range(1, len(bins))]
        ax.semilogy(0.5 * (bins[1:] + bins[:-1]), np.maximum(peak, 1e-4), label=label)
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("radius (mm)")
    ax.set_ylabel("largest executed error in 0.1 mm bins (nm)")
    ax.set_title("z1 b = 1, 1 deg steps: what each controller cuts between the points")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)


if __name__ == "__main__":
    main()
