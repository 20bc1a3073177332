"""Every feed, time and velocity word read as the controller reads it: Power PMAC's F per
Coord[x].FeedTime, tm, spline and pvt times in ms, PVT velocities per FeedTime; RS-274's
modal G93/G94/G95 F. The reader (tpkern.testing.program_units) knows nothing of the writers;
each dialect's every program form is written by the command line and checked against what
was asked: the cut's feed per revolution or spindle rate, the approach, plunge and retract
speeds, the cycle time in the header (tpkern.testing.units_audit)."""
import math

import numpy as np
import pytest

from tpkern.controller.machine import read_profile
from tpkern.errors import CloudFormatError
from tpkern.testing import linuxcnc
from tpkern.testing.program_units import (
    LINUXCNC_INVERSE_TIME_FLOOR,
    Asked,
    check_units,
    read_gcode,
    read_power_pmac,
)
from tpkern.testing.units_audit import forms, pvt_velocity_ratio, run_form, write_inputs

# the X-Z program of a sphere as tpkern 0.1.0 wrote it for power-pmac (feed 0.004 mm/rev,
# 1500 rpm): the cut's F was feed x rpm, meant as mm/min
OLD_PMAC_X_Z = """// two-axis program: X and Z only, the spindle in velocity mode (1500 rpm)
// cycle 22.500 s
open prog 1
abs
linear
F50
X5.900000 Z1.443118  // approach
X5.900000 Z0.443118  // plunge
F6  // feed x rpm, mm/min
X5.887641 Z0.441253
X5.875281 Z0.439392
X5.862922 Z0.437535
X5.862922 Z1.437535  // retract
close
"""


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    return write_inputs(tmp_path_factory.mktemp("units_inputs"))


def test_the_old_x_z_program_is_read_as_60_times_the_feed():
    """The failure as the issue saw it: F6 at FeedTime 1000 ms is 6 mm/s, 0.24 mm/rev at
    1500 rpm; the plunge at F50 comes down at 50 mm/s."""
    program = read_power_pmac(OLD_PMAC_X_Z)
    cut = program.section()
    assert cut[0].rate == pytest.approx(6.0)  # mm/s
    revolutions = cut[0].seconds * 1500.0 / 60.0
    assert abs(cut[0].end[0] - cut[0].start[0]) / revolutions == pytest.approx(0.24, rel=0.02)
    with pytest.raises(AssertionError, match="plunge runs at 50 mm/s"):
        check_units(program, Asked(feed=0.004, rpm=1500.0, two_axis=True, plunge=0.5))
    with pytest.raises(AssertionError, match="where 0.004 was asked"):
        check_units(program, Asked(feed=0.004, rpm=1500.0, two_axis=True))


def test_must_show_pmac_x_z_sphere_at_0_004_mm_rev_and_1500_rpm(inputs, tmp_path):
    """power-pmac and power-pmac-pvt X-Z programs of a sphere: X advances 0.004 mm a
    revolution (within 1 %; it holds to 1e-6) and the plunge is at most the profile's."""
    for form in [f for f in forms() if f.form == "X-Z" and f.dialect.startswith("power")]:
        rows = run_form(form, tmp_path, inputs)
        program = read_power_pmac(next(tmp_path.rglob(f"*{form.dialect}-x-z/part.pmc"))
                                  .read_text())
        read = check_units(program, Asked(feed=0.004, rpm=1500.0, two_axis=True, plunge=0.2),
                           rtol=1e-6)
        low, high = read["feed_mm_rev"]
        assert 0.004 * (1 - 1e-6) <= low <= high <= 0.004 * (1 + 1e-6)
        assert read["plunge"] <= 0.2 * (1 + 1e-9)
        assert all(row[-1] for row in rows)


@pytest.mark.parametrize("form", forms(), ids=lambda f: f"{f.dialect}: {f.form}")
def test_every_form_reads_as_asked(form, inputs, tmp_path):
    rows = run_form(form, tmp_path, inputs)
    words = {row[2].split(",")[0] for row in rows}
    assert rows and all(row[-1] for row in rows)
    # every program says how fast it plunges and retracts, and how its cut is timed
    assert {"F (plunge)", "F (retract)"} <= words
    assert words & {"tm (ms) per move", "G95 F along each line", "G93 F (1/min)",
                    "G94 F (mm/min of X-Z)", "spline/pvt T (ms)", "all times: cycle"}


def test_a_pvt_program_read_under_another_feed_time_is_caught(inputs, tmp_path):
    """PVT velocities are per FeedTime: a program written for 1000 ms and read by a
    controller set to 60000 ms moves 60x slower than its positions say; the X-Z program's
    tm moves do not depend on FeedTime, its F words do (60x slower: the safe side)."""
    pvt = next(f for f in forms() if f.dialect == "power-pmac-pvt"
               and f.form == "three-axis, timed")
    run_form(pvt, tmp_path, inputs)
    text = next(tmp_path.rglob("power-pmac-pvt-three-axis-timed/part.pmc")).read_text()
    assert "Coord[x].FeedTime = 1000 ms" in text
    assert pvt_velocity_ratio(read_power_pmac(text, 1000.0)) == pytest.approx(1.0, abs=1e-3)
    assert pvt_velocity_ratio(read_power_pmac(text, 60000.0)) == pytest.approx(1 / 60, rel=1e-3)
    xz = next(f for f in forms() if f.dialect == "power-pmac" and f.form == "X-Z")
    run_form(xz, tmp_path, inputs)
    text = next(tmp_path.rglob("power-pmac-x-z/part.pmc")).read_text()
    slow = read_power_pmac(text, 60000.0)
    read = check_units(slow, Asked(feed=0.004, rpm=1500.0, two_axis=True), rtol=1e-6)
    assert read["plunge"] == pytest.approx(0.2 / 60.0)


