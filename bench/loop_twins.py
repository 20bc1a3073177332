"""The corrective loop on machine twins that do not repeat: the residual after each pass over
the parts' own non-repeatable floor, with gains by band (1 and 3 parts a pass) against a gain
of 1 in every band.

    python bench/loop_twins.py [--twins 8] [--passes 3]
"""
from __future__ import annotations

import argparse

import numpy as np


def main():
    from tpkern.correction.form_error import AXIS_EXCLUSION_MM
    from tpkern.surfaces.analytic import XYPolynomial
    from tpkern.surfaces.sampling import cartesian_disc
    from tpkern.testing.machine_twin import MachineTwin, floor_rms_nm, loop_on_twin
    from tpkern.types import Cloud

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--twins", type=int, default=8)
    parser.add_argument("--passes", type=int, default=3)
    args = parser.parse_args()
    freeform = XYPolynomial({(2, 0): 0.004, (0, 2): 0.002, (1, 1): 0.001, (3, 0): 2e-4,
                             (1, 2): -3e-4})
    xy, grid = cartesian_disc(5.0, spacing=0.125)
    nominal = Cloud(freeform.sample(xy), kind="grid", grid=grid)
    area = np.hypot(*xy.T) >= AXIS_EXCLUSION_MM
    print("| twin | floor nm | 1 part a pass | 3 parts a pass | gain 1, 1 part | gain 1, 3 "
          "parts |\n|---|---|---|---|---|---|")
    last = []
    for seed in range(args.twins):
        twin = MachineTwin(freeform, measure_spacing=0.11, seed=seed)
        floor = floor_rms_nm(twin, xy[area])
        rows = [loop_on_twin(twin, nominal, xy, area, 1, args.passes, repeatability_nm=floor),
                loop_on_twin(twin, nominal, xy, area, 3, args.passes),
                loop_on_twin(twin, nominal, xy, area, 1, args.passes, adaptive=False),
                loop_on_twin(twin, nominal, xy, area, 3, args.passes, adaptive=False)]
        last.append([r[0][-1] for r in rows])
        print(f"| {seed} | {floor:.1f} | " + " | ".join(
            " -> ".join(f"{v:.2f}" for v in r[0]) for r in rows) + " |", flush=True)
    last = np.array(last)
    print("| median | | " + " | ".join(f"{v:.3f}" for v in np.median(last, axis=0)) + " |")
    print("| RMS mean | | " + " | ".join(f"{v:.3f}" for v in np.sqrt(np.mean(last ** 2, axis=0)))
          + " |")


if __name__ == "__main__":
    main()
