"""The corrective loop in simulation, through `tpkern correct`, and its pieces."""
import json

import numpy as np
import pytest
from typer.testing import CliRunner

import tpkern
from tpkern.correction import form_error
from tpkern.io import read_cloud, write_cloud
from tpkern.surfaces.sampling import cartesian_disc

NOMINAL = tpkern.surfaces.analytic.EvenAsphere(radius=-60.0, conic=-0.6, coefficients=(2e-7,))


def machine_error(x, y):
    """A repeatable form error of the machine, mm: a tool-X-offset cone and its central
    step, a radial thermal drift and some astigmatism; ~0.6 um PV."""
    rho = np.hypot(x, y)
    return (0.15e-3 * rho / 10 + 0.05e-3 * (rho < 0.2) + 0.3e-3 * (rho / 10) ** 2
            + 0.2e-3 * (x * x - y * y) / 100)


def grid_cloud(radius, spacing, z_of_xy):
    xy, grid = cartesian_disc(radius, spacing=spacing)
    return tpkern.Cloud(np.column_stack([xy, z_of_xy(xy[:, 0], xy[:, 1])]), kind="grid", grid=grid)


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("loop")
    rng = np.random.default_rng(7)
    nominal = grid_cloud(10.6, 0.05, NOMINAL.height)
    measured = grid_cloud(10.4, 0.04, lambda x, y: NOMINAL.height(x, y) + machine_error(x, y))
    z = measured.points[:, 2]
    z += rng.normal(0.0, 2e-6, z.size)                       # 2 nm rms noise
    hit = rng.random(z.size) < 0.001                          # 0.1 % outliers of +-200 nm
    z[hit] += 2e-4 * rng.choice([-1.0, 1.0], hit.sum())
    rho = np.hypot(measured.points[:, 0], measured.points[:, 1])
    z[(rho > 4.0) & (rho < 4.08)] = np.nan                    # a ring of dropouts
    write_cloud(nominal, tmp / "nominal.zarr")
    write_cloud(measured, tmp / "measured.zarr")
    from tpkern_cli import app

    result = CliRunner().invoke(app, ["correct", str(tmp / "nominal.zarr"),
                                      str(tmp / "measured.zarr"), "-o", str(tmp / "pass2"),
                                      "--cutoff", "0.8", "--tool-radius", "0.5", "--feed",
                                      "0.05", "--r-out", "10", "--dialect", "gcode",
                                      "--remove", "none"])
    assert result.exit_code == 0, result.output
    return tmp, nominal


def test_one_pass_removes_nine_tenths_of_the_form_error(loop):
    tmp, nominal = loop
    corrected = read_cloud(tmp / "pass2" / "corrected.zarr")
    assert np.isfinite(corrected.points).all()
    x, y = nominal.points[:, 0], nominal.points[:, 1]
    outside_axis = (np.hypot(x, y) >= 0.5) & (np.hypot(x, y) <= 10.0)
    before = machine_error(x, y)[outside_axis]
    # the machine repeats its error on the corrected target
    after = (corrected.points[:, 2] + machine_error(x, y) - nominal.points[:, 2])[outside_axis]
    pv_before, pv_after = np.ptp(before) * 1e6, np.ptp(after) * 1e6
    assert pv_before > 500
    assert pv_after <= 0.1 * pv_before, (pv_before, pv_after)
    report = json.loads((tmp / "pass2" / "report.json").read_text())
    assert report["measured_error"]["pv_nm"] > pv_before  # noise and outliers on top
    assert report["filter"]["filter"] == "robust" and report["filter"]["dropouts_filled"]
    # the G01 program's chords (0.05 mm feed, 1 deg: ~0.6 nm on this gentle asphere) add to
    # what the next pass leaves, by no more than twice their size in PV
    chord = report["executed"]["predicted_executed"]["e_max"]
    assert report["executed"]["dialect"] == "gcode" and 0.1 < chord < 5.0
    assert report["predicted_residual_executed"]["pv_nm"] != report["predicted_residual"]["pv_nm"]
    assert (abs(report["predicted_residual_executed"]["pv_nm"]
                - report["predicted_residual"]["pv_nm"]) <= 2 * chord + 0.01)


def test_no_nan_reaches_the_program(loop):
    tmp, _ = loop
    text = (tmp / "pass2" / "program.nc").read_text()
    assert "nan" not in text.lower() and text.rstrip().endswith("M30")
    for name in ("form_error.png", "filtered_error.png", "predicted_residual.png", "report.html"):
        assert (tmp / "pass2" / name).stat().st_size > 1000


