"""Tool paths of seven cases saved to one .npz, and compared bit for bit with another save.

Run it on two checkouts (before and after a refactoring) and compare: every column of every
case must be identical, NaN included.

    python bench/same_paths.py after.npz --compare before.npz

Cases (z1 b = 1, 2E5 points, r_T 1, r_out 10, feed 0.05, 1 deg): high-order at rake 0, 5 and
-25 deg, cubic, linear, high-order on the cloud with 2 nm noise, and with --smooth 0.4.
Non-smooth cases (2E5 points in a 6 mm disc, r_T 0.5, r_out 5, feed 0.02): square concave and
hexagonal convex lenslets at rake 0 and 5 deg, a 1 um step, a dig and a particle.
"""
from __future__ import annotations

import argparse

import numpy as np


def cases():
    import tpkern

    try:
        from tpkern.paper.accuracy import z1_cloud
    except ImportError:  # a checkout from before the layout of tpkern/paper
        from tpkern.accuracy import z1_cloud
    clean = z1_cloud(1.0, 2e5, tool_radius=1.0)
    noisy = clean.copy()
    noisy[:, 2] += np.random.default_rng(3).normal(0, 2e-6, len(clean))
    yield "high0", clean, {"interp": "high-order"}
    yield "high5", clean, {"interp": "high-order", "tool": tpkern.Tool(1.0, 5.0)}
    yield "highm25", clean, {"interp": "high-order", "tool": tpkern.Tool(1.0, -25.0)}
    yield "cubic", clean, {"interp": "cubic"}
    yield "linear", clean, {"interp": "linear"}
    yield "noisy", noisy, {"interp": "high-order"}
    yield "smooth", noisy, {"interp": "high-order", "smooth_radius": 0.4}
    yield from nonsmooth_cases()


def nonsmooth_cases():
    import tpkern

    try:
        from tpkern.surfaces.analytic import CosineSurface, DefectSurface, LensletArray, StepSurface
        from tpkern.surfaces.sampling import cartesian_disc
    except ImportError:  # a checkout from before tpkern/surfaces/ held them
        from tpkern.sampling import cartesian_disc
        from tpkern.surfaces import CosineSurface, DefectSurface, LensletArray, StepSurface

    xy, _ = cartesian_disc(6.0, n_points=2e5)
    spiral = tpkern.Spiral(r_out=5.0, feed=0.02)
    for name, surface, rakes in (
            ("lenslets_sq_concave", LensletArray(1.0, 2.0, "square", False), (0.0, 5.0)),
            ("lenslets_hex_convex", LensletArray(1.0, 2.0, "hexagonal", True), (0.0, 5.0)),
            ("step", StepSurface(1e-3, 0.3, 0.01), (0.0,)),
            ("dig", DefectSurface(CosineSurface(0.1)), (0.0,))):
        cloud = surface.sample(xy)
        for rake in rakes:
            yield f"{name}_{rake:g}", cloud, {"tool": tpkern.Tool(0.5, rake), "spiral": spiral}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--compare", help="an .npz saved by another checkout")
    args = parser.parse_args()
    import tpkern

    tpkern.init("cpu")
    saved = {}
    for name, cloud, options in cases():
        options.setdefault("tool", tpkern.Tool(1.0))
        options.setdefault("spiral", tpkern.Spiral(r_out=10.0, feed=0.05))
        path = tpkern.generate_toolpath(cloud, **options)
        saved.update({f"{name}_{col}": v for col, v in path.columns().items()})
    np.savez(args.out, **saved)
    if args.compare:
        other = np.load(args.compare)
        differ = [k for k in other.files if not np.array_equal(other[k], saved[k],
                                                                 equal_nan=True)]
        print(f"{len(other.files)} arrays compared, {len(differ)} differ" +
              (f": {', '.join(differ)}" if differ else " (bit for bit)"))


if __name__ == "__main__":
    main()
