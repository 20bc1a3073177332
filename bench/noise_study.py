"""Height noise and the tool path: errors for sigma = 0, 1, 2, 5 nm, with and without smoothing.

    python bench/noise_study.py [--points 1e6] [--radius 0.1]

The seed's z1 b = 1 Test B cloud (disc-12 grid, the cloud the exact inverse offset of the
tool-center surface z1), Gaussian height noise of sigma nm added (seeded). For each sigma:
the mean angle error of the (rake-plane projected) normals against the exact ones, the
second-order height error they predict (r_T d^2 / 2 for the largest d), and the high-order path's e_max / e_mean over the
whole spiral, without and with ``--smooth R``.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import tpkern
from tpkern.accuracy import path_errors
from tpkern.normals import quadratic_fit_normals
from tpkern.sampling import cartesian_disc
from tpkern.surfaces import CosineSurface, rake_projected_normal


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=float, default=1e6)
    parser.add_argument("--radius", type=float, default=0.1)
    parser.add_argument("--sigmas", type=float, nargs="+", default=[0.0, 1.0, 2.0, 5.0])
    args = parser.parse_args()
    surface = CosineSurface(1.0)
    xy, _ = cartesian_disc(12.0, n_points=args.points)
    exact_normal = rake_projected_normal(surface.normal(*xy.T), *xy.T)
    clean = surface.sample(xy) - exact_normal  # r_T = 1
    inner = np.hypot(*clean[:, :2].T) < 11.0   # normal errors away from the rim
    print(f"| sigma | normals: mean angle error | r_T d_max^2 / 2 | high-order e_max / e_mean "
          f"| smoothed R = {args.radius} mm: e_max / e_mean | ratio |")
    print("|---|---|---|---|---|---|")
    for sigma in args.sigmas:
        cloud = clean.copy()
        cloud[:, 2] += np.random.default_rng(7).normal(0.0, sigma * 1e-6, len(cloud))
        # the offset direction the method uses is the normal projected on the rake plane;
        # the construction of the cloud makes it exactly z1's projected normal at v
        projected = rake_projected_normal(quadratic_fit_normals(cloud), *cloud[:, :2].T)
        angle = np.arccos(np.clip(np.einsum("ij,ij->i", projected[inner], exact_normal[inner]),
                                  -1, 1))
        predicted = 0.5 * angle.max() ** 2 * 1e6
        rows = []
        for smooth in (None, args.radius):
            t = time.perf_counter()
            path = tpkern.generate_toolpath(cloud, spiral=tpkern.Spiral(feed=0.01),
                                            interp="high-order", smooth_radius=smooth)
            e = path_errors(path.z, surface.height(path.x, path.y))
            rows.append((e, time.perf_counter() - t))
        (plain, _), (smoothed, seconds) = rows
        print(f"| {sigma:g} nm | {np.degrees(angle.mean()):.3e} deg | {predicted:.2e} nm | "
              f"{plain['e_max']:.4f} / {plain['e_mean']:.4f} nm | "
              f"{smoothed['e_max']:.4f} / {smoothed['e_mean']:.4f} nm ({seconds:.0f} s) | "
              f"{plain['e_max'] / smoothed['e_max']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
