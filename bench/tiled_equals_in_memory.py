"""The 4E6-point check: the same cloud in 16+ tiles gives the in-memory tool path.

z1 b = 1 on a 2255 x 2255 height map over [-10, 10]^2 mm (3.99E6 points in r <= 10 mm) in
512 x 512 chunks; one tile per chunk (25 tiles), against the in-memory path of the same store.
Prints the largest difference of every column in mm, for each interpolation asked for.

    python bench/tiled_equals_in_memory.py [--n 2255] [--chunk 512] [--interp high-order linear]
        [--rake-angle 0]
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
    args = parser.parse_args()
    for interp in args.interp:
        compare(args, interp)


def compare(args, interp: str) -> None:
    tool, spiral = Tool(radius=1.0, rake_angle=args.rake_angle), Spiral(feed=0.01)
    with tempfile.TemporaryDirectory() as folder:
        store = Path(folder) / "z1.zarr"
        points = make_store(store, args.n, chunk=args.chunk)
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
        print(f"  max |tiled - in memory| {name:>2}: {diff:.3e} mm")


if __name__ == "__main__":
    main()
