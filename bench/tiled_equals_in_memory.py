"""The 4E6-point check: the same cloud in 16+ tiles gives the in-memory tool path.

z1 b = 1 on a 2255 x 2255 height map over [-10, 10]^2 mm (3.99E6 points in r <= 10 mm) in
512 x 512 chunks; one tile per chunk (25 tiles), against the in-memory path of the same store.
Prints the largest difference of every column in mm, for each interpolation asked for.
With --lenslets, square concave (or --hexagonal convex) lenslets of pitch 1 mm on a
1129 x 1129 map over [-6, 6]^2 (1E6 points in r <= 6 mm, the non-smooth bench's sampling),
r_T 0.5 mm, r_out 5 mm, in 256 x 256 chunks (25 tiles): the envelope in tiles.

    python bench/tiled_equals_in_memory.py [--n 2255] [--chunk 512] [--interp high-order linear]
        [--rake-angle 0]
    python bench/tiled_equals_in_memory.py --lenslets [--hexagonal] [--rake-angle 5]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_scaling import make_store  # the same z1 b = 1 height map

import tpkern
from tpkern.io import read_cloud, read_toolpath
from tpkern.pipeline.tiled import generate_toolpath_tiled
from tpkern.types import Spiral, Tool


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2255)
    parser.add_argument("--chunk", type=int, default=512)
    parser.add_argument("--interp", nargs="+", default=["high-order", "linear"])
    parser.add_argument("--rake-angle", type=float, default=0.0)
    parser.add_argument("--lenslets", action="store_true")
    parser.add_argument("--hexagonal", action="store_true", help="hexagonal convex lenslets")
    args = parser.parse_args()
    if args.lenslets:
        args.interp = ["high-order"]
    for interp in args.interp:
        compare(args, interp)


def compare(args, interp: str) -> None:
    tool, spiral = Tool(radius=1.0, rake_angle=args.rake_angle), Spiral(feed=0.01)
    if args.lenslets:
        tool, spiral = Tool(0.5, args.rake_angle), Spiral(r_out=5.0, feed=0.01)
    with tempfile.TemporaryDirectory() as folder:
        store = Path(folder) / "cloud.zarr"
        points = (lenslet_store(store, args.hexagonal) if args.lenslets
                  else make_store(store, args.n, chunk=args.chunk))
        t = time.perf_counter()
        summary = generate_toolpath_tiled(store, Path(folder) / "tiled.zarr", tool=tool,
                                          spiral=spiral, tile_units=1, interp=interp)
        tiled_s = time.perf_counter() - t
        t = time.perf_counter()
        whole = tpkern.generate_toolpath(read_cloud(store), tool=tool, spiral=spiral,
                                         interp=interp)
        whole_s = time.perf_counter() - t
        tiled = read_toolpath(Path(folder) / "tiled.zarr")
    tiles = summary.stats.tiles["tiles"]
    print(f"{interp}, rake {args.rake_angle:g} deg: {points:,} points, tiles {tiles[0]} "
          "(normals) and "
          f"{tiles[1]} (heights); {len(tiled):,} spiral points; "
          f"tiled {tiled_s:.1f} s, in memory {whole_s:.1f} s")
    for name in ("c", "x", "y", "z", "X", "Z", "cx", "cy", "cz"):
        diff = np.max(np.abs(getattr(tiled, name) - getattr(whole, name)))
        same = np.array_equal(getattr(tiled, name), getattr(whole, name))
        print(f"  max |tiled - in memory| {name:>2}: {diff:.3e} mm"
              f"{' (bit for bit)' if same else ''}")
    if whole.stats.folds:
        keys = [k for k in whole.stats.folds if k != "first_xy_mm"]
        differ = [k for k in keys if summary.stats.folds.get(k) != whole.stats.folds[k]]
        print(f"  fold and envelope counts: {len(keys) - len(differ)} of {len(keys)} equal"
              f"{': ' + ', '.join(differ) if differ else ''}; envelope points "
              f"{whole.stats.folds.get('envelope_points', 0):,}, flanks "
              f"{whole.stats.folds.get('flanks', 0)}")


def lenslet_store(path: Path, hexagonal: bool, n: int = 1129, chunk: int = 256) -> int:
    """Lenslets of pitch 1 mm on an n x n map over [-6, 6]^2, NaN outside r = 6 mm."""
    from tpkern.io.chunked import write_height_map
    from tpkern.surfaces.analytic import LensletArray
    from tpkern.types import GridInfo

    surface = LensletArray(1.0, 2.0, "hexagonal" if hexagonal else "square", hexagonal)
    h = 12.0 / (n - 1)
    x = -6.0 + np.arange(n) * h

    def rows():
        for i in range(0, n, 256):
            yy, xx = np.meshgrid(x[i:i + 256], x, indexing="ij")
            z = surface.height(xx, yy)
            z[np.hypot(xx, yy) > 6.0] = np.nan
            yield z

    return write_height_map(path, rows(), GridInfo((-6.0, -6.0), (h, h), (n, n)), chunk=chunk)


if __name__ == "__main__":
    main()
