"""The order a file lists its points in: normals and the default path of one cloud in three.

A height map comes row by row, an on-machine probe scan turn by turn, an export from CAD or a
merged measurement in any order. tpkern's per-point kernels walk the cloud in its cell
order (whatever the file's), and the envelope's and the cubic fits' queries go in Z-order,
so a search finds the cells its predecessor read still in the cache. The same 1E6-point z1
cloud (b = 3, the seed's disc of radius 12 mm) in grid order, in a spiral scan's order (ring
by ring, by angle) and shuffled: tpkern's normals (k_n = 5) beside Open3D's
``estimate_normals`` (KNN 5) on the same points, best of ``--repeats`` alternating runs, and
tpkern's default path (r_T 1, feed 0.01 mm, 1 deg, r_out 10 mm).

    python bench/cloud_order.py [--points 1e6] [--repeats 3]
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def seconds(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def orders(points: np.ndarray, spacing: float) -> dict:
    """Row indices of the grid's order, a spiral scan's (ring of one spacing by ring, by angle
    in each) and a shuffle (seeded)."""
    rho = np.hypot(points[:, 0], points[:, 1])
    theta = np.arctan2(points[:, 1], points[:, 0])
    return {"grid": np.arange(len(points)),
            "spiral scan": np.lexsort((theta, np.floor(rho / spacing))),
            "shuffled": np.random.default_rng(1).permutation(len(points))}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=float, default=1e6)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    import tpkern
    from tpkern.paper.accuracy import z1_cloud

    try:
        import open3d as o3d
    except Exception:  # not installed, or libusb missing
        o3d = None
    tpkern.init("cpu")
    cloud = z1_cloud(3.0, args.points)
    spacing = float(np.sqrt(np.ptp(cloud[:, 0]) * np.ptp(cloud[:, 1]) / len(cloud)))
    tool, spiral = tpkern.Tool(1.0), tpkern.Spiral(r_out=10.0, feed=0.01)
    print(f"# {len(cloud):,} points, open3d {o3d.__version__ if o3d else 'not installed'}")
    print("| order | tpkern normals s | Open3D normals s | ratio | tpkern default path s |")
    print("|---|---|---|---|---|")
    for name, rows in orders(cloud, spacing).items():
        pts = np.ascontiguousarray(cloud[rows])
        tpkern.estimate_normals(pts, 5)  # the kernels loaded, the pages touched
        o3d_cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)) if o3d else None
        ours = theirs = path = float("inf")
        for _ in range(args.repeats):  # alternating: the machine's drift hits both
            ours = min(ours, seconds(lambda: tpkern.estimate_normals(pts, 5)))
            if o3d_cloud is not None:
                theirs = min(theirs, seconds(lambda: o3d_cloud.estimate_normals(
                    o3d.geometry.KDTreeSearchParamKNN(5))))
            path = min(path, seconds(lambda: tpkern.generate_toolpath(pts, tool=tool,
                                                                      spiral=spiral)))
        theirs = theirs if o3d_cloud is not None else float("nan")
        print(f"| {name} | {ours:.3f} | {theirs:.3f} | {theirs / ours:.1f}x | {path:.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
