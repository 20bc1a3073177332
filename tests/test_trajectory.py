"""What the controller executes: trajectory models against scipy, pre-compensation, leads,
the executed error on the issue's case, steps to a tolerance, dynamics on a pure sine."""
import math

import numpy as np
import pytest
from scipy.interpolate import BSpline, CubicHermiteSpline

import tpkern
from tpkern.controller import trajectory as tr
from tpkern.controller.machine import (
    EXAMPLE_PROFILE,
    closed_form_sine,
    dynamics_report,
    peak_dynamics,
    read_profile,
)
from tpkern.controller.tolerance import decimals_for, fit_to_tolerance
from tpkern.errors import ToolpathParameterError
from tpkern.paper.accuracy import z1_cloud
from tpkern.surfaces.analytic import CosineSurface
from tpkern.testing.conformance import sample_toolpath

RNG = np.random.default_rng(7)


def random_program(trajectory, n=40, precompensation="none"):
    z = np.cumsum(RNG.normal(size=n))
    return tr.axis_program(np.linspace(3.0, 1.0, n), z, np.linspace(0.0, 300.0, n), 0.5,
                           trajectory, 0.01, precompensation)


# --- the models against independent evaluations ------------------------------------------------

@pytest.mark.parametrize("derivative", [0, 1, 2, 3])
def test_bspline_model_is_scipys_uniform_bspline_with_tripled_ends(derivative):
    program = random_program("bspline")
    s = program.Z
    control = np.concatenate([[s[0]] * 2, s, [s[-1]] * 2])
    knots = np.arange(control.size + 4, dtype=float) - 3.0  # uniform; valid on [0, m - 3]
    reference = BSpline(knots, control, 3).derivative(derivative) if derivative else BSpline(
        knots, control, 3)
    u = np.linspace(0.0, program.knots - 1, 2001)
    if derivative == 3:  # constant per segment: compare inside the segments
        u = np.arange(program.knots - 1) + 0.5
    expected = reference(u) / program.segment_s ** derivative
    got = tr.executed(program, u, "Z", derivative)
    assert np.allclose(got, expected, rtol=1e-11, atol=1e-9 * np.abs(expected).max())


def test_bspline_starts_and_stops_at_rest_on_the_duplicated_ends():
    program = random_program("bspline")
    last = program.knots - 1
    for order in (1, 2):
        assert abs(tr.executed(program, np.array([0.0]), "Z", order)[0]) < 1e-9
        assert abs(tr.executed(program, np.array([float(last)]), "Z", order)[0]) < 1e-9
    # the first and last way points (5 S0 + S1) / 6 and (S_n-1 + 5 S_n) / 6
    s = program.Z
    assert tr.executed(program, np.array([1.0]), "Z")[0] == pytest.approx((5 * s[0] + s[1]) / 6)
    assert tr.executed(program, np.array([last - 1.0]), "Z")[0] == pytest.approx(
        (s[-2] + 5 * s[-1]) / 6)


@pytest.mark.parametrize("derivative", [0, 1, 2])
def test_hermite_model_is_scipys_cubic_hermite_spline(derivative):
    program = random_program("hermite")
    t = np.arange(len(program)) * program.segment_s
    reference = CubicHermiteSpline(t, program.Z, program.VZ)
    u = np.linspace(0.0, program.knots - 1, 1777)
    expected = reference.derivative(derivative)(u * program.segment_s) if derivative else \
        reference(u * program.segment_s)
    assert np.allclose(tr.executed(program, u, "Z", derivative), expected, rtol=1e-10,
                       atol=1e-10 * np.abs(expected).max())


def test_pvt_velocities_make_a_c2_path_through_every_point():
    program = random_program("hermite")
    inner = np.arange(1, program.knots - 1, dtype=float)
    assert np.allclose(tr.executed(program, inner, "Z"), program.Z[1:-1], atol=1e-12)
    left = tr.executed(program, inner - 1e-9, "Z", 2)
    right = tr.executed(program, inner + 1e-9, "Z", 2)
    assert np.abs(left - right).max() < 1e-5 * np.abs(left).max()  # acceleration continuous


def test_linear_model_is_numpy_interp():
    program = random_program("linear")
    u = np.linspace(0, program.knots - 1, 999)
    assert np.allclose(tr.executed(program, u, "Z"),
                       np.interp(u, np.arange(len(program)), program.Z), atol=1e-13)


def _lagrange_exact(nodes, values, x):
    """The polynomial through (nodes, values) at x, in exact rational arithmetic."""
    from fractions import Fraction

    nodes, x = [Fraction(v) for v in nodes], Fraction(x)
    total = Fraction(0)
    for j, value in enumerate(values):
        basis = Fraction(1)
        for k, node in enumerate(nodes):
            if k != j:
                basis *= (x - node) / (nodes[j] - node)
        total += basis * Fraction(value)
    return float(total)


