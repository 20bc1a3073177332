"""Cycle times of production programs: the schedule against TOPP-RA and one constant speed.

    python bench/cycle_time.py [--points 1e6] [--profile bench/lathe-stated.toml] [--quick]
    python bench/cycle_time.py --profiles bench/profiles/*.toml --quick --feeds 0.01

``--profiles``: one z1 table a profile (several shapes: velocity-, acceleration-, rpm-,
band- and jerk-limited), skipping the asphere. Each row also gives tpkern's own phase-plane
bound (the schedule's passes at the profile's full figures, no smoothing) and every axis's
jerk read back from the program's cubics against the profile's figure, where it gives one.

1. z1 (b = 1, r_T = 1 mm, the seed's disc-12 grid of --points, r_out 10 mm, each of
   --feeds mm/rev, 1 deg): for power-pmac, power-pmac-pvt and gcode --tolerance 1 the program is
   written as the command line writes it, with the profile's limits. For each: the cycle
   time tpkern's schedule gives (leads and cut, rest to rest), TOPP-RA's optimum on the
   same section, grid and limits (the profile's full figures; tpkern schedules at its
   margin, 98 %), the constant spindle speed that the same limits allow and its time,
   tpkern's predicted executed e_max over the cut, and the written program read back
   (tpkern.testing.programs: its positions and times, numerically differentiated) against
   every velocity and acceleration limit.
2. An even asphere (R -50 mm, conic -1, r_T 0.5 mm, r_out 9 mm, feed 0.01): --axes auto
   writes X-Z; its time at the 2000 rpm cap against the three-axis timed program's.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import tpkern
from tpkern.controller.machine import read_profile
from tpkern.controller.schedule import limits_from_profile, time_optimal
from tpkern.controller.timed import timed_section
from tpkern.method import resolve_method
from tpkern.paper.accuracy import z1_cloud
from tpkern.pipeline.run import ToolpathJob, make_toolpath
from tpkern.plugin.registry import get_registry
from tpkern.surfaces.analytic import EvenAsphere
from tpkern.surfaces.sampling import cartesian_disc
from tpkern.testing.programs import jerk_peak, numeric_peaks, section_of_gcode, section_of_pmac
from tpkern.testing.toppra_bound import toppra_cycle

HERE = Path(__file__).parent
CASES = [("power-pmac", None), ("power-pmac-pvt", None), ("gcode", 1.0)]
GCODE_MIN_FEED = 0.05  # below it G01 at 1 nm needs more lines than the tolerance allows


def independent_check(text: str, dialect: str, profile) -> tuple[str, str]:
    """(worst velocity or acceleration / limit, worst jerk / limit or "—"), read back."""
    reader = section_of_gcode if dialect.startswith("gcode") else section_of_pmac
    times, X, Z, C, spline, velocities = reader(text)
    worst, jerks = [], []
    for axis, values in (("X", X), ("Z", Z), ("C", C)):
        carried = None if velocities is None else velocities[axis]
        v, a = numeric_peaks(times, values, spline, carried)
        limits = profile.axes[axis]
        worst.append(max(v / limits.velocity, a / limits.acceleration))
        j = jerk_peak(times, values, spline, carried)
        if limits.jerk and j is not None:
            jerks.append(j / limits.jerk)
    return f"{max(worst):.3f}", (f"{max(jerks):.3f}" if jerks else "—")


def z1_table(points: float, feed: float, profile_path: Path, quick: bool) -> None:
    profile = read_profile(profile_path)
    limits = limits_from_profile(profile, margin=1.0)
    tmp = Path(tempfile.mkdtemp())
    np.save(tmp / "z1.npy", z1_cloud(1.0, points))
    print(f"\nz1 b = 1, {points:.0e} points, r_out 10 mm, feed {feed} mm/rev; profile "
          f"{profile_path.name}")
    print("| dialect | program lines | e_max nm | cycle s | TOPP-RA s | ratio | phase-plane s "
          "| ratio | constant rpm | constant s | factor | v, a / limits (read back) | jerk / "
          "limit (read back) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for dialect, tolerance in CASES[:1] if quick else CASES:
        if tolerance is not None and feed < GCODE_MIN_FEED:
            print(f"| {dialect} --tolerance {tolerance:g} | (straight lines need > 1e7 lines "
                  f"for 1 nm at this feed: see feed {GCODE_MIN_FEED}) |")
            continue
        out = tmp / f"z1.{dialect}"
        started = time.perf_counter()
        result = make_toolpath(ToolpathJob(
            cloud=tmp / "z1.npy", out=out, tool=tpkern.Tool(1.0),
            spiral=tpkern.Spiral(r_out=10.0, feed=feed, angle_step=1.0),
            method=resolve_method("high-order"), dialect=dialect, tolerance=tolerance,
            machine=profile_path, axes="xzc"))
        seconds = time.perf_counter() - started
        report = result.execution
        timing = report["dynamics"]["timing"]
        path = result.path
        section, _, _ = timed_section(path.X, path.Z, path.c, profile)
        s = section["s"] - section["s"][0]
        axes = {"X": section["X"], "Z": section["Z"], "C": section["s"]}
        try:
            bound = toppra_cycle(s, axes, np.abs(section["X"]), limits,
                                 harmonics=section["harmonics"])
        except RuntimeError:  # TOPP-RA's reachability can fail at a rest: say so
            bound = float("nan")
        own = time_optimal(s, axes, np.abs(section["X"]), limits,
                           harmonics=section["harmonics"]).cycle_s
        text = out.read_text()
        lines = text.count("\n")
        kept, jerk = independent_check(text, dialect, profile)
        print(f"| {dialect}{' --tolerance 1' if tolerance else ''} | {lines:,} | "
              f"{report['predicted_executed']['e_max']:.3g} | {timing['section_s']:.2f} | "
              f"{bound:.2f} | {timing['section_s'] / bound:.4f} | {own:.2f} | "
              f"{timing['section_s'] / own:.4f} | "
              f"{timing['constant_rpm']:.4g} | {timing['constant_s']:.2f} | "
              f"{timing['constant_s'] / timing['section_s']:.2f} | {kept} | {jerk} |  "
              f"({seconds:.1f} s to compute)")


def asphere_table(profile_path: Path, spacing: float) -> None:
    surface = EvenAsphere(radius=-50.0, conic=-1.0)
    tmp = Path(tempfile.mkdtemp())
    xy, _ = cartesian_disc(10.0, spacing=spacing)
    np.save(tmp / "a.npy", np.column_stack([xy, surface.height(xy[:, 0], xy[:, 1])]))
    print(f"\neven asphere R -50 mm, conic -1, r_T 0.5, r_out 9, feed 0.01, grid {spacing} mm; "
          f"profile {profile_path.name}")
    print("| axes | program lines | cycle s |")
    print("|---|---|---|")
    for axes in ("auto", "xzc"):
        out = tmp / f"a_{axes}.nc"
        result = make_toolpath(ToolpathJob(
            cloud=tmp / "a.npy", out=out, tool=tpkern.Tool(0.5),
            spiral=tpkern.Spiral(r_out=9.0, feed=0.01, angle_step=1.0), dialect="gcode",
            machine=profile_path, axes=axes))
        report = result.execution
        cycle = report["cycle_s"]
        kind = "X-Z at the 2000 rpm cap" if report.get("two_axis") else "X, Z, C timed"
        print(f"| {axes} ({kind}) | {out.read_text().count(chr(10)):,} | {cycle:.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=float, default=1e6)
    parser.add_argument("--profile", type=Path, default=HERE / "lathe-stated.toml")
    parser.add_argument("--spacing", type=float, default=0.02, help="asphere grid, mm")
    parser.add_argument("--quick", action="store_true", help="power-pmac only")
    parser.add_argument("--feeds", type=float, nargs="+", default=[0.01, 0.1])
    parser.add_argument("--profiles", type=Path, nargs="+",
                        help="z1 tables for each of these profiles (no asphere)")
    parser.add_argument("--dialects", nargs="+", help="only these of the z1 table's dialects")
    args = parser.parse_args()
    get_registry()
    if args.dialects:
        CASES[:] = [case for case in CASES if case[0] in args.dialects]
    for profile in args.profiles or [args.profile]:
        for feed in args.feeds:
            z1_table(args.points, feed, profile, args.quick)
    if not args.profiles:
        asphere_table(args.profile, args.spacing)


if __name__ == "__main__":
    main()
