"""Rake angles from -30 to +5 degrees on surfaces sloped at the axis, against the global envelope.

    python bench/rake_angles.py [--points 1e6] [--rakes -30 -25 -10 -5 0 5] [--out table.md]

Default mode (high-order), default spiral (feed 0.01 mm/rev, 1 deg, r_out = the covered
radius), r_T = 1 mm, a Cartesian grid in the 12 mm disc. e_max and e_mean are over the whole
spiral except rho < 0.05 mm, against :func:`tpkern.testing.reference.exact_envelope_height`
(the global maximum over the nose arc in the tilted rake plane, on the analytic surface).
The time is the whole default path (kernels compiled), and beside it its ratio to the same
cloud's beta = 0 time.
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

import tpkern
from tpkern.sampling import cartesian_disc
from tpkern.surfaces import EvenAsphere, OffAxis, Sphere, TiltedPlane, XYPolynomial
from tpkern.testing.reference import exact_envelope_height

SURFACES = {
    "even asphere R -60, k -0.5, A4 1e-6": EvenAsphere(-60.0, -0.5, (1e-6,)),
    "XY polynomial": XYPolynomial({(2, 0): 4e-3, (0, 2): -2e-3, (3, 0): 1e-5, (1, 2): -2e-5,
                                   (2, 2): 1e-7, (4, 0): -3e-7}),
    "off-axis paraboloid R -60, 10 deg at the axis": OffAxis(
        EvenAsphere(-60.0, -1.0), 60.0 * math.tan(math.radians(10.0)), 0.0),
    "off-axis paraboloid R -60, 20 deg at the axis": OffAxis(
        EvenAsphere(-60.0, -1.0), 60.0 * math.tan(math.radians(20.0)), 0.0),
    "spherical segment R -30, 20 deg at the axis": OffAxis(
        Sphere(-30.0), 30.0 * math.sin(math.radians(20.0)), 0.0),
    "tilted plane 10 deg": TiltedPlane(10.0),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=float, default=1e6)
    parser.add_argument("--rakes", type=float, nargs="+", default=[-30, -25, -10, -5, 0, 5])
    parser.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = parser.parse_args()
    tpkern.init("cpu")
    xy, _ = cartesian_disc(12.0, n_points=args.points)
    warm = cartesian_disc(3.0, n_points=2e4)[0]
    for rake in (0.0, -25.0):  # compile the kernels before timing
        tpkern.generate_toolpath(SURFACES["tilted plane 10 deg"].sample(warm),
                                 tool=tpkern.Tool(1.0, rake), spiral=tpkern.Spiral(r_out=1.0))
    lines = [f"{len(xy):,} grid points, r_T 1 mm, default mode and spiral; e_max / e_mean "
             "(nm) against the global envelope except rho < 0.05 mm; time (s) and its ratio "
             "to beta = 0 on the same cloud", "",
             "| surface | " + " | ".join(f"beta {r:+g}" for r in args.rakes) + " |",
             "|---|" + "---|" * len(args.rakes)]
    print("\n".join(lines), flush=True)
    for name, surface in SURFACES.items():
        points = surface.sample(xy)
        cells, base = [], None
        for rake in sorted(args.rakes, key=lambda r: r != 0):  # beta = 0 first: the base
            t = time.perf_counter()
            path = tpkern.generate_toolpath(points, tool=tpkern.Tool(1.0, rake))
            seconds = time.perf_counter() - t
            base = seconds if rake == 0 else base
            rho = np.hypot(path.x, path.y)
            keep = rho >= 0.05
            exact = exact_envelope_height(surface, np.column_stack([path.x, path.y])[keep],
                                          1.0, rake)
            e = np.abs(path.z[keep] - exact) * 1e6
            ratio = f" ({seconds / base:.2f}x)" if base and rake != 0 else ""
            cells.append((rake, f"{e.max():.4f} / {e.mean():.5f}, {seconds:.1f} s{ratio}"))
        cells = dict(cells)
        line = f"| {name} | " + " | ".join(cells[r] for r in args.rakes) + " |"
        lines.append(line)
        print(line, flush=True)
    if args.out:
        args.out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
