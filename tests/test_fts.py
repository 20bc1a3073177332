"""The fast tool servo's table: its interpolation against cubics, z1's path rebuilt from base
and table, stroke and band against the closed forms of a pure cos(k theta) surface, the
folder on disk read back with numpy and zarr, and the servo limits."""
import json
import re

import numpy as np
import pytest
import zarr
from typer.testing import CliRunner

import tpkern
from tpkern.controller.machine import MachineProfile
from tpkern.fts.table import FtsTable, dz_at, fts_table, reconstructed, servo_report
from tpkern.paper.accuracy import z1_cloud
from tpkern.surfaces.analytic import XYPolynomial, inverse_offset
from tpkern.surfaces.sampling import cartesian_disc
from tpkern_cli import app

NM = 1e-6


def test_the_table_interpolation_reproduces_cubics_in_r_and_theta(rng):
    """A table of g(r) h(theta), g and h cubics, is interpolated exactly (4-point Lagrange),
    off the axis and away from the wrap at 360 deg; ring -1 is ring 1 turned by 180 deg."""
    step, n_theta = 0.1, 72
    r = step * np.arange(30)
    theta = np.arange(n_theta) * 5.0

    def g(x):
        return 1.0 - 0.3 * x + 0.05 * x ** 2 - 0.002 * x ** 3

    def h(t):
        return 0.2 + 0.01 * t - 3e-5 * t ** 2 + 4e-8 * t ** 3

    table = FtsTable(step, np.zeros(len(r)), g(r)[:, None] * h(theta)[None, :])
    rho, angle = rng.uniform(0.25, 2.6, 500), rng.uniform(15.0, 340.0, 500)
    xy = np.column_stack([rho * np.cos(np.radians(angle)), rho * np.sin(np.radians(angle))])
    assert np.abs(dz_at(table, xy) - g(rho) * h(angle)).max() < 1e-13
    # near the axis the stencil takes ring 1 at theta + 180 for ring -1
    fine = np.radians(np.arange(720) * 0.5)
    mirrored = FtsTable(step, np.zeros(len(r)), np.outer(r, np.cos(fine)))  # r cos(theta) = x
    near = np.column_stack([np.full(5, 0.03), np.linspace(-0.02, 0.02, 5)])
    assert np.abs(dz_at(mirrored, near) - near[:, 0]).max() < 1e-11  # the cosine to 4e-12


@pytest.fixture(scope="module")
def z1_table():
    cloud = z1_cloud(1.0, 2.5e5, tool_radius=1.0)
    return fts_table(cloud, tpkern.Tool(1.0), tpkern.Spiral(r_out=10.0, feed=0.01))


def test_base_and_table_give_z1s_path_within_1_nm(z1_table):
    """z1 (b = 1, r <= 10 mm): base + table by the table's own interpolation equal the
    path's tool-center height at all its spiral points within 1 nm (0.02 nm measured), and
    half a column away from them (0.07 nm, N_theta = 720)."""
    table, path, check = z1_table
    assert table.dz.shape == (1001, 720)
    assert np.abs(table.dz.mean(axis=1)).max() < 1e-15  # the base is each ring's mean
    rebuilt = reconstructed(table, np.column_stack([path.x, path.y]))
    assert np.abs(rebuilt - path.z).max() < 1.0 * NM
    assert check["max_abs_nm"] == pytest.approx(np.abs(rebuilt - path.z).max() / NM)
    assert check["between_columns_max_abs_nm"] < 1.0
    assert check["spiral_points"] == len(path) == 360001


def harmonic_surface(amplitude, k, radius):
    """A (r / R)^k cos(k theta) as a polynomial in x, y (k = 3: x^3 - 3 x y^2)."""
    assert k == 3
    a = amplitude / radius ** 3
    return XYPolynomial({(3, 0): a, (1, 2): -3 * a})


