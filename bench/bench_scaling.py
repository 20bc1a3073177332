"""Scaling of the tiled tool path: time per point and peak memory from 1E6 to 1E8 points.

Each size is z1 b = 1 (z = cos(pi x / 8) cos(pi y / 8)) on an n x n height map over the
square [-10, 10]^2 mm with the nodes outside r = 10 mm left empty (NaN, an interferometer's
aperture), written as a chunked store. Each run is a separate `tpkern toolpath` process that
writes a Power PMAC program; its peak resident memory is the child's ru_maxrss. The in-memory
path (`--in-memory`) runs beside it where it fits, as the baseline a user has without tiles.

    python bench/bench_scaling.py --sizes 1000 2000 4000 10000 [--interp linear] [--keep DIR]
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tpkern.io.chunked import write_height_map
from tpkern.surfaces.analytic import CosineSurface
from tpkern.types import GridInfo

TOOL = ["--tool-radius", "1.0", "--feed", "0.01", "--dialect", "power-pmac", "-q"]


def make_store(path: Path, n: int, chunk: int = 1024) -> int:
    """z1 b = 1 on an n x n map over [-10, 10]^2 mm, NaN outside r = 10 mm; valid points."""
    h = 20.0 / (n - 1)
    x = -10.0 + np.arange(n) * h
    surface = CosineSurface(1.0)

    def rows():
        for i in range(0, n, 256):
            yy = x[i:i + 256, None]
            z = surface.height(x[None, :], yy)
            z[x[None, :] ** 2 + yy ** 2 > 100.0] = np.nan
            yield z

    return write_height_map(path, rows(), GridInfo((-10.0, -10.0), (h, h), (n, n)), chunk=chunk)


def run(args: list[str]) -> tuple[float, float]:
    """Seconds and the child's peak RSS (GB) of one tpkern process."""
    t = time.perf_counter()
    child = subprocess.Popen([sys.executable, "-m", "tpkern_cli", "toolpath", *args])
    _, status, usage = os.wait4(child.pid, 0)  # this child's own rusage
    seconds = time.perf_counter() - t
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode:
        raise SystemExit(f"tpkern {' '.join(args)} failed ({child.returncode})")
    return seconds, usage.ru_maxrss / 1e6  # kB -> GB


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 2000, 4000, 10000],
                        help="grid nodes a side (n x n nodes, about 0.785 n^2 points)")
    parser.add_argument("--memory-limit", default="2GB")
    parser.add_argument("--in-memory-max", type=int, default=4000,
                        help="largest n also run in memory")
    parser.add_argument("--keep", type=Path, help="folder to keep the stores in")
    parser.add_argument("--interp", default="high-order", help="tpkern toolpath --interp")
    args = parser.parse_args()
    tool = [*TOOL, "--interp", args.interp]
    folder = args.keep or Path(tempfile.mkdtemp(prefix="tpkern-scaling-"))
    folder.mkdir(parents=True, exist_ok=True)
    # warm Taichi's kernel cache, so that no timed run compiles
    warm = folder / "warm.zarr"
    make_store(warm, 200)
    for mode in ("--tiled", "--in-memory"):
        run([str(warm), "-o", str(folder / "warm.pmc"), mode, *tool])
    shutil.rmtree(warm)
    print("| grid | points | store write | tiled: time | per point | peak RSS | "
          "in memory: time | per point | peak RSS | tiled / in-memory per point |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in sorted(args.sizes):
        store = folder / f"z1_b1_{n}.zarr"
        t = time.perf_counter()
        points = make_store(store, n) if not store.exists() else None
        written = time.perf_counter() - t
        if points is None:
            from tpkern.io.chunked import open_chunked

            points = open_chunked(store).points_valid
        tiled_s, tiled_gb = run([str(store), "-o", str(folder / f"tiled_{n}.pmc"), "--tiled",
                                 "--memory-limit", args.memory_limit, *tool])
        wrote = f"{written:.1f} s" if written > 0.05 or not args.keep else "(kept)"
        line = (f"| {n} x {n} | {points:.3g} | {wrote} | {tiled_s:.1f} s | "
                f"{tiled_s / points * 1e6:.3f} µs | {tiled_gb:.2f} GB |")
        if n <= args.in_memory_max:
            mem_s, mem_gb = run([str(store), "-o", str(folder / f"memory_{n}.pmc"),
                                 "--in-memory", *tool])
            same = (folder / f"tiled_{n}.pmc").read_bytes() == \
                (folder / f"memory_{n}.pmc").read_bytes()
            line += (f" {mem_s:.1f} s | {mem_s / points * 1e6:.3f} µs | {mem_gb:.2f} GB | "
                     f"{(tiled_s / points) / (mem_s / points):.2f}"
                     f"{'' if same else ' (programs DIFFER)'} |")
        else:
            line += " — | — | — | — |"
        print(line, flush=True)
        for f in folder.glob(f"*_{n}.pmc"):
            f.unlink()
        if not args.keep:
            shutil.rmtree(store)
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
