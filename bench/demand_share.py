"""What a tool path reads of its cloud: the share of tool centers its fits read, and whether a
mark (a dig) where no fit reads a center still changes the path.

    python bench/demand_share.py [--spacing 0.01] [--feed 0.05] [--tool-radius 0.5]

The cubic fits read each spiral point's 20 nearest tool centers; the envelope looks for marks
(folds, tears, sharp turns, rough fits) within r_T (1 + |sin beta|) + 4 spacings of every
spiral point, and its noise threshold and spacing are statistics of the whole cloud. A dig
placed where no fit reads a center shows what that means for computing only the fits' points.
"""
from __future__ import annotations

import argparse

import numpy as np


def main():
    import tpkern
    from tpkern.method import resolve_method
    from tpkern.method.cubic import cubic_weights
    from tpkern.surfaces.analytic import CosineSurface, DefectSurface
    from tpkern.surfaces.sampling import cartesian_disc

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing", type=float, default=0.01)
    parser.add_argument("--feed", type=float, default=0.05)
    parser.add_argument("--tool-radius", type=float, default=0.5)
    parser.add_argument("--dig-radius", type=float, default=0.08, help="mm")
    args = parser.parse_args()
    xy, _ = cartesian_disc(6.0, spacing=args.spacing)
    tool, spiral = tpkern.Tool(args.tool_radius), tpkern.Spiral(r_out=5.0, feed=args.feed)
    base = CosineSurface(0.3)
    clean = base.sample(xy)
    path = tpkern.generate_toolpath(clean, tool=tool, spiral=spiral)
    method = resolve_method("high-order")
    centers, _ = method.tool_centers(clean, method.surface_normals(clean), tool)
    read = np.zeros(len(clean), dtype=bool)
    read[cubic_weights(centers, np.column_stack([path.x, path.y])).index] = True
    print(f"{len(clean):,} points at {args.spacing * 1e3:g} um, {len(path.x):,} spiral points "
          f"(feed {args.feed} mm): the fits read {read.sum():,} tool centers "
          f"({read.mean():.1%})")
    # a dig none of whose points a fit reads, 1...4 mm from the axis
    from scipy.spatial import cKDTree

    rho = np.hypot(clean[:, 0], clean[:, 1])
    tree = cKDTree(clean[read, :2])
    candidates = clean[(rho > 1.0) & (rho < 4.0), :2]
    clear, _ = tree.query(candidates)
    at = candidates[np.argmax(clear)]
    radius = min(args.dig_radius, 0.9 * float(clear.max()))
    dug = DefectSurface(base, dig_at=tuple(at), dig_depth=1e-3, dig_radius=radius,
                        particle_at=(50.0, 50.0)).sample(xy)
    moved = np.flatnonzero(dug[:, 2] != clean[:, 2])
    other = tpkern.generate_toolpath(dug, tool=tool, spiral=spiral)
    rows = np.flatnonzero(other.z != path.z)
    fits = cubic_weights(centers, np.column_stack([path.x[rows], path.y[rows]])).index
    dug_centers, _ = method.tool_centers(dug, method.surface_normals(dug), tool)
    # rows whose fit reads the same 20 tool centers, to the bit, with and without the dig
    # (their points' normals untouched too): what changed them lies outside the fits
    same = (dug_centers[fits] == centers[fits]).all(axis=(1, 2))
    blind = same & ~np.isin(fits, moved).any(axis=1)
    far = np.hypot(path.x[rows] - at[0], path.y[rows] - at[1])
    print(f"a dig of radius {radius:.3f} mm at ({at[0]:.3f}, {at[1]:.3f}) mm moves "
          f"{moved.size} points, {read[moved].sum()} of them read by a fit; it changes "
          f"{rows.size} path rows "
          f"(max {np.abs(other.z - path.z).max() * 1e6:.2g} nm), {blind.sum()} of them rows "
          f"whose fit reads the very same tool centers, up to {far.max():.3f} mm from the dig")


if __name__ == "__main__":
    main()
