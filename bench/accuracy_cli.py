"""The issue's accuracy figures through the command line, on clouds made with numpy alone.

    python bench/accuracy_cli.py [--z1-points 1e6] [--z0-points 4e6]

z1 b = 3 (seed Test B, inverse offset of a disc-12 grid) and z0 alpha = 10 deg (rho >= 0.5 mm),
each written as .npy, run through ``tpkern toolpath`` and compared with the exact path; then the
mean normal angle error of z1 b = 3 in r <= 10 (k_n = 5, complete stencils) beside a faithful
numpy implementation (cKDTree + eigh) on the same cloud.
"""
from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def disc_grid(n_points, radius):
    h = math.sqrt(math.pi * radius ** 2 / n_points)
    m = int(radius / h)
    x, y = np.meshgrid(np.arange(-m, m + 1) * h, np.arange(-m, m + 1) * h)
    keep = x ** 2 + y ** 2 <= radius ** 2
    return x[keep], y[keep], h


def z1_test_b(b, n, r_tool=1.0):
    x, y, _ = disc_grid(n, 12.0)
    k = math.pi / 8
    fx = -b * k * np.sin(k * x) * np.cos(k * y)
    fy = -b * k * np.cos(k * x) * np.sin(k * y)
    rho = np.hypot(x, y)
    safe = np.where(rho > 0, rho, 1.0)
    ux, uy = np.where(rho > 0, x / safe, 1.0), np.where(rho > 0, y / safe, 0.0)
    radial = -(fx * ux + fy * uy)
    norm = np.hypot(radial, 1.0)
    return np.column_stack([x - r_tool * radial / norm * ux, y - r_tool * radial / norm * uy,
                            b * np.cos(k * x) * np.cos(k * y) - r_tool / norm])


def run_cli(points, tmp, name):
    np.save(Path(tmp) / f"{name}.npy", points)
    out = Path(tmp) / f"{name}.csv"
    subprocess.run([sys.executable, "-m", "tpkern_cli", "toolpath", str(Path(tmp) / f"{name}.npy"),
                    "-o", str(out), "--r-out", "10", "--interp", "linear", "--quiet"],
                   check=True)
    t = np.loadtxt(out, delimiter=",", skiprows=2)  # the record line, the header
    return t[:, 1], t[:, 2], t[:, 3]


def report(label, e_nm):
    print(f"{label}: e_max {e_nm.max():.4f} nm, e_mean {e_nm.mean():.4f} nm, "
          f"sigma {e_nm.std():.4f} nm ({e_nm.size} points)")


def normal_angle_errors(n_points=4e6, b=3.0, k=5):
    from scipy.spatial import cKDTree

    import tpkern

    x, y, h = disc_grid(n_points, 10.0)
    kz = math.pi / 8
    pts = np.column_stack([x, y, b * np.cos(kz * x) * np.cos(kz * y)])
    exact = tpkern.surfaces.analytic.CosineSurface(b).normal(x, y)
    ours = tpkern.estimate_normals(pts, k)
    _, idx = cKDTree(pts[:, :2]).query(pts[:, :2], k=k)
    nb = pts[idx]
    d = nb - nb.mean(axis=1, keepdims=True)
    _, vec = np.linalg.eigh(np.einsum("nki,nkj->nij", d, d))
    faithful = vec[:, :, 0] * np.sign(vec[:, 2:3, 0])
    r2 = 100.0 * (1 + 1e-12)
    complete = ((x + h) ** 2 + y ** 2 <= r2) & ((x - h) ** 2 + y ** 2 <= r2) & \
               (x ** 2 + (y + h) ** 2 <= r2) & (x ** 2 + (y - h) ** 2 <= r2)

    def angle(n):
        return np.degrees(np.arccos(np.clip(np.sum(n * exact, axis=1), -1, 1)))

    a_ours, a_faith = angle(ours), angle(faithful)
    print(f"normals z1 b={b:g}, {len(pts):,} points in r <= 10, k_n = {k}: mean angle error "
          f"tpkern {a_ours[complete].mean():.4e} deg, "
          f"faithful numpy {a_faith[complete].mean():.4e} deg "
          f"(complete stencils; with the rim {a_ours.mean():.4e} / {a_faith.mean():.4e}); "
          f"seed Table 1: 4.1599e-05 deg")


def spiral_probe_normals(dr=0.0087, b=3.0):
    """Seed Table 1's spiral rows: scan of z1 in r <= 10, dr = ds = 8.7 um, 10 deg at most."""
    import tpkern
    from tpkern.io.resample import resample_to_grid
    from tpkern.method.scan import triangulation_normals
    from tpkern.surfaces.sampling import spiral_scan

    surface = tpkern.surfaces.analytic.CosineSurface(b)
    pts = surface.sample(spiral_scan(10.0, dr, dr))

    def mean_angle(points, normals):
        exact = surface.normal(points[:, 0], points[:, 1])
        return np.degrees(np.arccos(np.clip(np.sum(normals * exact, axis=1), -1, 1))).mean()

    tri = mean_angle(pts, triangulation_normals(pts))
    grid = resample_to_grid(pts, dr)
    res = mean_angle(grid.points, tpkern.estimate_normals(grid.points, 13))
    print(f"spiral probe z1 b={b:g}, {len(pts):,} scan points: triangulation-weighted "
          f"{tri:.4e} deg (seed 3.2871e-03); resampled to {len(grid):,} grid points, k_n = 13: "
          f"{res:.4e} deg (seed 1.5988e-03)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--z1-points", type=float, default=1e6)
    parser.add_argument("--z0-points", type=float, default=4e6)
    parser.add_argument("--normal-points", type=float, default=4e6)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        x, y, z = run_cli(z1_test_b(3.0, args.z1_points), tmp, "z1")
        exact = 3.0 * np.cos(math.pi * x / 8) * np.cos(math.pi * y / 8)
        report(f"z1 b=3, {args.z1_points:g} points, linear (seed 1E6: 52.27 / 17.77 nm)",
               np.abs(z - exact) * 1e6)
        gx, gy, _ = disc_grid(args.z0_points, 12.0)
        a = math.tan(math.radians(10.0))
        x, y, z = run_cli(np.column_stack([gx, gy, a * gx]), tmp, "z0")
        r2 = x * x + y * y
        exact = a * x + np.sqrt(1 + a * a * np.where(r2 > 0, x * x / np.where(r2 > 0, r2, 1), 1))
        report(f"z0 alpha=10, {args.z0_points:g} points, rho >= 0.5 mm "
               "(seed 4E6: 3.9002 / 0.0390 nm)",
               (np.abs(z - exact) * 1e6)[r2 >= 0.25])
    normal_angle_errors(args.normal_points)
    spiral_probe_normals()


if __name__ == "__main__":
    main()
