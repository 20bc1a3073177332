"""A measured cloud's noise against the time of its path: z1 (b = 1) with and without 2 nm of
height noise, default mode, best of 3 alternating runs in one process, and the ratio.

    python bench/noisy_speed.py --points 1e6 [--smooth 0.4]
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=float, default=1e6)
    parser.add_argument("--sigma-nm", type=float, default=2.0)
    parser.add_argument("--smooth", type=float, default=None, help="also time --smooth R")
    args = parser.parse_args()
    import tpkern
    from tpkern.paper.accuracy import z1_cloud

    tpkern.init("cpu")
    clean = z1_cloud(1.0, args.points, tool_radius=1.0)
    noisy = clean.copy()
    noisy[:, 2] += np.random.default_rng(3).normal(0.0, args.sigma_nm * 1e-6, len(clean))
    spiral, tool = tpkern.Spiral(r_out=10.0, feed=0.01), tpkern.Tool(1.0)
    best, zone = {"clean": np.inf, "noisy": np.inf}, {}
    for _ in range(3):
        for name, cloud in (("clean", clean), ("noisy", noisy)):
            started = time.perf_counter()
            path = tpkern.generate_toolpath(cloud, tool=tool, spiral=spiral)
            best[name] = min(best[name], time.perf_counter() - started)
            zone[name] = (path.stats.axis_contact_points, path.stats.axis_zone_radius)
    print(f"z1 b = 1, {len(clean):,} points, {len(path):,} spiral points, sigma "
          f"{args.sigma_nm:g} nm; best of 3, alternating")
    for name in best:
        print(f"  {name}: {best[name]:.2f} s, axis zone {zone[name][0]:,} points, radius "
              f"{zone[name][1]:.3f} mm")
    print(f"  noisy / clean: {best['noisy'] / best['clean']:.2f}")
    if args.smooth:
        whole, smoothing = np.inf, np.inf
        for _ in range(3):
            started = time.perf_counter()
            path = tpkern.generate_toolpath(noisy, tool=tool, spiral=spiral,
                                            smooth_radius=args.smooth)
            whole = min(whole, time.perf_counter() - started)
            smoothing = min(smoothing, path.stats.seconds["smoothing"])
        print(f"  --smooth {args.smooth:g}: {whole:.2f} s, of which smoothing {smoothing:.2f} s "
              f"(best of 3); {path.stats.seconds}")


if __name__ == "__main__":
    main()
