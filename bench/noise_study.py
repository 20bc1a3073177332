"""Height noise and the tool path: errors for sigma = 0, 1, 2, 5 nm, with and without smoothing.

    python bench/noise_study.py [--points 1e6] [--radius 0.4] [--sigmas 0 1 2 5]

The seed's z1 b = 1 Test B cloud (disc-12 grid, the cloud the exact inverse offset of the
tool-center surface z1) with seeded Gaussian height noise; the same table as the noise section
of `tpkern validate --all` (tpkern.paper.report.noise_table).
"""
from __future__ import annotations

import argparse
import dataclasses

from tpkern.paper.report import Sizes, noise_table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=float, default=1e6)
    parser.add_argument("--radius", type=float, default=0.4)
    parser.add_argument("--sigmas", type=float, nargs="+", default=[0.0, 1.0, 2.0, 5.0])
    args = parser.parse_args()
    sizes = dataclasses.replace(Sizes(), noise=args.points, smooth_radius=args.radius,
                                noise_sigmas=tuple(args.sigmas))
    print("\n".join(noise_table(sizes)))


if __name__ == "__main__":
    main()
