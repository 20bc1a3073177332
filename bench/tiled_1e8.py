"""The dense-map tiled run, timed in fresh processes next to another checkout, and its path
against the exact one.

Runs `tpkern toolpath STORE --tool-radius 1 --feed 0.01 --tiled --memory-limit 2GB
--r-out 9.5 --angle-step 1` (issue 41's command) once per round in a fresh process for
this checkout and, with ``--baseline DIR``, for the checkout in DIR (its package root on
PYTHONPATH), alternating, and prints wall time and peak RSS of each. With ``--exact`` the
path (written as CSV) is compared with the exact tool-center height of z1 b = 1
(:func:`tpkern.testing.reference.exact_envelope_height`) at every spiral point: e_max in nm,
and how many are NaN. The store is bench_scaling.py's (`--keep DIR` keeps it):

    python bench/bench_scaling.py --sizes 10000 --keep /tmp/scale
    python bench/tiled_1e8.py /tmp/scale/z1_10000.zarr --baseline ../old --rounds 2 --exact
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ARGS = ["--tool-radius", "1", "--feed", "0.01", "--tiled", "--memory-limit", "2GB",
        "--r-out", "9.5", "--angle-step", "1", "-q"]


def run(store: Path, out: Path, root: Path | None, dialect: bool) -> tuple[float, float]:
    """Wall seconds and peak RSS (GB) of one fresh `tpkern toolpath` process."""
    env = dict(os.environ)
    if root is not None:
        env["PYTHONPATH"] = str(root.resolve())
    extra = ["--dialect", "power-pmac"] if dialect else []
    start = time.perf_counter()
    # run from the output's folder: `python -m` puts the working folder first on the path
    child = subprocess.Popen([sys.executable, "-m", "tpkern_cli", "toolpath",
                              str(store.resolve()), "-o", str(out), *ARGS, *extra], env=env,
                             cwd=out.parent)
    _, status, usage = os.wait4(child.pid, 0)  # this child's own peak, not all children's
    wall = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode:
        raise SystemExit(f"toolpath failed ({child.returncode})")
    return wall, usage.ru_maxrss / 1e6


def exact_error_nm(path_csv: Path) -> tuple[float, int]:
    """e_max (nm) of the path's tool-center heights against z1 b = 1's exact ones, and how
    many are NaN."""
    from tpkern.surfaces.analytic import CosineSurface
    from tpkern.testing.reference import exact_envelope_height

    rows = np.loadtxt(path_csv, delimiter=",", skiprows=2)
    xy, z = rows[:, 1:3], rows[:, 3]
    exact = exact_envelope_height(CosineSurface(1.0), xy, 1.0)
    return float(np.nanmax(np.abs(z - exact)) * 1e6), int(np.isnan(z).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("store", type=Path)
    parser.add_argument("--baseline", type=Path, help="another checkout's root, run alternately")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--exact", action="store_true", help="e_max against the exact path")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        print("| round | code | wall | peak RSS |")
        print("|---|---|---|---|")
        for k in range(args.rounds):
            for name, root in (("this", None), ("baseline", args.baseline)):
                if name == "baseline" and root is None:
                    continue
                wall, peak = run(args.store, out / f"{name}{k}.pmc", root, dialect=True)
                print(f"| {k + 1} | {name} | {wall:.1f} s | {peak:.2f} GB |", flush=True)
        if args.exact:
            run(args.store, out / "path.csv", None, dialect=False)
            e_max, nan = exact_error_nm(out / "path.csv")
            print(f"e_max against the exact path: {e_max:.4f} nm; NaN heights: {nan}")


if __name__ == "__main__":
    main()