@pytest.mark.parametrize("n", [5, 400])
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_path_between_points_is_the_polynomial_through_its_eight_neighbours(n, direction):
    """The reference height between the path's points: at each query, the polynomial through
    the 8 points around it (all of them where fewer; the window held inside at the ends),
    within 1e-6 nm of the same polynomial in exact rational arithmetic; on the nodes, their
    heights. Uneven steps in C (--max-arc), C rising or falling, heights of a few mm."""
    rng = np.random.default_rng(11)
    c = direction * (1e5 + np.cumsum(rng.uniform(0.3, 1.7, n)))   # degrees, far from zero
    z = 2.0 + 0.05 * np.sin(np.radians(c) * 0.37) + 1e-4 * rng.normal(size=n)
    span = np.sort(c)
    q = np.concatenate([rng.uniform(span[0], span[-1], 300), c[:3], c[-3:],
                        [0.5 * (c[0] + c[1]), 0.5 * (c[-2] + c[-1])]])
    found = tr.path_between_points(c, z, q)
    m = min(tr.REFERENCE_POINTS, n)
    cs, qs = c * direction, q * direction
    window = np.clip(np.searchsorted(cs, qs) - m // 2, 0, n - m)
    exact = np.array([_lagrange_exact(c[w:w + m], z[w:w + m], x) for w, x in zip(window, q)])
    assert np.abs(found - exact).max() * 1e6 < 1e-6
    assert np.abs(tr.path_between_points(c, z, c) - z).max() * 1e6 < 1e-6


def test_path_between_points_reproduces_a_degree_seven_polynomial():
    c = np.linspace(0.0, 720.0, 200)
    u = (c - 360.0) / 360.0
    z = 1.0 + u - 2 * u ** 3 + 0.5 * u ** 7
    q = np.linspace(0.0, 720.0, 1999)
    v = (q - 360.0) / 360.0
    assert np.abs(tr.path_between_points(c, z, q) - (1.0 + v - 2 * v ** 3 + 0.5 * v ** 7)
                  ).max() * 1e6 < 1e-6


# --- pre-compensation ---------------------------------------------------------------------------

def test_exact_precompensation_way_points_equal_the_path_to_1e_12_mm():
    path = sample_toolpath()
    program = tr.programmed_axes(path, "bspline", 0.01, "exact")
    knots = np.arange(program.cut[0], program.cut[1] + 1, dtype=float)
    for axis, values in (("X", path.X), ("Z", path.Z), ("C", path.c)):
        assert np.abs(tr.executed(program, knots, axis) - values).max() < 1e-12
    # and over the whole sequence, leads included
    sequence = tr.way_points(program.Z)
    assert np.abs(tr.precompensate_exact(sequence) - program.Z).max() < 1e-12


@pytest.mark.parametrize("theta_deg", [1.0, 5.0, 20.0])
def test_sine_attenuation_closed_forms(theta_deg):
    """A sampled sine of phase step t keeps (2 + cos t) / 3 of its amplitude through the
    controller's way points, (8 + 2 cos t - cos^2 t) / 9 after the 3-point pre-filter and
    all of it after the exact inverse (interior points)."""
    t = math.radians(theta_deg)
    n = np.arange(4000)
    sine = np.cos(t * n)
    inner = slice(200, -200)
    raw = tr.way_points(sine)[inner] / sine[inner]
    three = tr.way_points(tr.precompensate_3pt(sine))[inner] / sine[inner]
    exact = tr.way_points(tr.precompensate_exact(sine))[inner]
    ok = np.abs(sine[inner]) > 0.5
    assert np.allclose(raw[ok], (2 + math.cos(t)) / 3, rtol=1e-12)
    assert np.allclose(three[ok], (8 + 2 * math.cos(t) - math.cos(t) ** 2) / 9, rtol=1e-12)
    assert np.abs(exact - sine[inner]).max() < 1e-12


def test_leads_run_above_the_path_continuation_and_join_it_smoothly():
    path = sample_toolpath()
    lead_in, lead_out = tr.lead_in_out(path.X, path.Z, path.c, path.spiral.feed)
    n = tr.LEAD_POINTS
    assert lead_in["X"][0] > lead_in["X"][-1] > path.X[0]       # outward of r_out
    assert np.all(np.diff(np.concatenate([lead_in["C"], path.c, lead_out["C"]])) > 0)
    assert np.all(lead_out["X"] == path.X[-1])                   # never across the axis
    # the lift over the continuation of the cubic through the path's first four points (an
    # independent fit: numpy's polyfit in the index) is >= the stated minimum and grows
    j = np.arange(1, n + 1)
    cubic = np.polyfit([0.0, 1.0, 2.0, 3.0], path.Z[:4], 3)
    lift = lead_in["Z"][::-1] - np.polyval(cubic, -j)
    assert lift[-1] >= tr.LEAD_LIFT_MM - 1e-12 and np.all(np.diff(lift) > 0)
    assert lift[0] == pytest.approx(lift[-1] / n ** 4, rel=1e-6, abs=1e-12)  # (j / N)^4


def test_noise_estimate_sees_noise_not_a_smooth_path():
    path = sample_toolpath(n_turns=20, step=1.0)
    assert tr.path_noise_nm(path.Z) < 0.01
    noisy = path.Z + RNG.normal(scale=5e-6, size=len(path))   # 5 nm
    assert 4.0 < tr.path_noise_nm(noisy) < 6.0


# --- the case (z1 b = 1, r_T 1, r_out 10, feed 0.1, 1 deg), on a 2.5E5 cloud ------------

@pytest.fixture(scope="module")
def z1_path():
    tpkern.init("cpu")
    cloud = z1_cloud(1.0, 2.5e5)
    return cloud, tpkern.generate_toolpath(
        cloud, tool=tpkern.Tool(1.0), spiral=tpkern.Spiral(r_out=10.0, feed=0.1, angle_step=1.0))


def exact_executed_error(path, program, decimals=None, subsamples=8):
    """Executed Z against the exact tool-center height at the executed X and C (z1 is the
    tool-center surface), over the cut except the first turn, nm."""
    if decimals is not None:
        program = tr.rounded(program, decimals)
    knots = tr.cut_knots(program, subsamples, 360.0, path.c)
    x, c, z = (tr.executed(program, knots, a) for a in ("X", "C", "Z"))
    theta = -np.radians(c)
    e = np.abs(z + path.tool.radius - CosineSurface(1.0).height(x * np.cos(theta),
                                                                x * np.sin(theta))) * 1e6
    return e.max(), e.mean()


@pytest.mark.parametrize("trajectory, precomp, at_most, at_least", [
    ("bspline", "none", 900.0, 800.0),   # the issue: 881 nm as the controller cuts it
    ("linear", "none", 700.0, 600.0),    # G01: 647 nm
    ("bspline", "3pt", 2.0, 0.5),
    ("bspline", "exact", 0.5, 0.0),
    ("hermite", "none", 0.5, 0.0),
])
def test_executed_error_of_each_model_and_its_prediction(z1_path, trajectory, precomp,
                                                         at_most, at_least):
    _, path = z1_path
    program = tr.programmed_axes(path, trajectory, 0.01, precomp)
    e_max, e_mean = exact_executed_error(path, program)
    assert at_least <= e_max <= at_most
    predicted = tr.executed_errors(path, program, skip_degrees=360.0)
    # the prediction is made from the path's own points: it differs from the exact figure
    # by at most their own error (~0.03 nm at 2.5E5 points) + 0.01 nm + 1 %
    points = np.abs(path.z - CosineSurface(1.0).height(path.x, path.y)).max() * 1e6
    assert points < 0.05
    assert abs(predicted["e_max"] - e_max) <= points + 0.01 + 0.01 * e_max
    assert abs(predicted["e_mean"] - e_mean) <= points + 0.01 + 0.01 * e_mean


def test_gcode_within_1_nm_with_the_step_the_tolerance_picks(z1_path):
    cloud, _ = z1_path

    def generate(spiral):
        return tpkern.generate_toolpath(cloud, tool=tpkern.Tool(1.0), spiral=spiral)

    result = fit_to_tolerance(generate, tpkern.Spiral(r_out=10.0, feed=0.1, angle_step=1.0),
                              "linear", "none", 1.0, 6, "gcode")
    assert result.decimals == 7
    assert result.path.spiral.angle_step < 0.1 and result.path.spiral.max_arc_length < 0.01
    assert result.predicted["e_max"] <= 1.0
    program = tr.programmed_axes(result.path, "linear", 0.01, "none")
    e_max, _ = exact_executed_error(result.path, program, decimals=result.decimals, subsamples=4)
    assert e_max <= 1.0


def test_a_tolerance_g01_cannot_reach_names_the_spline_dialects(z1_path):
    cloud, _ = z1_path

    def generate(spiral):
        return tpkern.generate_toolpath(cloud, tool=tpkern.Tool(1.0), spiral=spiral)

    with pytest.raises(ToolpathParameterError, match="power-pmac-pvt"):
        fit_to_tolerance(generate, tpkern.Spiral(r_out=10.0, feed=0.1, angle_step=1.0),
                         "linear", "none", 0.01, 6, "gcode")


def test_decimals_follow_the_budget():
    assert decimals_for(1.0) == 7 and decimals_for(10.0) == 6 and decimals_for(0.1) == 8
    assert decimals_for(100.0, at_least=6) == 6
    with pytest.raises(ToolpathParameterError, match="9 decimals"):
        decimals_for(1e-4)


# --- dynamics -----------------------------------------------------------------------------------

def sine_program(trajectory, amplitude=0.01, per_rev=4, rpm=30.0, step=0.5):
    """Z = A sin(k C) on a circle (k per revolution): a pure sine in time."""
    c = np.arange(0.0, 3 * 360.0 + step / 2, step)
    z = amplitude * np.sin(np.radians(per_rev * c))
    segment_s = step / (6.0 * rpm)
    return tr.axis_program(np.full_like(c, 5.0), z, c, 1e-9, trajectory, segment_s, "exact"), \
        per_rev * rpm / 60.0


@pytest.mark.parametrize("trajectory", ["bspline", "hermite"])
def test_dynamics_of_a_pure_sine_match_the_closed_forms(trajectory):
    program, hz = sine_program(trajectory)
    expected = closed_form_sine(0.01, hz)
    # away from the cut's ends, where the leads' lift joins, the motion is the sine: the
    # cubics follow it to ~theta^2 / 12 = 1e-4 (theta = 2 deg of phase per point)
    k0, k1 = program.cut
    inner = peak_dynamics(program, (k0 + 3.0 * tr.LEAD_POINTS, k1 - 3.0 * tr.LEAD_POINTS))["Z"]
    assert inner["velocity"] == pytest.approx(expected["velocity"], rel=2e-4)
    assert inner["acceleration"] == pytest.approx(expected["acceleration"], rel=2e-4)
    assert inner["jerk"] == pytest.approx(expected["jerk"], rel=5e-3)  # constant per segment
    report = dynamics_report(program, 30.0)
    whole = report["peaks"]["Z"]  # over the whole cut: the joints add, never take away
    assert whole["velocity"] == pytest.approx(expected["velocity"], rel=1e-3)
    assert whole["jerk"] >= inner["jerk"]
    assert report["z_band_hz"] == pytest.approx(hz, rel=0.02)


def test_highest_spindle_speed_scales_as_the_limits_say(tmp_path):
    program, hz = sine_program("bspline")
    peaks = closed_form_sine(0.01, hz)
    profile = tmp_path / "m.toml"
    profile.write_text(f"name = 't'\n[axes.Z]\nacceleration = {peaks['acceleration'] / 4}\n"
                       "[spindle]\nrpm_max = 1000\n")
    report = dynamics_report(program, 30.0, read_profile(profile))
    assert report["max_spindle_rpm"] == pytest.approx(15.0, rel=1e-3)  # a ~ rpm^2
    assert report["excess"] and "Z acceleration" in report["excess"][0]


def test_example_profile_reads_and_bad_profiles_name_the_field(tmp_path):
    profile = read_profile(EXAMPLE_PROFILE)
    assert profile.axes["Z"].bandwidth == 70.0 and profile.rpm_max == 2000.0
    assert profile.axes["C"].acceleration == 6000.0 and profile.schedules
    assert profile.schedule == {"margin": 0.98, "band_fraction": 0.5}
    bad = tmp_path / "bad.toml"
    bad.write_text("[spindle]\ncutting_speed_min = 300\ncutting_speed_max = 100\n")
    with pytest.raises(tpkern.CloudFormatError, match=r"bad.toml: spindle.cutting_speed_min 300 "
                       r"> spindle.cutting_speed_max 100"):
        read_profile(bad)
    bad.write_text("[schedule]\nmargin = 1.5\n")
    with pytest.raises(tpkern.CloudFormatError, match=r"schedule.margin must lie in \(0, 1\]"):
        read_profile(bad)
    bad.write_text("[axes.Z]\nacceleration = -1\n")
    with pytest.raises(tpkern.CloudFormatError, match=r"bad.toml: axes.Z.acceleration"):
        read_profile(bad)
    bad.write_text("[axes.Q]\nvelocity = 1\n")
    with pytest.raises(tpkern.CloudFormatError, match="axes.Q: unknown axis"):
        read_profile(bad)
    assert profile.fts == {"stroke": 0.1, "bandwidth": 500.0}  # the servo's, for fts-table
    bad.write_text("[fts]\nstroke = -0.1\n")
    with pytest.raises(tpkern.CloudFormatError, match=r"bad.toml: fts.stroke must be a number "
                       r"> 0, got -0.1"):
        read_profile(bad)
    bad.write_text("[fts]\ntravel = 0.1\n")
    with pytest.raises(tpkern.CloudFormatError, match=r"bad.toml: fts.travel: unknown field "
                       r"\(stroke, bandwidth\)"):
        read_profile(bad)