def test_corrected_path_moves_by_minus_gain_times_the_filtered_error(loop):
    tmp, nominal = loop
    corrected = read_cloud(tmp / "pass2" / "corrected.zarr")
    spiral = tpkern.Spiral(r_out=10.0, feed=0.05)
    tool = tpkern.Tool(radius=0.5)
    before = tpkern.generate_toolpath(nominal, tool=tool, spiral=spiral)
    after = tpkern.io.files.read_toolpath(tmp / "pass2" / "toolpath.zarr")
    shift = corrected.points[:, 2] - nominal.points[:, 2]  # = -gain * filtered error
    from tpkern.method.linear import linear_weights

    # on the triangles, as the path interpolates its tool centers (measured_at would take
    # the lattice's cells: bilinear, 1 % of the PV apart on this coarse map)
    expected = linear_weights(nominal.points[:, :2].copy(), np.column_stack(
        [before.cx, before.cy]), outside="nan").apply(shift)
    rho = np.hypot(before.x, before.y)
    # off the axis; and a nose radius from the ring of dropouts (4.0-4.08 mm), which the
    # filter's regression fills (no plane bridges it on the lattice): the nose reads its bend
    ok = (rho >= 0.5) & ((rho < 3.5) | (rho > 4.6))
    pv = np.ptp(shift)
    miss = np.abs((after.z - before.z) - expected)
    worst = np.nanargmax(np.where(ok, miss, np.nan))
    assert miss[ok].max() < 0.01 * pv, (miss[worst], np.hypot(before.x, before.y)[worst])


def test_form_error_removes_piston_and_tilt():
    nominal = grid_cloud(3.0, 0.02, NOMINAL.height)
    tilted = grid_cloud(3.3, 0.02, lambda x, y: NOMINAL.height(x, y) + 1e-4 + 2e-5 * x - 1e-5 * y)
    result = form_error(tilted, nominal, remove=("tilt",))
    assert result.removed["piston"] == pytest.approx(1e-4, abs=1e-8)
    assert result.removed["tilt_x"] == pytest.approx(2e-5, abs=1e-9)
    assert np.nanmax(np.abs(result.error)) < 2e-6  # what is left: interpolation, < 2 nm
    kept = form_error(tilted, nominal)
    assert np.nanmax(np.abs(kept.error)) > 1e-4


def test_form_error_registers_a_lateral_shift():
    # a freeform, so that a shift is no tilt; measured on another lattice
    surface = tpkern.surfaces.analytic.CosineSurface(0.05)
    nominal = grid_cloud(3.0, 0.02, surface.height)
    shifted = grid_cloud(3.3, 0.015, lambda x, y: surface.height(x - 0.01, y + 0.02))
    plain = form_error(shifted, nominal, remove=("tilt",))
    registered = form_error(shifted, nominal, remove=("tilt",), register=True)
    # the measurement sits +0.01 mm in x and -0.02 mm in y from the nominal
    assert registered.registration["dx"] == pytest.approx(0.01, abs=1e-4)
    assert registered.registration["dy"] == pytest.approx(-0.02, abs=1e-4)
    assert np.nanmax(np.abs(registered.error)) < 0.1 * np.nanmax(np.abs(plain.error))


