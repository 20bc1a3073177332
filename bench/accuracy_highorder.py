"""Cubic and high-order accuracy: the seed's z1 and Halton cases, and held-out surfaces.

    python bench/accuracy_highorder.py [--points 1e6] [--cubic-points 1e6 4e6] [--skip-held-out]

First the baseline a user would reach for, scipy's Clough-Tocher interpolant of the same
tool centers, timed beside tpkern's whole high-order path on the same spiral.

Every e_max is over the whole spiral, r_out = the covered radius (disc-12 convention) for z1,
or 9 mm inside a 10 mm disc for the held-out surfaces, whose exact path is the envelope
solution of :func:`tpkern.testing.reference.exact_envelope_height` (a 1-D maximisation on
the analytic surface, independent of the method).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import tpkern
from tpkern.paper.accuracy import path_errors, z1_cloud
from tpkern.surfaces.analytic import (
    CosineSurface,
    EvenAsphere,
    OffAxis,
    XYPolynomial,
    inverse_offset,
)
from tpkern.surfaces.sampling import cartesian_disc, halton_disc
from tpkern.testing.reference import exact_envelope_height

HELD_OUT = {
    "asphere R -40, k -0.7, A4 2e-6, A6 -1e-9": EvenAsphere(-40.0, -0.7, (2e-6, -1e-9)),
    "XY polynomial (astigmatism + coma + trefoil-like)": XYPolynomial(
        {(2, 0): 4e-3, (0, 2): -2e-3, (3, 0): 1e-5, (1, 2): -2e-5, (2, 2): 1e-7, (4, 0): -3e-7}),
    "off-axis paraboloid (parent R -200, 30 mm off axis)": OffAxis(
        EvenAsphere(-200.0, -1.0), 30.0, 0.0),
}


def report(label, path, exact, seconds):
    e = path_errors(path.z, exact)
    print(f"{label}: e_max {e['e_max']:.5f} nm, e_mean {e['e_mean']:.6f} nm "
          f"({e['points']:,} spiral points, r_out {path.spiral.r_out:.4f} mm, {seconds:.1f} s)",
          flush=True)


def z1_case(n, interp, normals=None):
    cloud = z1_cloud(3.0, n)
    t = time.perf_counter()
    path = tpkern.generate_toolpath(cloud, spiral=tpkern.Spiral(feed=0.01), interp=interp,
                                    normals=normals)
    report(f"z1 b = 3, {n:.2g} Cartesian, {interp}, {path.stats.normals} normals", path,
           CosineSurface(3.0).height(path.x, path.y), time.perf_counter() - t)


def scipy_baseline(n):
    """What a user would write instead: tpkern's tool centers (quadratic-fit normals, each in
    its own rake plane) through scipy's Clough-Tocher interpolant, beside tpkern's own fit."""
    from scipy.interpolate import CloughTocher2DInterpolator

    cloud = z1_cloud(3.0, n)
    normals = tpkern.method.normals.quadratic_fit_normals(cloud)
    centers = tpkern.tool_center_cloud(cloud, normals, tpkern.Tool(1.0), center_rake_plane=True)
    t = time.perf_counter()
    path = tpkern.generate_toolpath(cloud, spiral=tpkern.Spiral(feed=0.01))
    ours = time.perf_counter() - t
    xy = np.column_stack([path.x, path.y])
    t = time.perf_counter()
    z = CloughTocher2DInterpolator(centers[:, :2], centers[:, 2])(xy)
    theirs = time.perf_counter() - t
    exact = CosineSurface(3.0).height(path.x, path.y)
    inside = np.isfinite(z)
    e_ours = path_errors(path.z, exact)["e_max"]
    e_theirs = path_errors(z[inside], exact[inside])["e_max"]
    print(f"z1 b = 3, {n:.2g}, same spiral ({len(path):,} points, r_out "
          f"{path.spiral.r_out:.4f} mm): tpkern high-order {ours:.2f} s (whole path) e_max "
          f"{e_ours:.4g} nm; scipy Clough-Tocher on the same tool centers {theirs:.2f} s "
          f"(interpolation alone) e_max {e_theirs:.4g} nm over {inside.sum():,} points, "
          f"{(~inside).sum():,} outside its hull; time ratio {theirs / ours:.2f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=float, default=1e6)
    parser.add_argument("--cubic-points", type=float, nargs="*", default=[1e6, 4e6])
    parser.add_argument("--skip-held-out", action="store_true")
    args = parser.parse_args()
    scipy_baseline(args.points)
    for n in args.cubic_points:
        z1_case(n, "cubic", "plane-fit")  # the seed's normals
        z1_case(n, "cubic")  # tpkern's default for cubic: quadratic-fit normals
    z1_case(args.points, "high-order")

    # Halton: the seed's z1 as the tool-center surface over the first N Halton points in the
    # 12 mm disc, the cloud its exact inverse offset (rake angle 0)
    xy = halton_disc(12.0, int(args.points))
    surface = CosineSurface(3.0)
    cloud = inverse_offset(surface, xy)
    t = time.perf_counter()
    path = tpkern.generate_toolpath(cloud, spiral=tpkern.Spiral(feed=0.01), interp="high-order")
    report(f"z1 b = 3, {args.points:.2g} Halton, high-order", path,
           surface.height(path.x, path.y), time.perf_counter() - t)
    if args.skip_held_out:
        return
    xy, _ = cartesian_disc(10.0, n_points=args.points)
    for name, surface in HELD_OUT.items():
        cloud = surface.sample(xy)
        for beta in (0.0, 5.0):
            tool = tpkern.Tool(radius=0.5, rake_angle=beta)
            t = time.perf_counter()
            path = tpkern.generate_toolpath(cloud, tool=tool,
                                            spiral=tpkern.Spiral(r_out=9.0, feed=0.01),
                                            interp="high-order")
            seconds = time.perf_counter() - t
            exact = exact_envelope_height(surface, np.column_stack([path.x, path.y]), 0.5, beta)
            report(f"{name}, beta = {beta:g} deg, {args.points:.2g} points, high-order", path,
                   exact, seconds)


if __name__ == "__main__":
    main()