def test_stroke_and_band_of_a_pure_cos_k_theta_surface():
    """Tool centers on A (r / R)^3 cos(3 theta), A = 5 um, R = 4 mm: stroke 2 A (the
    outermost ring, r = R), one harmonic, k = 3, of amplitude A: its band 3 rpm / 60 Hz,
    peak velocity k Omega A and acceleration (k Omega)^2 A."""
    amplitude, k, radius, rpm = 5e-3, 3, 4.0, 600.0
    xy, _ = cartesian_disc(4.8, spacing=0.02)
    cloud = inverse_offset(harmonic_surface(amplitude, k, radius), xy, 0.5)
    table, _, _ = fts_table(cloud, tpkern.Tool(0.5), tpkern.Spiral(r_out=radius, feed=0.02),
                            n_theta=360)
    assert table.radii[-1] == pytest.approx(radius)
    servo = servo_report(table, rpm)
    omega = 2 * np.pi * rpm / 60
    assert servo["stroke_um"] == pytest.approx(2 * amplitude * 1e3, abs=1e-3)  # 1 nm
    assert servo["highest_harmonic"] == servo["largest_harmonic"] == k
    assert servo["largest_amplitude_um"] == pytest.approx(amplitude * 1e3, abs=1e-3)
    assert servo["band_hz"] == pytest.approx(k * rpm / 60)
    assert servo["peak_velocity_mm_s"] == pytest.approx(k * omega * amplitude, rel=1e-3)
    assert servo["peak_acceleration_mm_s2"] == pytest.approx((k * omega) ** 2 * amplitude,
                                                             rel=1e-3)
    limits = MachineProfile(fts={"stroke": 0.008, "bandwidth": 20.0})
    judged = servo_report(table, rpm, limits)
    assert judged["stroke_ok"] is False and judged["band_ok"] is False  # 10 um, 30 Hz
    assert judged["rpm_max_for_band"] == pytest.approx(400.0)


def test_the_command_writes_a_folder_other_readers_read(tmp_path):
    """tpkern fts-table: the CSV read by numpy, the zarr by zarr, equal to 1e-10 mm (the
    CSV's decimals); the metadata; the base program's Z the base at its X (its lines
    parsed); --strict with a profile the table exceeds writes nothing."""
    xy, _ = cartesian_disc(3.0, spacing=0.03)
    np.save(tmp_path / "cloud.npy", inverse_offset(harmonic_surface(2e-3, 3, 2.0), xy, 0.5))
    runner = CliRunner()
    args = ["fts-table", str(tmp_path / "cloud.npy"), "--tool-radius", "0.5", "--r-out", "2",
            "--feed", "0.02", "--n-theta", "180", "--spindle-rpm", "60"]
    done = runner.invoke(app, args + ["-o", str(tmp_path / "fts")])
    assert done.exit_code == 0, done.output
    assert "stroke 4 um, harmonics up to k = 3" in done.output
    assert "base program:\ntwo-axis program (power-pmac)" in done.output
    folder = tmp_path / "fts"
    meta = json.loads((folder / "fts.json").read_text())
    # the base program is X-Z (the spindle in velocity mode at the table's speed), its
    # straight lines within 1 nm of the base
    executed = meta["base_execution"]
    assert executed["two_axis"] and executed["chord_nm"] <= 1.0
    assert executed["spindle"]["rpm_cap"] == 60.0
    assert meta["n_theta"] == 180 and meta["radial_step_mm"] == 0.02 and meta["rings"] == 101
    assert meta["theta_zero"] == "the workpiece's +x axis" and "C = -theta" in \
        meta["theta_direction"]
    lines = (folder / "fts_table.csv").read_text().splitlines()
    header = next(line for line in lines if not line.startswith("#"))
    assert header.split(",")[:3] == ["r_mm", "base_mm", "0.000000"]
    rows = np.loadtxt(folder / "fts_table.csv", delimiter=",", skiprows=lines.index(header) + 1)
    group = zarr.open_group(str(folder / "fts_table.zarr"), mode="r")
    assert np.abs(rows[:, 2:] - group["dz_mm"][...]).max() < 1e-10
    assert np.abs(rows[:, 0] - group["r_mm"][...]).max() < 1e-10
    assert group.attrs["tpkern"]["interpolation"].startswith("4-point Lagrange")
    program = (folder / meta["base_program"]).read_text()
    assert not re.search(r"\bC-?\d", program.split("open prog")[1])  # no C: X and Z only
    assert "velocity mode at 60 rpm" in program
    moves = np.array([[float(v) for v in m] for m in re.findall(
        r"^tm\d+\.\d+ X(-?\d+\.\d+) Z(-?\d+\.\d+)$", program, flags=re.M)])
    assert len(moves) >= 2  # this base is flat: the fewest points its chord allows
    # Z is the tip over the base at X (the surface's +-2 um of cos 3 theta is the servo's)
    base_tip = np.interp(moves[:, 0], group["r_mm"][...], group["base_mm"][...]) - 0.5
    assert np.abs(moves[:, 1] - base_tip).max() <= 1.5e-6  # 6 decimals, a linear reading
    profile = tmp_path / "servo.toml"
    profile.write_text("[fts]\nstroke = 0.002\nbandwidth = 1.0\n")
    refused = runner.invoke(app, args + ["-o", str(tmp_path / "refused"), "--machine",
                                         str(profile), "--strict"])
    assert refused.exit_code != 0 and "stroke and band exceed" in refused.output
    assert not (tmp_path / "refused").exists()
