"""Two-axis programs: a rotationally symmetric surface is cut with X and Z alone, the spindle
in velocity mode. The programs are read by pygcode and by LinuxCNC's standalone interpreter
rs274 (skipped where it is not installed), their moves against the exact envelope of the
analytic surface; a freeform is refused by name; the cycle time against the three-axis one."""
import re
import shutil
import subprocess

import numpy as np
import pytest
from typer.testing import CliRunner

from tpkern.controller.machine import EXAMPLE_PROFILE
from tpkern.controller.two_axis import cycle_time, spindle_rpm
from tpkern.paper.accuracy import z1_cloud
from tpkern.surfaces.analytic import EvenAsphere
from tpkern.surfaces.sampling import cartesian_disc
from tpkern.testing.program_units import Asked, check_units, read_gcode, read_power_pmac
from tpkern.testing.reference import exact_envelope_height
from tpkern_cli import app

RUNNER = CliRunner()
ASPHERE = EvenAsphere(radius=-50.0, conic=-1.0)
TOOL = 0.5
COMMON = ["--tool-radius", str(TOOL), "--feed", "0.02", "--r-out", "4"]


@pytest.fixture(scope="module")
def clouds(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("two_axis")
    xy, _ = cartesian_disc(5.0, spacing=0.02)
    np.save(tmp / "asphere.npy", np.column_stack([xy, ASPHERE.height(xy[:, 0], xy[:, 1])]))
    np.save(tmp / "z1.npy", z1_cloud(1.0, 6e4, radius=5.0))
    return tmp


def run(*args):
    return RUNNER.invoke(app, [str(a) for a in args])


def gcode_moves(text):
    """X, Z of every G01 move after the G95 (feed per revolution), read with pygcode."""
    import pygcode

    moves, feeding, state = [], False, {}
    for raw in text.splitlines():
        block = pygcode.Line(raw).block
        words = {w.letter: float(w.value) for w in block.words}
        codes = [str(g) for g in block.gcodes]
        if any(code.startswith("G95") for code in codes):
            feeding = True
        state.update({k: v for k, v in words.items() if k in "XZ"})
        if any(code.startswith("G94") for code in codes):
            feeding = False
        if feeding and words.get("G") == 1.0 and ("X" in words or "Z" in words):
            moves.append([state["X"], state["Z"]])
        assert "C" not in words, raw
    return np.asarray(moves)


def test_auto_writes_an_x_z_program_of_the_asphere(clouds, tmp_path):
    out = tmp_path / "asphere.ngc"
    result = run("toolpath", clouds / "asphere.npy", "-o", out, "--dialect", "gcode",
                 "--machine", EXAMPLE_PROFILE, *COMMON)
    assert result.exit_code == 0, result.output
    flat = " ".join(result.output.split())
    assert "two-axis program (gcode)" in flat and "2000 rpm" in flat
    text = out.read_text()
    assert "G97 S2000 M3" in text and "G95 (feed per revolution" in text
    assert " C" not in text.split("G18")[1]
    # read as RS-274 reads G95: X advances 0.02 mm every revolution at 2000 rpm
    read = check_units(read_gcode(text), Asked(feed=0.02, rpm=2000.0, two_axis=True,
                                               plunge=0.5, retract=5.0), rtol=1e-6)
    assert read["cycle_s"] == pytest.approx(4.0 / (0.02 * 2000 / 60.0), rel=1e-3)
    moves = gcode_moves(text)
    # every move on the exact envelope of the asphere (the tool tip: center - r_T)
    exact = exact_envelope_height(ASPHERE, np.column_stack([moves[:, 0], 0 * moves[:, 0]]),
                                  TOOL) - TOOL
    assert np.abs(moves[:, 1] - exact).max() < 1e-6 + 5e-7  # the path's 1 nm and rounding
    # between the points the chord: the header's figure, within the 1 nm default
    chord = float(re.search(r"chord within ([0-9.e-]+) nm", text).group(1))
    assert chord <= 1.0
    stated = float(re.search(r"\(cycle ([0-9.]+) s\)", text).group(1))
    # at 2000 rpm and 0.02 mm/rev the 4 mm take 4 / (0.02 * 2000 / 60) = 6 s
    assert stated == pytest.approx(4.0 / (0.02 * 2000 / 60.0), rel=1e-3)


@pytest.mark.skipif(shutil.which("rs274") is None,
                    reason="LinuxCNC's standalone interpreter rs274 (Debian linuxcnc-uspace) "
                           "is not installed")
def test_linuxcnc_reads_the_x_z_program_move_for_move(clouds, tmp_path):
    out = tmp_path / "asphere.ngc"
    result = run("toolpath", clouds / "asphere.npy", "-o", out, "--dialect", "gcode",
                 "--axes", "xz", *COMMON)
    assert result.exit_code == 0, result.output
    canon = subprocess.run(["rs274", "-g", str(out)], capture_output=True, text=True,
                           timeout=120)
    assert canon.returncode == 0 and "error" not in canon.stdout.lower(), canon.stdout[-2000:]
    assert "SET_FEED_MODE(0, 1)" in canon.stdout  # units per revolution
    feeds = re.findall(r"STRAIGHT_FEED\(([^)]*)\)", canon.stdout)
    xyzabc = np.array([[float(v) for v in f.split(",")] for f in feeds])
    moves = gcode_moves(out.read_text())
    # the plunge, every profile move, the retract
    assert xyzabc.shape[0] == moves.shape[0] + 2
    assert np.abs(xyzabc[1:-1, 0] - moves[:, 0]).max() <= 5e-5 + 1e-12  # 4 decimals printed
    assert np.abs(xyzabc[1:-1, 2] - moves[:, 1]).max() <= 5e-5 + 1e-12
    assert np.all(xyzabc[:, 5] == 0.0)  # no C


def test_xz_is_refused_for_a_freeform_naming_where(clouds, tmp_path):
    out = tmp_path / "z1.ngc"
    result = run("toolpath", clouds / "z1.npy", "-o", out, "--dialect", "gcode", "--axes", "xz",
                 *COMMON)
    flat = " ".join(result.output.split())
    assert result.exit_code == 1 and "--axes xz needs a rotationally symmetric surface" in flat
    assert re.search(r"vary by up to [0-9.e+]+ nm around the ring at radius [0-9.]+ mm", flat)
    assert not out.exists()
    auto = run("toolpath", clouds / "z1.npy", "-o", out, "--dialect", "gcode", *COMMON)
    assert auto.exit_code == 0 and " C" in out.read_text().split("G93")[1][:200]


def test_pmac_x_z_program_names_the_spindle_command(clouds, tmp_path):
    out = tmp_path / "asphere.pmc"
    result = run("toolpath", clouds / "asphere.npy", "-o", out, "--dialect", "power-pmac",
                 "--machine", EXAMPLE_PROFILE, *COMMON)
    assert result.exit_code == 0, result.output
    text = out.read_text()
    assert "velocity mode at 2000 rpm" in text and "Coord[x].FeedTime = 1000 ms" in text
    assert not re.search(r"\bC-?\d", text.split("open prog")[1])
    # each move timed (tm, ms): 0.02 mm of X a revolution at 2000 rpm, under any FeedTime
    for feed_time in (1000.0, 60000.0):
        read = check_units(read_power_pmac(text, feed_time), Asked(feed=0.02, rpm=2000.0,
                                                                   two_axis=True), rtol=1e-6)
        assert read["cycle_s"] == pytest.approx(4.0 / (0.02 * 2000 / 60.0), rel=1e-3)


def test_constant_surface_speed_time_integrates_the_capped_rpm():
    """n(r) = min(cap, 1000 v / (2 pi r)): t = 60 / f [int_{r_c}^{R} 2 pi r / (1000 v) dr
    + r_c / cap], r_c the radius where the cap starts."""
    from tpkern.controller.two_axis import RadialProfile

    profile = RadialProfile(X=np.array([9.0, 0.0]), Z=np.zeros(2), feed=0.01, chord_nm=0.0,
                            variation={})
    cap, v = 2000.0, 50.0
    r_c = 1000.0 * v / (2 * np.pi * cap)
    expected = 60.0 / 0.01 * (np.pi * (81.0 - r_c ** 2) / (1000.0 * v) + r_c / cap)
    assert cycle_time(profile, cap, v) == pytest.approx(expected, rel=1e-6)
    assert spindle_rpm(np.array([9.0]), cap, v)[0] == pytest.approx(1000 * v / (2 * np.pi * 9))


@pytest.mark.parametrize("given, rpm, whence", [
    ((), 1000.0, "the X-Z default, 1000 rpm: set it with --spindle-rpm or --machine"),
    (("--spindle-rpm", "20"), 20.0, "--spindle-rpm"),
])
def test_without_a_profile_an_x_z_program_turns_at_a_lathes_speed_and_says_why(
        clouds, tmp_path, given, rpm, whence):
    """No --machine and no --spindle-rpm: the slow tool servo's 20 rpm would make an X-Z
    finishing pass 50 times longer than any lathe runs it; 1000 rpm, stated in the summary
    and the header with how to set it. Stated, the user's speed is kept."""
    out = tmp_path / "asphere.ngc"
    result = run("toolpath", clouds / "asphere.npy", "-o", out, "--dialect", "gcode",
                 *given, *COMMON)
    assert result.exit_code == 0, result.output
    flat = " ".join(result.output.split())
    assert f"at {rpm:g} rpm ({whence})" in flat
    text = out.read_text()
    assert f"the speed from {whence}" in " ".join(text.split())
    read = check_units(read_gcode(text), Asked(feed=0.02, rpm=rpm, two_axis=True,
                                               plunge=0.5, retract=5.0), rtol=1e-6)
    assert read["cycle_s"] == pytest.approx(4.0 / (0.02 * rpm / 60.0), rel=1e-3)
