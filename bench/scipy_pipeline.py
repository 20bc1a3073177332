"""The seed's method as a user would write it with numpy and scipy: the baseline of the benchmarks.

cKDTree for the k_n neighbours, batched numpy.linalg.eigh for the normals, the rake-plane
offset in numpy, Delaunay + LinearNDInterpolator (scipy's griddata) for the spiral heights, and
numpy.savetxt for the CSV. Run it with OPENBLAS_NUM_THREADS=1: Delaunay's transform is many
times slower with a multi-threaded OpenBLAS here.

    python bench/scipy_pipeline.py CLOUD.npy OUT.csv [--r-out 10]
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def normals_scipy(points: np.ndarray, k: int = 5) -> np.ndarray:
    from scipy.spatial import cKDTree

    _, idx = cKDTree(points[:, :2]).query(points[:, :2], k=k, workers=-1)
    normals = np.empty_like(points)
    for start in range(0, len(points), 1 << 20):  # batches keep the (B, k, 3) temporaries small
        nb = points[idx[start:start + (1 << 20)]]
        d = nb - nb.mean(axis=1, keepdims=True)
        _, vec = np.linalg.eigh(np.einsum("nki,nkj->nij", d, d))
        n = vec[:, :, 0]
        normals[start:start + len(n)] = n * np.sign(n[:, 2:3])
    return normals


def tool_centers_numpy(points, normals, radius=1.0):
    theta = np.arctan2(points[:, 1], points[:, 0])
    n_t = np.column_stack([np.sin(theta), -np.cos(theta), np.zeros_like(theta)])  # beta = 0
    n_hat = normals - np.sum(normals * n_t, axis=1, keepdims=True) * n_t
    return points + radius * n_hat / np.linalg.norm(n_hat, axis=1, keepdims=True)


def spiral_numpy(r_out=10.0, feed=0.01, step=1.0):
    phi = np.arange(0.0, r_out / feed * 360.0 + step / 2, step)
    rho = r_out - feed * phi / 360.0
    theta = -np.deg2rad(phi)
    return phi, np.column_stack([rho * np.cos(theta), rho * np.sin(theta)])


def run(cloud_path: str, out_path: str, r_out: float = 10.0) -> dict:
    from scipy.interpolate import LinearNDInterpolator

    times = {}
    t = time.perf_counter()
    points = np.load(cloud_path)
    times["read"] = time.perf_counter() - t
    t = time.perf_counter()
    normals = normals_scipy(points)
    times["normals"] = time.perf_counter() - t
    t = time.perf_counter()
    centers = tool_centers_numpy(points, normals)
    times["offset"] = time.perf_counter() - t
    phi, xy = spiral_numpy(r_out)
    t = time.perf_counter()
    z = LinearNDInterpolator(centers[:, :2], centers[:, 2])(xy)
    times["interpolation"] = time.perf_counter() - t
    t = time.perf_counter()
    np.savetxt(out_path, np.column_stack([phi, xy, z]), delimiter=",", header="c,x,y,z",
               comments="")
    times["write"] = time.perf_counter() - t
    return times


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cloud")
    parser.add_argument("out")
    parser.add_argument("--r-out", type=float, default=10.0)
    args = parser.parse_args()
    print(run(args.cloud, args.out, args.r_out), file=sys.stderr)