def test_g96_feed_per_revolution_integrates_the_capped_spindle(tmp_path):
    """A G95 move under G96: t = (L / |dx|) / F * integral of dx / n(x), n = min(D, 1000 S
    / (2 pi x)); against the closed form, and rs274 reads the same feed mode and rate."""
    text = ("G18 G21 G90 G8\nG96 D2000 S50 M3\nG00 X9 Z1\nG94 G01 Z0 F30 (plunge)\n"
            "G95 G01 X0 Z-0.3 F0.01\nG94 G01 Z1 F300 (retract)\nM5\nM30\n")
    move = read_gcode(text).section()[0]
    r_c = 1000.0 * 50.0 / (2 * math.pi * 2000.0)
    across = 60.0 / 0.01 * (math.pi * (81.0 - r_c ** 2) / (1000.0 * 50.0) + r_c / 2000.0)
    assert move.seconds == pytest.approx(across * math.hypot(9.0, 0.3) / 9.0, rel=1e-12)
    if linuxcnc.RS274 is not None:
        out = tmp_path / "g96.ngc"
        out.write_text("(tpkern test)\n" + text)
        assert linuxcnc.check_feeds(out, linuxcnc.canonical_moves(out)[2]) == 3


def test_linuxcnc_raises_a_slow_inverse_time_rate_to_its_floor(tmp_path):
    """G93 F = 1 / minutes, but LinuxCNC sets the rate max(0.1, length x F): a block that
    moves 1e-4 mm in a minute runs in 1e-3 minutes there; the reader says so, rs274 too."""
    text = "G90 G21 G18\nG00 X1 Z1 C0\nG93\nG01 X1.0001 C10 F1\nG01 X2.0001 C20 F1\nM30\n"
    slow, normal = read_gcode(text, inverse_time_floor=LINUXCNC_INVERSE_TIME_FLOOR).moves[1:]
    assert slow.seconds == pytest.approx(60.0 * 1e-4 / 0.1) and slow.rate == 0.1
    assert normal.seconds == pytest.approx(60.0)
    assert read_gcode(text).moves[1].seconds == pytest.approx(60.0)  # RS-274 as written
    if linuxcnc.RS274 is not None:
        out = tmp_path / "floor.ngc"
        out.write_text("(tpkern test)\n" + text)
        assert linuxcnc.check_feeds(out, linuxcnc.canonical_moves(out)[2]) == 2


def test_a_wrong_rate_is_caught_against_rs274(tmp_path):
    """The comparison can fail: a G94 F that rs274 reads as written, the units reader
    told otherwise (its floor applied where none is)."""
    if linuxcnc.RS274 is None:
        pytest.skip("LinuxCNC's rs274 (Debian linuxcnc-uspace) is not installed")
    out = tmp_path / "rate.ngc"
    out.write_text("(tpkern test)\nG90 G21 G18\nG00 X1 Z1 C0\nG94 G01 X2 F0.05\nM30\n")
    assert linuxcnc.check_feeds(out, linuxcnc.canonical_moves(out)[2]) == 1
    out.write_text("(tpkern test)\nG90 G21 G18\nG00 X1 Z1 C0\nG93 G01 X1.00001 F1\nM30\n")
    output = linuxcnc.canonical_moves(out)[2].replace("SET_FEED_RATE(0.1000)",
                                                      "SET_FEED_RATE(0.0000)")
    with pytest.raises(AssertionError, match="rs274's feed rate 0.0"):
        linuxcnc.check_feeds(out, output)
    out.unlink()  # not left for the fixture that reads every program a test wrote


@pytest.mark.parametrize("table, text, field", [
    ("feeds", "plunge = -0.5", "feeds.plunge"),
    ("feeds", "rapid = 5.0", "feeds.rapid"),
    ("controller", "feed_time_ms = 0", "controller.feed_time_ms")])
def test_bad_feeds_and_controller_fields_are_refused_by_name(tmp_path, table, text, field):
    profile = tmp_path / "bad.toml"
    profile.write_text(f"name = 'bad'\n[{table}]\n{text}\n")
    with pytest.raises(CloudFormatError, match=field.replace(".", r"\.")):
        read_profile(profile)


def test_feeds_stay_within_the_slides_velocity(tmp_path):
    from tpkern.controller.machine import MoveFeeds, move_feeds

    assert move_feeds(None) == MoveFeeds()
    profile = tmp_path / "p.toml"
    profile.write_text("[axes.Z]\nvelocity = 2.0\n[axes.X]\nvelocity = 20.0\n"
                       "[feeds]\nplunge = 50.0\n")
    feeds = move_feeds(read_profile(profile))
    assert feeds.plunge == pytest.approx(0.98 * 2.0) and feeds.approach == pytest.approx(1.96)
    assert np.isclose(feeds.retract, 1.96)
