"""Time along the fixed spiral: the phase-plane schedule against closed forms, its NumPy twin
and TOPP-RA; timed programs read back from their text and differentiated numerically, every
axis within the profile, leads included; their executed error."""
import dataclasses
import io
import math
import re

import numpy as np
import pytest

from tpkern.controller import schedule as sc
from tpkern.controller.machine import EXAMPLE_PROFILE, AxisLimits, read_profile
from tpkern.controller.timed import smoothstep7, smoothstep7_integral, timed_program
from tpkern.controller.trajectory import executed_errors
from tpkern.method.spiral import spiral_points
from tpkern.plugin.dialects import NCOptions
from tpkern.plugin.registry import get_registry
from tpkern.surfaces.analytic import CosineSurface
from tpkern.testing.programs import numeric_peaks, section_of_gcode, section_of_pmac
from tpkern.types import Spiral, Tool, ToolPath

PROFILE = read_profile(EXAMPLE_PROFILE)


def z1_path(r_out=2.0, feed=0.02, step=1.0, b=1.0, r_tool=1.0) -> ToolPath:
    """The seed's z1 as the tool-center surface, sampled exactly on a spiral."""
    spiral = Spiral(r_out=r_out, feed=feed, angle_step=step)
    c, xy = spiral_points(spiral)
    z = CosineSurface(b).height(xy[:, 0], xy[:, 1])
    return ToolPath(c=c, x=xy[:, 0], y=xy[:, 1], z=z, X=np.hypot(xy[:, 0], xy[:, 1]),
                    Z=z - r_tool, cx=xy[:, 0], cy=xy[:, 1], cz=z - r_tool,
                    tool=Tool(radius=r_tool), spiral=spiral)


def positions(path):
    s = path.c - path.c[0]
    return s, {"X": path.X, "Z": path.Z, "C": s}


# --- the schedule ------------------------------------------------------------------------------

def test_a_spindle_alone_runs_the_closed_form_trapezoid():
    """C from rest to rest over S degrees at v and a: S / v + v / a (S > v^2 / a), and the
    triangle 2 sqrt(S / a) below it; the grid's constant-acceleration steps are exact."""
    v, a = 600.0, 2000.0
    limits = sc.ScheduleLimits(velocity={"C": v}, acceleration={"C": a}, jerk={})
    for total in (3600.0, 90.0):
        s = np.linspace(0.0, total, 4001)
        flat = np.zeros_like(s)
        schedule = sc.time_optimal(s, {"X": flat + 5.0, "Z": flat, "C": s}, flat + 5.0, limits)
        expected = total / v + v / a if total > v * v / a else 2.0 * math.sqrt(total / a)
        assert schedule.cycle_s == pytest.approx(expected, rel=1e-9)
        assert schedule.speed.max() <= v * (1 + 1e-12)


def test_kernel_passes_equal_their_numpy_twin():
    rng = np.random.default_rng(3)
    n, m = 500, 3
    ds = rng.uniform(0.5, 1.5, n - 1)
    slope = rng.normal(scale=0.05, size=(n, m))
    reach = rng.uniform(10.0, 100.0, size=(n, m))
    reach[rng.random((n, m)) < 0.2] = np.inf
    ceiling = rng.uniform(100.0, 5000.0, n)
    for j in range(m):  # the accelerations' own bound, as velocity_ceiling sets it
        for k in range(m):
            d = slope[:, j] - slope[:, k]
            room = reach[:, j] + reach[:, k]
            with np.errstate(divide="ignore", invalid="ignore"):
                bound = np.where(d > 0, room / np.where(d > 0, d, 1.0), np.inf)
            ceiling = np.where(np.isfinite(room), np.minimum(ceiling, bound), ceiling)
    ceiling[-1] = 0.0
    from tpkern import runtime
    from tpkern.kernels.schedule import backward_pass, forward_pass

    runtime.ensure_initialized()
    work, u = ceiling.copy(), np.zeros(n)
    backward_pass(ds, slope, reach, work)
    forward_pass(ds, slope, reach, work, u)
    assert np.allclose(u, sc.passes_numpy(ds, slope, reach, ceiling, 0.0), rtol=1e-13, atol=0)
    # and the result keeps every constraint it was given, collocated at point i
    x = np.diff(u) / (2.0 * ds)
    finite = np.isfinite(reach[:-1])
    low = np.where(finite, -reach[:-1] - slope[:-1] * u[:-1, None], -np.inf)
    high = np.where(finite, reach[:-1] - slope[:-1] * u[:-1, None], np.inf)
    assert np.all(x[:, None] >= low - 1e-9) and np.all(x[:, None] <= high + 1e-9)
    assert np.all(u <= ceiling * (1 + 1e-12))