def test_error_and_simulate_commands(loop):
    tmp, nominal = loop
    from tpkern_cli import app

    runner = CliRunner()
    result = runner.invoke(app, ["error", str(tmp / "measured.zarr"), str(tmp / "nominal.zarr"),
                                 "-o", str(tmp / "error.png"), "--json", "-"])
    assert result.exit_code == 0, result.output
    stats = json.loads(result.output)["form_error"]
    summary = runner.invoke(app, ["error", str(tmp / "measured.zarr"),
                                  str(tmp / "nominal.zarr")])
    lines = summary.output.strip().splitlines()
    assert summary.exit_code == 0 and len(lines) <= 40  # a summary, not the record
    assert f"PV {stats['pv_nm']:.2f} nm, RMS {stats['rms_nm']:.2f} nm" in lines[0]
    assert lines[-1].startswith("the full record: --json FILE")
    assert 500 < stats["pv_nm"] < 1500 and (tmp / "error.png").stat().st_size > 1000
    result = runner.invoke(app, ["simulate", str(tmp / "pass2" / "toolpath.zarr"), "--nominal",
                                 str(tmp / "pass2" / "corrected.zarr"), "--spacing", "0.2"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    # the corrected path cuts the corrected surface within its feed marks (0.05 mm feed,
    # 0.5 mm nose: 0.63 um) plus the curvature of the asphere
    assert report["form_error"]["pv_nm"] < 1.2 * report["scallop_flat_nm"] + 1.0


def trefoil_error(x, y):
    """A machine error the other tests do not use: trefoil with a radial ripple, ~0.8 um PV."""
    rho, theta = np.hypot(x, y), np.arctan2(y, x)
    return 0.3e-3 * (rho / 10) ** 3 * np.cos(3 * theta) + 0.1e-3 * np.cos(2 * np.pi * rho / 4)


def test_correction_on_a_real_aperture_with_a_partial_spiral_scan(tmp_path):
    """A nominal height map with NaN outside its circular aperture (the layout of bench/),
    measured by a spiral probe scan over 95 % of the aperture's area: this ended in "82801
    nominal point(s) have no filtered error" (the NaN nodes counted as unmeasured)."""
    from tpkern.io.chunked import write_height_map
    from tpkern.surfaces.sampling import spiral_scan
    from tpkern.types import GridInfo
    from tpkern_cli import app

    radius, h = 10.0, 0.05
    n = int(round(2 * radius / h)) + 1
    x = -radius + h * np.arange(n)
    gx, gy = np.meshgrid(x, x)
    z = NOMINAL.height(gx, gy)
    z[np.hypot(gx, gy) > radius] = np.nan
    write_height_map(tmp_path / "nominal.zarr", iter([z]), GridInfo((-radius, -radius), (h, h),
                                                                    (n, n)), chunk=64)
    scan_radius = radius * np.sqrt(0.95)
    scan = spiral_scan(scan_radius, dr=0.04, ds=0.04)
    measured = np.column_stack([scan, NOMINAL.height(*scan.T) + trefoil_error(*scan.T)])
    np.save(tmp_path / "probe.npy", measured)
    result = CliRunner().invoke(app, ["correct", str(tmp_path / "nominal.zarr"),
                                      str(tmp_path / "probe.npy"), "-o", str(tmp_path / "pass2"),
                                      "--cutoff", "0.8", "--tool-radius", "0.5", "--feed", "0.1",
                                      "--r-out", "9", "--remove", "none", "--dialect", "gcode"])
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "pass2" / "report.json").read_text())
    coverage = report["coverage"]
    assert coverage["measured_fraction"] == pytest.approx(0.95, abs=0.01)
    assert coverage["uncovered_area_mm2"] == pytest.approx(0.05 * np.pi * radius ** 2, rel=0.1)
    corrected = read_cloud(tmp_path / "pass2" / "corrected.zarr").points
    part = np.isfinite(z.ravel())
    assert np.isfinite(corrected[part]).all() and np.isnan(corrected[~part, 2]).all()
    text = (tmp_path / "pass2" / "program.nc").read_text()
    assert "nan" not in text.lower()
    # the next pass: the machine repeats its error on the corrected target
    cx, cy, cz = corrected[part].T
    measured_area = (np.hypot(cx, cy) <= scan_radius - 0.05) & (np.hypot(cx, cy) >= 0.5)
    before = trefoil_error(cx, cy)[measured_area]
    after = (cz + trefoil_error(cx, cy) - NOMINAL.height(cx, cy))[measured_area]
    assert np.ptp(after) <= 0.1 * np.ptp(before), (np.ptp(before) * 1e6, np.ptp(after) * 1e6)
    assert (tmp_path / "pass2" / "correction.png").stat().st_size > 1000


def test_correction_fades_to_zero_over_one_cutoff_beyond_the_measurement():
    from tpkern.correction import correction_on_part

    nominal = grid_cloud(5.0, 0.1, NOMINAL.height)
    x = nominal.points[:, 0]
    error = np.where(x < 0.0, 1e-4, np.nan)          # measured on the left half only
    filtered = np.where(x < 0.0, 1e-4, np.nan)
    correction, report = correction_on_part(nominal, error, filtered, taper=0.8)
    assert np.isfinite(correction).all()
    assert np.all(correction[x < 0.0] == 1e-4)
    from scipy.spatial.distance import cdist

    beyond = x >= 0.0
    gap = np.zeros(len(x))                            # distance to the nearest measured point
    gap[beyond] = cdist(nominal.points[beyond, :2], nominal.points[~beyond, :2]).min(axis=1)
    expected = np.where(gap < 0.8, 0.5 * (1 + np.cos(np.pi * gap / 0.8)), 0.0) * 1e-4
    assert np.allclose(correction[beyond], expected[beyond], atol=1e-15)
    assert np.all(correction[gap >= 0.8] == 0.0)      # one cut-off out: the nominal height
    assert report["measured_fraction"] == pytest.approx(0.5, abs=0.02)


