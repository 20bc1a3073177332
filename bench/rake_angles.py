"""Rake angles from -30 to +5 degrees on surfaces sloped at the axis, against the global envelope.

    python bench/rake_angles.py [--points 1e6] [--rakes -30 -25 -10 -5 0 5] [--out table.md]

The rake section of `tpkern validate --all` (:func:`tpkern.paper.report.rake_table`) on its own:
default mode (high-order), default spiral (feed 0.01 mm/rev, 1 deg, r_out = the covered
radius), r_T = 1 mm, a Cartesian grid in the 12 mm disc. e_max and e_mean are over the whole
spiral except rho < 0.05 mm, against :func:`tpkern.testing.reference.exact_envelope_height`
(the global maximum over the nose arc in the tilted rake plane, on the analytic surface).
The time is the whole default path (kernels compiled first), with its ratio to the same
cloud's beta = 0 time.
"""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import tpkern
from tpkern.paper.report import Sizes, rake_table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=float, default=1e6)
    parser.add_argument("--rakes", type=float, nargs="+", default=[-30, -25, -10, -5, 0, 5])
    parser.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = parser.parse_args()
    tpkern.init("cpu")
    sizes = dataclasses.replace(Sizes(), rake_points=args.points, rakes=tuple(args.rakes))
    lines = rake_table(sizes, echo=lambda line: print(line, flush=True))
    if args.out:
        args.out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