def test_the_schedule_is_topp_ras_optimum_on_the_same_grid():
    """TOPP-RA (reachability, one LP a stage) on the same path, grid and limits: the passes
    give its time to 0.5 %; with the margin and the jerk smoothing a program uses, within
    1.05x of it."""
    pytest.importorskip("toppra")
    from tpkern.testing.toppra_bound import toppra_cycle

    path = z1_path(r_out=1.5, feed=0.05)
    s, pos = positions(path)
    full = sc.limits_from_profile(PROFILE, margin=1.0)
    ours = sc.time_optimal(s, pos, path.X, full).cycle_s
    bound = toppra_cycle(s, pos, path.X, full)
    assert ours == pytest.approx(bound, rel=5e-3)
    used = sc.time_optimal(s, pos, path.X, sc.limits_from_profile(PROFILE),
                           smooth_deg=12.0, rest_jerk=1e6).cycle_s
    assert bound <= used <= 1.05 * bound


def test_ring_harmonics_find_the_surface_s_azimuthal_order():
    """z1 = b cos(kx) cos(ky) on a ring: harmonics 0, 4, 8 ... of which 4 holds most, and a
    ring that does not vary has none."""
    path = z1_path(r_out=3.0, feed=0.05)
    s, _ = positions(path)
    harmonics = sc.ring_harmonics(s, path.Z, energy=0.99)
    assert set(np.unique(harmonics[:3600])) <= {4.0, 8.0}
    assert np.all(sc.ring_harmonics(s, np.full_like(s, 0.3)) == 0.0)


def test_smooth_steps_are_flat_to_third_order():
    t = np.linspace(0.0, 1.0, 2001)
    f = smoothstep7(t)
    polynomial = np.polynomial.Polynomial.fit(t, f, 7).convert()
    assert np.allclose(polynomial(t), f, atol=1e-12)
    assert f[0] == 0.0 and f[-1] == pytest.approx(1.0, abs=1e-15)
    for order in (1, 2, 3):
        d = polynomial.deriv(order)
        assert abs(d(0.0)) < 1e-8 and abs(d(1.0)) < 1e-8
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])
    assert np.allclose(smoothstep7_integral(t), integral, atol=1e-7)


# --- timed programs, read back as a controller would -----------------------------------------

@pytest.fixture(scope="module")
def timed_case():
    return z1_path(r_out=2.0, feed=0.02)


@pytest.mark.parametrize("dialect, reader", [("power-pmac", section_of_pmac),
                                             ("power-pmac-pvt", section_of_pmac),
                                             ("gcode", section_of_gcode)])
def test_written_timed_programs_keep_every_limit_leads_included(timed_case, dialect, reader):
    writer = get_registry().dialect(dialect)
    options = NCOptions(decimals=7, machine=PROFILE)
    stream = io.StringIO()
    writer.write(timed_case, stream, options=options)
    text = stream.getvalue()
    times, X, Z, C, spline, velocities = reader(text)
    for axis, values in (("X", X), ("Z", Z), ("C", C)):
        velocity, acceleration = numeric_peaks(times, values, spline,
                                               None if velocities is None else velocities[axis])
        assert velocity <= PROFILE.axes[axis].velocity, (axis, velocity)
        assert acceleration <= PROFILE.axes[axis].acceleration, (axis, acceleration)
    # it starts and ends at rest, and takes the cycle time its header states
    stated = float(re.search(r"cycle ([0-9.]+) s", text).group(1))
    assert times[-1] == pytest.approx(stated, abs=2e-3 + (spline or 0) * 2)
    constant = float(re.search(r"rpm, ([0-9.]+) s with its spin-up", text).group(1))
    assert constant > 1.3 * stated  # z1's departure grows with the radius: speed varies


@pytest.mark.parametrize("trajectory", ["bspline", "hermite"])
def test_timed_spline_and_pvt_programs_cut_within_a_nanometre(timed_case, trajectory):
    program = timed_program(timed_case.X, timed_case.Z, timed_case.c, trajectory, PROFILE)
    error = executed_errors(timed_case, program, decimals=7)
    assert error["e_max"] <= 1.0, error
    low, high = program.timing["rpm_range"]
    assert high > 1.5 * low


