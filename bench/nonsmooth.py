"""Non-smooth surfaces: the path against the exact no-gouge envelope of the analytic surface.

For lenslet arrays (square and hexagonal, convex and concave), a 1 um step, two segments
meeting at a slope kink and a smooth surface with a dig and a particle, each sampled on a
Cartesian grid of N points in a 6 mm disc, the default path (high-order) is compared with the
envelope of the analytic surface (tpkern.testing.reference.exact_envelope_height: the nose
scanned over its whole lower half and the best maxima refined), at every k-th spiral point.
Gouge: the path below the envelope (the tool cuts into the neighbouring flank); excess: above
it (material stays). Both in nm; "far" columns: spiral points whose exact contact and whose
path's contact both lie more than 3 point spacings from every kink. Time: the path's, next to
the smooth surface's of the same sampling (a sphere of radius 20 mm) in the same run, best of
``--repeats`` (5) alternating runs, and their ratio. The process is set up as the command
line sets up its own (``tpkern.runtime.keep_freed_memory``: freed arrays' pages are reused,
not mapped afresh), so both paths run as ``tpkern toolpath`` runs them, less its start-up;
``--plain-process`` times them as a library call in a plain Python process (the envelope's
larger temporaries then cost more; bench/README.md has both).

    python bench/nonsmooth.py --points 1e6 --every 10 [--rake 0 5] [--cases lenslets-square ...]
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def cases():
    from tpkern.surfaces.analytic import (
        CosineSurface,
        DefectSurface,
        KinkedSurface,
        LensletArray,
        StepSurface,
    )

    return {
        "lenslets-square-convex": LensletArray(1.0, 2.0, "square", True),
        "lenslets-square-concave": LensletArray(1.0, 2.0, "square", False),
        "lenslets-hex-convex": LensletArray(1.0, 2.0, "hexagonal", True),
        "lenslets-hex-concave": LensletArray(1.0, 2.0, "hexagonal", False),
        "step-1um": StepSurface(1e-3, 0.3, 0.01),
        "kink": KinkedSurface(-0.05, 0.08, 0.2, 0.01),
        "dig-and-particle": DefectSurface(CosineSurface(0.1)),
    }


def timed_paths(tpkern, cloud, smooth_cloud, tool, repeats: int = 3):
    """The default path over ``cloud`` and the best times of ``repeats`` runs of it and of
    the smooth cloud's path, alternating (the first run of each warms the kernels)."""
    best = {"path": np.inf, "smooth": np.inf}
    path = None
    for _ in range(repeats):
        for which, points in (("smooth", smooth_cloud), ("path", cloud)):
            t = time.perf_counter()
            result = tpkern.generate_toolpath(points, tool=tool,
                                              spiral=tpkern.Spiral(r_out=5.0, feed=0.01))
            best[which] = min(best[which], time.perf_counter() - t)
            path = result if which == "path" else path
    return path, best["path"], best["smooth"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=float, default=1e6)
    parser.add_argument("--every", type=int, default=10, help="compare every k-th spiral point")
    parser.add_argument("--tool-radius", type=float, default=0.5)
    parser.add_argument("--rake", type=float, nargs="+", default=[0.0])
    parser.add_argument("--cases", nargs="+", default=None)
    parser.add_argument("--repeats", type=int, default=5,
                        help="best of this many alternating runs of each path")
    parser.add_argument("--plain-process", action="store_true",
                        help="time the paths in a plain Python process, not one set up as "
                             "the command line sets up its own")
    args = parser.parse_args()

    import tpkern
    from tpkern.runtime import keep_freed_memory
    from tpkern.surfaces.analytic import Sphere
    from tpkern.surfaces.sampling import cartesian_disc
    from tpkern.testing.reference import exact_envelope_height

    kept = False if args.plain_process else keep_freed_memory()
    tpkern.init("cpu")
    xy, _ = cartesian_disc(6.0, n_points=args.points)
    h = float(np.sqrt(np.pi * 36.0 / len(xy)))
    print(f"# {len(xy):,} grid points, h = {h * 1e3:.2f} um, r_T {args.tool_radius} mm, "
          f"feed 0.01 mm/rev, 1 deg, r_out 5 mm; every {args.every}th spiral point compared; "
          f"{'freed memory kept, as the command line runs' if kept else 'a plain process'}")
    print("| case | rake | gouge max nm | excess max nm | far: abs max nm | far: > 1 nm "
          "| NaN | envelope points | path s | smooth s | ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    smooth_cloud = Sphere(20.0).sample(xy)
    for name, surface in cases().items():
        if args.cases and name not in args.cases:
            continue
        cloud = surface.sample(xy)
        for rake in args.rake:
            tool = tpkern.Tool(args.tool_radius, rake)
            path, seconds, smooth_seconds = timed_paths(tpkern, cloud, smooth_cloud, tool,
                                                        args.repeats)
            pick = slice(None, None, args.every)
            exact, where = exact_envelope_height(surface, np.column_stack([path.x, path.y])[pick],
                                                 tool.radius, rake, contact=True)
            diff = (path.z[pick] - exact) * 1e6
            # far: both the exact contact and the path's lie more than 3 spacings from every
            # kink (a step's wall lies anywhere between two samples: the path's corner, kept
            # on the safe side, may sit a spacing from the true one)
            far = ((surface.kink_distance(where[:, 0], where[:, 1]) > 3.0 * h)
                   & (surface.kink_distance(path.cx[pick], path.cy[pick]) > 3.0 * h))
            nan = int(np.isnan(path.z).sum())
            folds = path.stats.folds or {}
            print(f"| {name} | {rake:g} | {max(-np.nanmin(diff), 0):.3g} | "
                  f"{max(np.nanmax(diff), 0):.3g} | {np.nanmax(np.abs(diff[far])):.3g} | "
                  f"{100 * np.mean(np.abs(diff[far]) > 1):.2f} % | {nan} | "
                  f"{folds.get('envelope_points', 0):,} | {seconds:.2f} | "
                  f"{smooth_seconds:.2f} | {seconds / smooth_seconds:.2f} |", flush=True)


if __name__ == "__main__":
    main()
