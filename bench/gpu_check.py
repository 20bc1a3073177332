"""Every kernel on one arch against another: the same results (1e-12 mm), and the times.

Each arch runs in a child process of its own (Taichi starts once per process). Both compute
the same steps on the same z1 cloud (b = 1, with the seed's r_T and a lenslet array for the
kinks' kernels), at the first size for the comparison and at every size for the times:

    python bench/gpu_check.py                       # cuda against cpu, 1E6 / 4E6 / 16E6
    python bench/gpu_check.py --arch cpu --sizes 1e5   # a dry run of the script itself

Columns: the largest difference (mm; index arrays: how many differ), then the best of 2 times
on each arch and their ratio. A GPU's times include the copies to and from the device (the
library's ndarray arguments), as a user would see them.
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

STEPS = ("knn", "plane_normals", "quadratic_normals", "tool_centers", "spiral",
         "linear_weights", "cubic_heights", "contact", "smoothing", "rough", "cut", "folds",
         "flank_fits", "envelope")


def clouds(n: float):
    from tpkern.paper.accuracy import z1_cloud
    from tpkern.surfaces.analytic import LensletArray
    from tpkern.surfaces.sampling import cartesian_disc

    xy, _ = cartesian_disc(6.0, n_points=n)
    return z1_cloud(1.0, n), LensletArray(1.0, 2.0, "square", True).sample(xy)


def run_steps(n: float) -> tuple[dict, dict]:
    """The results and seconds of every step at size n (each step's best of 2 runs)."""
    import tpkern
    from tpkern.correction.simulate import simulate_cut
    from tpkern.method.contact import global_contact_heights
    from tpkern.method.cubic import cubic_weights, fitted_heights
    from tpkern.method.envelope import FlankFits, envelope_heights
    from tpkern.method.folds import find_folds, rough_points
    from tpkern.method.linear import linear_weights
    from tpkern.method.neighbours import build_cell_index, nearest_neighbours, typical_spacing
    from tpkern.method.normals import estimate_normals, quadratic_fit_normals
    from tpkern.method.smoothing import smooth_heights
    from tpkern.method.spiral import spiral_points
    from tpkern.method.tool_center import tool_center_cloud

    points, lenslets = clouds(n)
    tool = tpkern.Tool(1.0)
    spiral = tpkern.Spiral(r_out=5.0, feed=0.05)
    out, seconds, keep = {}, {}, {}

    def step(name, call):
        best = np.inf
        for _ in range(2):
            t = time.perf_counter()
            result = call()
            best = min(best, time.perf_counter() - t)
        seconds[name] = best
        keep[name] = result
        for i, part in enumerate(result if isinstance(result, tuple) else (result,)):
            if isinstance(part, np.ndarray):
                out[f"{name}_{i}"] = part
        return result

    index = build_cell_index(points)
    step("knn", lambda: nearest_neighbours(points, 9, index=index)[0])
    step("plane_normals", lambda: estimate_normals(points, 5, index=index))
    normals = step("quadratic_normals", lambda: quadratic_fit_normals(points, index=index))
    centers = step("tool_centers", lambda: tool_center_cloud(points, normals, tool))
    c, xy = step("spiral", lambda: spiral_points(spiral))
    step("linear_weights", lambda: linear_weights(centers, xy).weight)
    step("cubic_heights",
         lambda: fitted_heights(cubic_weights(centers, xy), centers, points, xy, tool))
    near_axis = xy[np.hypot(xy[:, 0], xy[:, 1]) < 0.5][:5000]
    step("contact", lambda: global_contact_heights(points, normals, near_axis, tool,
                                                   index=index))
    few = points[np.hypot(points[:, 0], points[:, 1]) < 2.0]
    # 0.2 mm is 9.4 spacings at 1E6; a coarser dry run (1E5) needs a wider disc for its fits
    radius = max(0.2, 9 * typical_spacing(points))
    step("smoothing", lambda: smooth_heights(few, radius))
    noisy = points.copy()
    noisy[:, 2] += np.random.default_rng(2).normal(0.0, 2e-6, len(points))  # 2 nm
    noisy_index, roughness = build_cell_index(noisy), np.empty(len(noisy))
    quadratic_fit_normals(noisy, index=noisy_index, residual=roughness)
    step("rough", lambda: rough_points(noisy, roughness, noisy_index).astype(np.int8))
    path = tpkern.generate_toolpath(points, tool=tool, spiral=spiral, interp="linear")
    step("cut", lambda: simulate_cut(path, points[::50, :2]))
    lens_index = build_cell_index(lenslets)
    lens_normals = quadratic_fit_normals(lenslets, index=lens_index)
    lens_tool = tpkern.Tool(0.5)
    lens_centers = tool_center_cloud(lenslets, lens_normals, lens_tool)
    step("folds", lambda: find_folds(lenslets, lens_normals, lens_centers, lens_tool,
                                     index=lens_index).any.astype(np.int8))
    fits = step("flank_fits", lambda: FlankFits.of(lenslets, lens_index))
    out["flank_fits_0"], out["flank_fits_1"] = fits.jets, fits.labels
    query = xy[::10]
    step("envelope", lambda: envelope_heights(fits, query, lens_tool).z)
    return out, seconds


def child(arch: str, sizes: list, out: str) -> None:
    import tpkern

    tpkern.init(arch)
    results, timings = None, {}
    for n in sizes:
        values, seconds = run_steps(n)
        results = results or values
        timings[str(n)] = seconds
    np.savez(out, **results)
    Path(out + ".json").write_text(json.dumps(timings))


def difference(a: np.ndarray, b: np.ndarray) -> str:
    if a.shape != b.shape:
        return f"shapes {a.shape} / {b.shape}"
    if a.dtype.kind in "iub":
        return f"{int((a != b).sum())} differ"
    same = (a == b) | (np.isnan(a) & np.isnan(b))  # inf beyond the path's reach, NaN alike
    with np.errstate(invalid="ignore"):
        gap = np.where(same, 0.0, np.abs(a - b))
    return f"{np.nanmax(gap):.2e}" + ("" if np.isfinite(gap).all() else " (non-finite)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arch", default="cuda", help="the arch checked (default cuda)")
    parser.add_argument("--baseline", default="cpu", help="the arch it is checked against")
    parser.add_argument("--sizes", type=float, nargs="+", default=[1e6, 4e6, 16e6])
    parser.add_argument("--child", nargs=2, metavar=("ARCH", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], args.sizes, args.child[1])
        return
    saved = []
    with tempfile.TemporaryDirectory() as folder:
        for turn, arch in enumerate((args.baseline, args.arch)):
            out = str(Path(folder) / f"{turn}-{arch}.npz")
            sizes = [str(s) for s in args.sizes]
            done = subprocess.run([sys.executable, __file__, "--child", arch, out,
                                   "--sizes", *sizes])
            if done.returncode:
                sys.exit(f"the {arch} run failed (exit {done.returncode})")
            saved.append((dict(np.load(out)), json.loads(Path(out + ".json").read_text())))
    (base, base_t), (other, other_t) = saved
    print(f"# {args.arch} against {args.baseline}; results at {args.sizes[0]:g} points")
    head = " | ".join(f"{n:g}: {args.baseline} s / {args.arch} s / ratio" for n in args.sizes)
    print(f"| step | largest difference | {head} |")
    print("|---|---|" + "---|" * len(args.sizes))
    for name in STEPS:
        diffs = [difference(base[k], other[k]) for k in sorted(base) if k.startswith(name + "_")]
        cells = []
        for n in args.sizes:
            a, b = base_t[str(n)][name], other_t[str(n)][name]
            cells.append(f"{a:.3f} / {b:.3f} / {a / b:.1f}x")
        print(f"| {name} | {', '.join(diffs) or '-'} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