def test_a_pass_that_fails_while_writing_leaves_no_folder(loop, monkeypatch):
    """The output folder used to be filled file by file: a failure left half a pass."""
    import sys

    from tpkern_cli import app

    tmp, _ = loop

    def broken_plot(*args, **kwargs):
        raise RuntimeError("the disc is full")

    monkeypatch.setattr(sys.modules["tpkern.plots"], "plot_form_error", broken_plot)
    result = CliRunner().invoke(app, ["correct", str(tmp / "nominal.zarr"),
                                      str(tmp / "measured.zarr"), "-o", str(tmp / "pass3"),
                                      "--tool-radius", "0.5", "--feed", "0.05", "--r-out", "10",
                                      "--rake-angle", "2", "--interp", "cubic", "--decimals", "7"])
    assert result.exit_code != 0 and "the disc is full" in str(result.exception)
    assert not (tmp / "pass3").exists()
    assert not [p for p in tmp.iterdir() if p.name.startswith(".pass3")]


def test_a_scattered_nominal_is_filtered_on_an_internal_lattice():
    """Filtering needed a gridded nominal: a CAD export's scattered points were refused."""
    from tpkern.correction import correction_on_part, filter_error
    from tpkern.surfaces.sampling import halton_disc

    xy = halton_disc(5.0, 20_000)
    nominal = tpkern.Cloud(np.column_stack([xy, NOMINAL.height(*xy.T)]), kind="scattered")
    smooth = 1e-4 * (xy[:, 0] / 5.0) ** 2 + 5e-5 * xy[:, 1] / 5.0   # long waves: kept
    ripple = 2e-5 * np.sin(2 * np.pi * xy[:, 0] / 0.3)             # 0.3 mm: taken out
    filtered, report = filter_error(nominal, smooth + ripple, cutoff=0.8, method="gaussian",
                                    order=2)
    inner = np.hypot(*xy.T) < 4.0
    assert np.abs(filtered[inner] - smooth[inner]).max() < 2e-6   # 2 nm of the 20 nm ripple
    assert report["scattered"]["lattice_spacing_mm"] > 0
    correction, coverage = correction_on_part(nominal, smooth + ripple, filtered, 0.8)
    assert np.isfinite(correction).all() and coverage["measured_fraction"] == 1.0


def test_correct_takes_the_axes_and_the_tool_offset(tmp_path):
    """`correct --axes auto` on a rotationally symmetric part writes the next program X-Z
    (G95, no C), as `toolpath --axes auto` does; --tool-offset programs X for the tool as
    it is set (the first cut's X shorter by dx at the rim)."""
    import re

    from tpkern.surfaces.analytic import Sphere
    from tpkern_cli import app

    sphere = Sphere(40.0)
    write_cloud(grid_cloud(3.0, 0.05, sphere.height), tmp_path / "nominal.zarr")
    measured = grid_cloud(2.9, 0.04, lambda x, y: sphere.height(x, y) + 2e-5 * (x * x + y * y))
    write_cloud(measured, tmp_path / "measured.zarr")
    outs = {}
    for name, extra in (("xz", ["--axes", "auto"]), ("offset", ["--axes", "auto",
                                                                 "--tool-offset", "0.002,0"])):
        out = tmp_path / name
        result = CliRunner().invoke(app, [
            "correct", str(tmp_path / "nominal.zarr"), str(tmp_path / "measured.zarr"),
            "-o", str(out), "--dialect", "gcode", "--tool-radius", "0.5", "--feed", "0.02",
            "--r-out", "2.5", "--repeatability", "2", *extra])
        assert result.exit_code == 0, result.output
        assert "two-axis program" in " ".join(result.output.split())
        text = (out / "program.nc").read_text()
        assert "G95" in text and not re.search(r"^G0?1 .*C-?\d", text, flags=re.M)
        outs[name] = float(re.findall(r"^G01 X(-?[\d.]+)", text, flags=re.M)[0])
    assert outs["offset"] == pytest.approx(outs["xz"] - 0.002, abs=2e-6)
