"""The command line says what the machine will cut: predicted executed error, --tolerance,
--precompensate, --machine, and simulate with the dialect's motion."""
import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from tpkern.controller.machine import EXAMPLE_PROFILE
from tpkern.io import read_toolpath
from tpkern.io.store import recorded_program
from tpkern.paper.accuracy import z1_cloud
from tpkern.testing.conformance import AXES
from tpkern_cli import app

RUNNER = CliRunner()
COMMON = ["--tool-radius", "1", "--feed", "0.2", "--r-out", "6"]


@pytest.fixture(scope="module")
def cloud(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("execution")
    np.save(tmp / "z1.npy", z1_cloud(1.0, 6e4, radius=7.5))
    return tmp


def run(*args):
    result = RUNNER.invoke(app, [str(a) for a in args])
    return result


def predicted(output):
    found = re.search(r"e_max\s+([0-9.e+-]+)\s+nm,\s+e_mean\s+([0-9.e+-]+)\s+nm", output)
    assert found, output
    return float(found.group(1)), float(found.group(2))


def test_summary_predicts_what_the_spline_controller_cuts(cloud):
    raw = run("toolpath", cloud / "z1.npy", "-o", cloud / "raw.pmc", "--dialect", "power-pmac",
              "--precompensate", "none", *COMMON)
    assert raw.exit_code == 0, raw.output
    e_raw, _ = predicted(raw.output)
    flat = " ".join(raw.output.split())
    assert e_raw > 100 and "will cut up to" in flat and "pre-compensate 'exact'" in flat
    exact = run("toolpath", cloud / "z1.npy", "-o", cloud / "exact.pmc", "--dialect",
                "power-pmac", "--decimals", "7", *COMMON)
    assert exact.exit_code == 0, exact.output
    e_exact, _ = predicted(exact.output)
    assert e_exact < 1.0 and "pre-compensation exact" in " ".join(exact.output.split())
    text = (cloud / "exact.pmc").read_text()
    assert "// motion: uniform cubic B-spline" in text and "// lead-in and lead-out" in text


def test_gcode_tolerance_picks_the_step_and_the_decimals(cloud):
    result = run("toolpath", cloud / "z1.npy", "-o", cloud / "tol.nc", "--dialect", "gcode",
                 "--tolerance", "2", *COMMON)
    assert result.exit_code == 0, result.output
    e_max, _ = predicted(result.output)
    assert e_max <= 2.0 and re.search(r"budget\s+2\s+nm", result.output)
    step = float(re.search(r"angle\s+step\s+([0-9.e+-]+)\s+deg", result.output).group(1))
    assert step < 0.5
    moves = [AXES.search(line) for line in (cloud / "tol.nc").read_text().splitlines()
             if line.startswith("G01 X")]
    assert len(moves) > 5000
    assert len(moves[10].group(2).split(".")[1]) == 7  # 2 nm budget: 7 decimals


def test_export_refuses_a_program_over_the_budget_and_writes_nothing(cloud):
    result = run("toolpath", cloud / "z1.npy", "-o", cloud / "p.zarr", *COMMON)
    assert result.exit_code == 0, result.output
    refused = run("export", cloud / "p.zarr", "--dialect", "gcode", "-o", cloud / "p.nc",
                  "--tolerance", "1")
    flat = " ".join(refused.output.split())
    assert refused.exit_code == 1 and "over the 1 nm budget" in flat
    assert "a tolerance of 1 nm" in flat and not (cloud / "p.nc").exists()


def test_export_records_the_program_and_simulate_cuts_with_its_motion(cloud):
    result = run("toolpath", cloud / "z1.npy", "-o", cloud / "s.zarr", *COMMON)
    assert result.exit_code == 0, result.output
    raw = run("export", cloud / "s.zarr", "--dialect", "power-pmac", "-o", cloud / "s.pmc",
              "--precompensate", "none")
    assert raw.exit_code == 0, raw.output
    record = recorded_program(cloud / "s.zarr")
    assert record["dialect"] == "power-pmac" and record["options"]["precompensate"] == "none"
    assert read_toolpath(cloud / "s.zarr").tool.radius == 1.0  # the store is still whole
    sim_raw = json.loads(run("simulate", cloud / "s.zarr", "--spacing", "0.1").output)
    assert sim_raw["dialect"]["from"] == "recorded by export"
    sim_exact = json.loads(run("simulate", cloud / "s.zarr", "--spacing", "0.1",
                               "--precompensate", "exact", "--decimals", "7").output)
    # the raw spline cuts inside the points by ~the predicted figure, the exact one does not
    e_raw = record["predicted_executed"]["e_max"]
    assert sim_raw["executed_minus_points"]["max_abs_nm"] > 0.3 * e_raw > 30
    assert sim_exact["executed_minus_points"]["max_abs_nm"] < 0.5
    g01 = json.loads(run("simulate", cloud / "s.zarr", "--spacing", "0.1", "--dialect",
                         "gcode").output)
    assert g01["executed_minus_points"]["max_abs_nm"] > 30  # the chords between the points


def test_machine_profile_report_and_strict(cloud, tmp_path):
    # a profile that bounds the spindle times the program: cycle against the constant speed
    result = run("toolpath", cloud / "z1.npy", "-o", tmp_path / "m.pmc", "--dialect",
                 "power-pmac-pvt", "--machine", EXAMPLE_PROFILE, *COMMON)
    assert result.exit_code == 0, result.output
    flat = " ".join(result.output.split())
    cycle, constant = (float(v) for v in re.search(
        r"schedule .*?cycle ([0-9.]+) s .*? takes ([0-9.]+) s", flat).groups())
    assert cycle < constant and "all velocity and acceleration limits kept" in flat
    # the last PVT move, then linear mode, the retract's own speed, the retract, close
    assert (tmp_path / "m.pmc").read_text().splitlines()[-5].startswith("pvt")
    # one that bounds only Z: one speed, its highest within the profile, --strict above it
    z_only = tmp_path / "z.toml"
    z_only.write_text("name = 'z'\n[axes.Z]\nacceleration = 500.0\n")
    result = run("toolpath", cloud / "z1.npy", "-o", tmp_path / "m.pmc", "--dialect",
                 "power-pmac-pvt", "--machine", z_only, *COMMON)
    assert result.exit_code == 0, result.output
    top = float(re.search(r"highest\s+spindle\s+speed\s+within\s+it\s+([0-9.e+-]+)\s+rpm",
                          result.output).group(1))
    assert top > 20
    strict = run("toolpath", cloud / "z1.npy", "-o", tmp_path / "s.pmc", "--dialect",
                 "power-pmac-pvt", "--machine", z_only, "--strict",
                 "--spindle-rpm", str(3 * top), *COMMON)
    flat = " ".join(strict.output.split())
    assert strict.exit_code == 1 and "exceeds the machine profile" in flat
    assert not (tmp_path / "s.pmc").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text("[axes.Z]\njerk = 'fast'\n")
    result = run("toolpath", cloud / "z1.npy", "-o", tmp_path / "b.pmc", "--dialect",
                 "power-pmac", "--machine", bad, *COMMON)
    flat = " ".join(result.output.split())
    assert result.exit_code == 1 and "axes.Z.jerk must be a number" in flat


def test_tolerance_without_a_dialect_is_an_error(cloud, tmp_path):
    result = run("toolpath", cloud / "z1.npy", "-o", tmp_path / "p.csv", "--tolerance", "1",
                 *COMMON)
    assert result.exit_code == 1 and "name a dialect" in " ".join(result.output.split())


def test_csv_paths_carry_their_tool_to_export_and_simulate(cloud, tmp_path):
    """A CSV path used to come back with a 1 mm nose and a 0.01 mm feed whatever it was
    computed for (export's header said so; simulate cut with it: a 12.5 nm scallop)."""
    result = run("toolpath", cloud / "z1.npy", "-o", tmp_path / "p.csv", "--tool-radius", "0.5",
                 "--feed", "0.2", "--r-out", "6")
    assert result.exit_code == 0, result.output
    path = read_toolpath(tmp_path / "p.csv")
    assert path.tool.radius == 0.5 and path.spiral.feed == 0.2 and path.spiral.r_out == 6.0
    export = run("export", tmp_path / "p.csv", "--dialect", "gcode", "-o", tmp_path / "p.nc",
                 "-q")
    assert export.exit_code == 0, export.output
    header = (tmp_path / "p.nc").read_text()
    assert "nose radius 0.500000 mm" in header and "feed 0.2 mm/rev" in header
    assert "r_out 6.0 mm" in header
    report = json.loads(run("simulate", tmp_path / "p.csv", "--spacing", "0.2").output)
    # the flat scallop of a 0.5 mm nose at 0.2 mm/rev: 0.5 - sqrt(0.25 - 0.01) = 10.1 um
    assert report["scallop_flat_nm"] == pytest.approx((0.5 - np.sqrt(0.25 - 0.01)) * 1e6)
    # a CSV without the record is refused unless the tool is given, and then read
    lines = (tmp_path / "p.csv").read_text().splitlines(keepends=True)
    (tmp_path / "bare.csv").write_text("".join(lines[1:]))
    refused = run("export", tmp_path / "bare.csv", "--dialect", "gcode", "-o", tmp_path / "b.nc")
    assert refused.exit_code == 1 and "tool_radius" in " ".join(refused.output.split())
    given = run("export", tmp_path / "bare.csv", "--dialect", "gcode", "-o", tmp_path / "b.nc",
                "--tool-radius", "0.5", "-q")
    assert given.exit_code == 0, given.output
    bare = read_toolpath(tmp_path / "bare.csv", 0.5)
    assert bare.spiral.feed == pytest.approx(0.2, rel=1e-9) and bare.spiral.r_out == 6.0
    wrong = run("export", tmp_path / "p.csv", "--dialect", "gcode", "-o", tmp_path / "w.nc",
                "--tool-radius", "1.0")
    assert wrong.exit_code == 1 and "computed for tool radius 0.5" in " ".join(wrong.output.split())