def test_a_profile_without_spindle_limits_keeps_one_speed(timed_case):
    only_z = dataclasses.replace(PROFILE, axes={"Z": AxisLimits(acceleration=500.0)},
                                 rpm_max=None, rpm_min=None)
    assert not only_z.schedules and not NCOptions(machine=only_z).timed
    text = io.StringIO()
    get_registry().dialect("power-pmac").write(timed_case, text, options=NCOptions())
    assert "one speed for the whole spiral" in text.getvalue()


@pytest.mark.parametrize("dialect, reader", [("power-pmac", section_of_pmac),
                                             ("power-pmac-pvt", section_of_pmac),
                                             ("gcode", section_of_gcode)])
def test_timed_programs_round_trip_and_their_motion_follows_the_path(timed_case, dialect,
                                                                     reader):
    """As the conformance suite checks the uniform programs: the written positions and times
    are the program tpkern built, to half a unit of the last decimal; the controller's motion
    through what was parsed follows the path within 1 nm (spline, PVT) or its chords (G01)."""
    from tpkern.io.nc import program_for

    writer = get_registry().dialect(dialect)
    options = NCOptions(decimals=7, machine=PROFILE)
    stream = io.StringIO()
    writer.write(timed_case, stream, options=options)
    times, X, Z, C, spline, _ = reader(stream.getvalue())
    program = program_for(timed_case, writer, options)
    for axis, values in (("X", X), ("Z", Z), ("C", C)):
        # half a unit of the 7th decimal, and the float's own spacing at C's ~4e4 degrees
        half = 0.5e-7 + 4.0 * np.spacing(np.abs(values).max())
        assert np.abs(values - program.positions(axis)).max() <= half, axis
    if spline is None:
        assert np.abs(times - program.knot_times()).max() < 1e-6
    else:
        assert spline == pytest.approx(program.segment_s, abs=1e-10)
    as_written = dataclasses.replace(program, X=X, Z=Z, C=C)
    error = executed_errors(timed_case, as_written)
    assert error["e_max"] <= (1.0 if dialect != "gcode" else 1e4), error


def test_the_cutting_speed_window_caps_the_rim_and_is_reported_near_the_axis(timed_case):
    """v_c = 2 pi r n <= v_max: at the rim n = 1000 v_max / (2 pi r) x the margin, nearer
    the axis the other limits take over; the window's lower end is reported where it fails."""
    window = dataclasses.replace(PROFILE, spindle={**PROFILE.spindle, "cutting_speed_max": 2.0,
                                                   "cutting_speed_min": 1.0})
    program = timed_program(timed_case.X, timed_case.Z, timed_case.c, "hermite", window)
    k0 = program.cut[0]
    rpm = program.VC[k0 + 400] / 6.0  # well inside the cut, on the outer ring
    radius = program.X[k0 + 400]
    assert rpm == pytest.approx(0.98 * 1000.0 * 2.0 / (2 * np.pi * radius), rel=2e-3)
    below = program.timing["below_cutting_speed_mm"]
    assert 0.0 < below < timed_case.X[0]


def test_a_timed_program_is_scheduled_once_for_its_report_and_its_writer(timed_case):
    """The summary's report and the dialect's writer ask for the same program: the second
    ask returns the first's, a changed path or option makes a new one."""
    from tpkern.io.nc import program_for

    writer = get_registry().dialect("power-pmac-pvt")
    options = NCOptions(decimals=7, machine=PROFILE)
    first = program_for(timed_case, writer, options)
    assert program_for(timed_case, writer, options) is first
    moved = dataclasses.replace(timed_case, Z=timed_case.Z + 1e-6)
    assert program_for(moved, writer, options) is not first
    assert program_for(timed_case, writer, dataclasses.replace(options, decimals=6)) \
        is not first


# --- within 1.05x of the bound on profiles of several shapes; jerk kept as written --------

SHAPES = {
    "no jerk": "[axes.X]\nvelocity = 15.0\nacceleration = 400.0\n[axes.Z]\nvelocity = 15.0\n"
               "acceleration = 400.0\n[axes.C]\nvelocity = 1800.0\nacceleration = 7200.0\n"
               "[spindle]\nrpm_max = 300.0\n",
    "acceleration-limited": "[axes.X]\nvelocity = 30.0\nacceleration = 100.0\n[axes.Z]\n"
                            "velocity = 30.0\nacceleration = 60.0\n[axes.C]\nvelocity = 3600.0"
                            "\nacceleration = 3000.0\n[spindle]\nrpm_max = 600.0\n",
}


