"""`tpkern loop next` on measurements that are lattices the reader sees as x y z rows: three
parts, each 1.25E5 points of a 0.04 mm lattice turned 17 degrees against the nominal's
0.05 mm lattice (or, with --gridded, on the nominal's own axes), timed pass by pass with
the command line as a user runs it.

    python bench/loop_lattice.py [--passes 2] [--parts 3] [--gridded] [--keep FOLDER]

Prints each pass's wall time and the registration of every measurement (shift, tilt and
clocking with their uncertainties) so two versions can be compared.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

NOMINAL_SPACING = 0.05
MEASURED_SPACING = 0.04
RADIUS = 7.9           # mm: 1.22E5 measured points a part
TURN_DEG = 17.0
SHIFTS = [(0.004, -0.003, 17.0), (-0.002, 0.005, 17.02), (0.001, 0.001, 16.97)]


def part_heights(x, y, k: int) -> np.ndarray:
    """The nominal sphere (R 40 mm) with a part's own form error (power, astigmatism)."""
    from tpkern.surfaces.analytic import Sphere

    rho2 = (x * x + y * y) / RADIUS ** 2
    error = (40e-6 + 3e-6 * k) * (2 * rho2 - 1) + 15e-6 * rho2 * np.cos(2 * np.arctan2(y, x))
    return Sphere(40.0).height(x, y) + error


def write_case(folder: Path, parts: int, gridded: bool) -> list:
    tpkern("surface", "sphere", "-p", "radius=40", "--grid", "cartesian", "--spacing",
           NOMINAL_SPACING, "--aperture", 8.0, "-o", folder / "nominal.zarr")
    files = []
    for k in range(parts):
        dx, dy, turn = SHIFTS[k % len(SHIFTS)]
        spacing = NOMINAL_SPACING if gridded else MEASURED_SPACING
        angle = 0.0 if gridded else np.radians(turn)
        grid = np.arange(-RADIUS - spacing, RADIUS + spacing, spacing)
        u, v = np.meshgrid(grid, grid)
        x = np.cos(angle) * u - np.sin(angle) * v
        y = np.sin(angle) * u + np.cos(angle) * v
        inside = np.hypot(x, y) <= RADIUS
        x, y = x[inside], y[inside]
        z = part_heights(x - dx, y - dy, k)
        rows = np.column_stack([x, y, z])[np.random.default_rng(k).permutation(x.size)]
        path = folder / f"part{k + 1}.xyz"
        np.savetxt(path, rows, fmt="%.7f")
        files.append(path)
    return files


def tpkern(*args) -> float:
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "tpkern_cli", *map(str, args)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"tpkern {' '.join(map(str, args))}:\n{done.stdout}{done.stderr}")
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--passes", type=int, default=2)
    parser.add_argument("--parts", type=int, default=3)
    parser.add_argument("--gridded", action="store_true",
                        help="the measurements on the nominal's lattice and axes")
    parser.add_argument("--keep", type=Path)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        folder = args.keep or Path(scratch)
        folder.mkdir(parents=True, exist_ok=True)
        parts = write_case(folder, args.parts, args.gridded)
        loop = folder / "loop"
        tpkern("loop", "init", folder / "nominal.zarr", "-o", loop, "--dialect", "power-pmac",
               "--tool-radius", "0.5", "--feed", "0.02", "--r-out", "7.5")
        for n in range(1, args.passes + 1):
            tpkern("loop", "add", loop, *parts)
            seconds = tpkern("loop", "next", loop)
            report = json.loads((loop / f"pass-{n:02d}" / "report.json").read_text())
            print(f"pass {n}: {seconds:.1f} s")
            for k, found in enumerate(report.get("registration", [])):
                cells = [f"{name} {found[name]['value']:.6g} +- {found[name]['u']:.2g} "
                         f"{found[name]['unit']}" for name in ("dx", "dy", "dz", "tilt_x",
                                                               "tilt_y", "clocking")]
                print(f"  part {k + 1}: " + ", ".join(cells))


if __name__ == "__main__":
    main()
