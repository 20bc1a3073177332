"""The tool set from the part, on twins cut with dx = +3.0 um, dh = -8.0 um (r_T 0.5 mm).

Each twin: a nominal on a 50 um lattice, the part cut by the model of tpkern.tool.tool_set,
measured over the whole aperture (r <= 10 mm) on a 25 um lattice with 2 nm noise and at the
centre on a 0.5 um lattice over +/-50 um with 1 nm noise. Printed: each fitted parameter with
its stated uncertainty, its error, and the error in those sigmas, over several noise seeds.

    python bench/toolset_twin.py [--seeds 4]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from tpkern.correction.toolset import fit_tool_set
from tpkern.surfaces.analytic import CosineSurface, Sphere
from tpkern.surfaces.sampling import cartesian_disc
from tpkern.tool.tool_set import ToolSet, twin_heights

TRUE = ToolSet(dx=0.003, dh=-0.008)
R_T, STOCK = 0.5, 0.002


def case(surface, symmetric: bool, seed: int):
    rng = np.random.default_rng(seed)
    nominal_xy = cartesian_disc(10.0, spacing=0.05)[0]
    nominal = np.column_stack([nominal_xy, surface.height(*nominal_xy.T)])
    maps = []
    for name, spacing, half, noise in (("whole", 0.025, 10.0, 2e-6),
                                       ("centre", 0.0005, 0.05, 1e-6)):
        xy = cartesian_disc(half, spacing=spacing)[0]
        z = twin_heights(surface.height, xy, TRUE, R_T, STOCK, symmetric=symmetric)
        maps.append((name, np.column_stack([xy, z + noise * rng.standard_normal(len(xy))])))
    started = time.perf_counter()
    fit = fit_tool_set(nominal, maps)
    return fit, time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4)
    args = parser.parse_args()
    print("| part | seed | dx (um) | its sigma | error | in sigmas | dh (um) | its sigma | "
          "error | in sigmas | sign shown | fit s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for label, surface, symmetric in (("sphere R 40 (two-axis)", Sphere(40.0), True),
                                      ("z1 b = 0.2 (three-axis)", CosineSurface(0.2), False)):
        for seed in range(1, args.seeds + 1):
            fit, seconds = case(surface, symmetric, seed)
            want_dh = TRUE.dh if fit.dh_signed else abs(TRUE.dh)
            ex, eh = 1e3 * (fit.dx - TRUE.dx), 1e3 * (fit.dh - want_dh)
            print(f"| {label} | {seed} | {1e3 * fit.dx:+.4f} | {1e3 * fit.dx_sigma:.4f} | "
                  f"{ex:+.4f} | {abs(ex) / (1e3 * fit.dx_sigma):.2f} | {1e3 * fit.dh:+.4f} | "
                  f"{1e3 * fit.dh_sigma:.4f} | {eh:+.4f} | {abs(eh) / (1e3 * fit.dh_sigma):.2f} "
                  f"| {'yes' if fit.dh_signed else 'no'} | {seconds:.1f} |")
        print(f"|  |  | correction: {'; '.join(fit.correction())} |")


if __name__ == "__main__":
    main()
