"""Speed of tpkern beside the baselines a user would pick, measured in the same run.

Normals (k_n = 5): tpkern's Taichi kernels vs scipy (cKDTree + batched numpy eigh) vs Open3D's
``estimate_normals`` (KNN 5), when installed. Whole process: ``tpkern toolpath`` (start-up,
read .npy, normals, offsets, spiral at 1 deg, linear interpolation, write CSV) vs the scipy
pipeline of ``bench/scipy_pipeline.py`` (cKDTree, eigh, Delaunay + LinearNDInterpolator,
numpy.savetxt) run with OPENBLAS_NUM_THREADS=1, its fastest setting here. tpkern's process
keeps its compiled bytecode, as an installed package does (:func:`installed_env`; the
baseline reads site-packages' own). ``--interp high-order`` times the default mode's process
instead (against the same linear baseline).

    python bench/bench_pipeline.py --sizes 1e6 4e6 16e6 [--skip-scipy-path-above 4e6]

Clouds: the seed's z1 (b = 3) Test B cloud in the 12 mm disc.
"""
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def best_of(fn, repeats=2):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def wall(cmd, env=None):
    t = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return time.perf_counter() - t


def installed_env(pycache: Path) -> dict:
    """A process environment that keeps compiled bytecode as an installed package has it
    (pip writes it at install; PYTHONDONTWRITEBYTECODE, where set, would make every process
    compile the project's modules again: 0.3-0.4 s of its imports here), in ``pycache``,
    not in the source tree."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return dict(env, PYTHONPYCACHEPREFIX=str(pycache))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=float, nargs="+", default=[1e6, 4e6, 16e6])
    parser.add_argument("--skip-scipy-path-above", type=float, default=4e6,
                        help="largest size for the scipy whole-path baseline (Delaunay of 16E6 "
                             "points takes minutes and ~14 GB)")
    parser.add_argument("--interp", default="linear",
                        help="the tpkern process's mode (linear, the baseline's; high-order, "
                             "the default)")
    parser.add_argument("--repeats", type=int, default=2, help="best of this many runs")
    args = parser.parse_args()

    from scipy_pipeline import normals_scipy

    import tpkern
    from tpkern.paper.accuracy import z1_cloud

    try:
        import open3d as o3d
    except Exception:  # not installed, or libusb missing
        o3d = None
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}, numpy {np.__version__}, tpkern "
          f"{tpkern.__version__}, open3d {o3d.__version__ if o3d else 'not installed'}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            pts = z1_cloud(3.0, n)
            tpkern.estimate_normals(pts[:1000])  # compile or load the kernels once
            cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)) if o3d else None
            t_tp = t_o3 = float("inf")
            for _ in range(args.repeats):  # alternating: the machine's drift hits both
                t_tp = min(t_tp, best_of(lambda: tpkern.estimate_normals(pts, 5), 1))
                if cloud is not None:
                    t_o3 = min(t_o3, best_of(lambda: cloud.estimate_normals(
                        o3d.geometry.KDTreeSearchParamKNN(5)), 1))
            t_o3 = t_o3 if cloud is not None else float("nan")
            t_sp = best_of(lambda: normals_scipy(pts, 5), 1)
            cloud_path = Path(tmp) / "cloud.npy"
            np.save(cloud_path, pts)
            tp_cmd = [sys.executable, "-m", "tpkern_cli", "toolpath", str(cloud_path), "-o",
                      str(Path(tmp) / "tp.csv"), "--r-out", "10", "--interp", args.interp,
                      "--quiet"]
            env = installed_env(Path(tmp) / "pycache")
            wall(tp_cmd, env)  # warm the kernel cache and the bytecode
            t_path = min(wall(tp_cmd, env) for _ in range(args.repeats))
            t_scipy_path = float("nan")
            if n <= args.skip_scipy_path_above:
                env = dict(os.environ, OPENBLAS_NUM_THREADS="1")  # site-packages' own bytecode
                t_scipy_path = wall([sys.executable, str(HERE / "scipy_pipeline.py"),
                                     str(cloud_path), str(Path(tmp) / "sp.csv")], env=env)
            rows.append((len(pts), t_tp, t_sp, t_o3, t_path, t_scipy_path))
            print_row(rows[-1])
    return rows


def print_row(r):
    n, t_tp, t_sp, t_o3, t_path, t_sp_path = r
    print(f"N {n:>10,} | normals: tpkern {t_tp:6.2f} s, scipy {t_sp:6.2f} s ({t_sp / t_tp:5.1f}x), "
          f"open3d {t_o3:6.2f} s ({t_o3 / t_tp:5.1f}x) | whole toolpath: tpkern {t_path:6.2f} s, "
          f"scipy {t_sp_path:7.2f} s ({t_sp_path / t_path:5.1f}x)", flush=True)


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    main()