@pytest.fixture(scope="module")
def shape_case():
    return z1_path(r_out=3.0, feed=0.02, b=1.0)


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_the_schedule_keeps_within_five_percent_of_the_bound(shape_case, shape, tmp_path):
    """Where no jerk is given, the timed PVT program (leads and cut, rest to rest) takes at
    most 1.05x the phase-plane optimum of its own section at the profile's full figures
    (before: the ceiling lowered to its minimum over twice the smoothing window everywhere,
    1.09x on the first shape), and every velocity and acceleration read back from its text
    is within 1.01x of the profile."""
    from tpkern.controller.timed import timed_section

    path = tmp_path / "lathe.toml"
    path.write_text(SHAPES[shape])
    profile = read_profile(path)
    writer = get_registry().dialect("power-pmac-pvt")
    stream = io.StringIO()
    writer.write(shape_case, stream, options=NCOptions(decimals=7, machine=profile))
    times, X, Z, C, spline, velocities = section_of_pmac(stream.getvalue())
    for axis, values in (("X", X), ("Z", Z), ("C", C)):
        v, a = numeric_peaks(times, values, spline, velocities[axis])
        assert v <= 1.01 * profile.axes[axis].velocity, (axis, v)
        assert a <= 1.01 * profile.axes[axis].acceleration, (axis, a)
    section, _, _ = timed_section(shape_case.X, shape_case.Z, shape_case.c, profile)
    s = section["s"] - section["s"][0]
    bound = sc.time_optimal(s, {"X": section["X"], "Z": section["Z"], "C": section["s"]},
                            np.abs(section["X"]), sc.limits_from_profile(profile, margin=1.0),
                            harmonics=section["harmonics"]).cycle_s
    assert times[-1] <= 1.05 * bound, (times[-1], bound)


def test_a_jerk_limit_is_kept_as_written(shape_case, tmp_path):
    """A profile with jerk figures: the decimals are raised until rounding the positions no
    longer asks more jerk than the slides have (1 nm in a 0.6 ms cubic is ~6e4 mm/s^3), and
    every axis's jerk read back from the PVT cubics is within 1.01x of its figure; a profile
    without jerk keeps its decimals."""
    from tpkern.io.nc import decimals_for_jerk
    from tpkern.testing.programs import jerk_peak

    path = tmp_path / "jerk.toml"
    path.write_text(SHAPES["no jerk"].replace("acceleration = 400.0\n",
                                              "acceleration = 400.0\njerk = 8000.0\n")
                    .replace("acceleration = 7200.0\n", "acceleration = 7200.0\njerk = 5e4\n"))
    profile = read_profile(path)
    writer = get_registry().dialect("power-pmac-pvt")
    options, note = decimals_for_jerk(shape_case, writer, NCOptions(decimals=6,
                                                                    machine=profile))
    assert options.decimals > 6 and note.startswith("decimals raised from 6 to")
    stream = io.StringIO()
    writer.write(shape_case, stream, options=options)
    times, X, Z, C, spline, velocities = section_of_pmac(stream.getvalue())
    for axis, values in (("X", X), ("Z", Z), ("C", C)):
        jerk = jerk_peak(times, values, spline, velocities[axis])
        assert jerk <= 1.01 * profile.axes[axis].jerk, (axis, jerk)
    plain = read_profile(tmp_path.joinpath("plain.toml") if tmp_path.joinpath(
        "plain.toml").write_text(SHAPES["no jerk"]) else None)
    assert decimals_for_jerk(shape_case, writer, NCOptions(decimals=6, machine=plain)) == (
        NCOptions(decimals=6, machine=plain), None)


def test_a_timed_spline_program_has_at_most_one_and_a_half_lines_a_path_point(timed_case):
    """Power PMAC spline mode runs one segment time: chosen at the fastest speed's step, a
    program had 3.5x the path's lines where the spindle slows. Now at most 1.5x (the step at
    the highest speed within 2.5 path steps), its executed error still far below 1 nm."""
    writer = get_registry().dialect("power-pmac")
    options = NCOptions(decimals=7, machine=PROFILE)
    program = timed_program(timed_case.X, timed_case.Z, timed_case.c, "bspline", PROFILE,
                            "exact", 7)
    k0, k1 = program.cut
    assert (k1 - k0 + 1) <= 1.5 * len(timed_case) + 2
    stream = io.StringIO()
    writer.write(timed_case, stream, options=options)
    moves = [line for line in stream.getvalue().splitlines() if line.startswith("X")]
    assert len(moves) <= 1.5 * len(timed_case) + 2 * program.lead_points + 10  # + leads
    assert executed_errors(timed_case, program, decimals=7)["e_max"] < 0.5
