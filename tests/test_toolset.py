"""The tool set from the part (tpkern.correction.toolset) and programs for a tool known to be
off (--tool-offset), on twins cut by the model in tpkern.tool.tool_set: a sphere (two-axis)
and a freeform (three-axis), measured on a 25 um lattice with 2 nm noise and, at the centre,
on a 0.5 um lattice over +/-50 um with 1 nm noise. Tolerances: dx within 0.1 um, |dh| within
0.5 um, each inside 2 sigma of its own stated uncertainty; the compensated program's tip
within 1 nm of the nominal tool-center surface outside 20 um of the axis."""
from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from tpkern.correction.toolset import fit_pip, fit_tool_set
from tpkern.errors import ToolpathParameterError
from tpkern.surfaces.analytic import CosineSurface, Sphere, inverse_offset
from tpkern.surfaces.sampling import cartesian_disc
from tpkern.testing.linuxcnc import program_moves
from tpkern.tool.tool_set import ToolSet, parse_tool_offset, programmed, tip_position, twin_heights
from tpkern_cli import app

R_T = 0.5
SET = ToolSet(dx=0.003, dh=-0.008)
STOCK = 0.002  # mm of material the passes leave where the nose never reaches


def twin(surface, symmetric: bool, seed: int = 3, tool_set: ToolSet = SET):
    """(nominal, whole map, centre map) of a part cut with ``tool_set``."""
    rng = np.random.default_rng(seed)
    nominal_xy = cartesian_disc(5.0, spacing=0.05)[0]
    nominal = np.column_stack([nominal_xy, surface.height(*nominal_xy.T)])
    maps = []
    for spacing, half, noise in ((0.025, 5.0, 2e-6), (0.0005, 0.05, 1e-6)):
        xy = cartesian_disc(half, spacing=spacing)[0]
        z = twin_heights(surface.height, xy, tool_set, R_T, STOCK, symmetric=symmetric)
        maps.append(np.column_stack([xy, z + noise * rng.standard_normal(len(xy))]))
    return nominal, maps[0], maps[1]


@pytest.fixture(scope="module")
def sphere_twin():
    return twin(Sphere(40.0), symmetric=True)


@pytest.fixture(scope="module")
def freeform_twin():
    return twin(CosineSurface(0.2), symmetric=False)


def test_the_tip_model_and_its_inverse_agree():
    X = np.array([0.02, 0.5, 3.0])
    C = np.array([10.0, 200.0, 7000.0])
    Xp, Cp = programmed(X, C, SET)
    rho, theta = tip_position(Xp, Cp, SET)
    np.testing.assert_allclose(rho, X, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.degrees(theta), -C, rtol=0, atol=1e-9)


def test_a_sphere_shows_dx_and_its_pip_gives_the_size_of_dh(sphere_twin):
    nominal, whole, centre = sphere_twin
    fit = fit_tool_set(nominal, [("whole.npy", whole), ("centre.npy", centre)])
    assert abs(fit.dx - SET.dx) <= 1e-4 and abs(fit.dx - SET.dx) <= 2 * fit.dx_sigma
    assert not fit.dh_signed  # a sphere turns every side alike
    assert abs(fit.dh - abs(SET.dh)) <= 5e-4 and abs(fit.dh - abs(SET.dh)) <= 2 * fit.dh_sigma
    assert fit.pip["map"] == "centre.npy" and fit.pip["height_um"] == pytest.approx(2.0, abs=0.05)
    assert any(line.startswith("dh's sign") for line in fit.refused)
    assert fit.maps["whole.npy"]["centre"]["why_not"].startswith("whole.npy's lattice (25 um)")
    words = " ".join(fit.correction())
    assert "move the tool -3.0 um in X" in words and "8.0 um nearer centre height" in words


def test_a_freeform_shows_the_sign_of_dh(freeform_twin):
    nominal, whole, centre = freeform_twin
    fit = fit_tool_set(nominal, [("whole.npy", whole), ("centre.npy", centre)])
    assert abs(fit.dx - SET.dx) <= 1e-4 and abs(fit.dx - SET.dx) <= 2 * fit.dx_sigma
    assert fit.dh_signed and fit.dh < 0
    assert abs(fit.dh - SET.dh) <= 5e-4 and abs(fit.dh - SET.dh) <= 2 * fit.dh_sigma
    assert fit.pip["radius_um"] == pytest.approx(8.0, abs=0.1)  # the pip agrees
    assert "raise the tool 8.0 um (it sits 8.0 um below centre" in " ".join(fit.correction())
    assert fit.tool_offset_option() == "0.0030,-0.0080"


def test_a_good_tool_set_is_reported_as_good(sphere_twin):
    nominal, _, _ = sphere_twin
    _, whole, centre = twin(Sphere(40.0), symmetric=True, tool_set=ToolSet(0.0, 0.0))
    fit = fit_tool_set(nominal, [("whole.npy", whole), ("centre.npy", centre)])
    assert abs(fit.dx) <= 2.5 * fit.dx_sigma and fit.correction()[0].startswith("X: leave it")
    assert fit.dh is None and any("no pip taller than" in line for line in fit.refused)


def test_maps_that_cannot_show_dh_say_why_in_one_line(sphere_twin):
    nominal, whole, centre = sphere_twin
    coarse = fit_tool_set(nominal, [("part.npy", whole)])
    (line,) = [r for r in coarse.refused if r.startswith("dh:")]
    assert "coarser than the pip" in line and "\n" not in line
    ring = whole[np.hypot(whole[:, 0], whole[:, 1]) > 1.0]
    away = fit_pip(ring, nominal, "ring.npy")
    assert away["why_not"].startswith("ring.npy does not cover the spindle axis")
    scattered = centre[np.random.default_rng(0).permutation(len(centre))[:3000]]
    scattered[:, :2] += 1e-5 * np.random.default_rng(1).standard_normal((3000, 2))
    assert "not a lattice map" in fit_pip(scattered, nominal, "s.npy")["why_not"]


def test_the_command_reports_and_keeps_the_record(tmp_path, sphere_twin):
    nominal, whole, centre = sphere_twin
    for name, points in (("nominal", nominal), ("whole", whole), ("centre", centre)):
        np.save(tmp_path / f"{name}.npy", points)
    record = tmp_path / "toolset.json"
    result = CliRunner().invoke(app, ["toolset", str(tmp_path / "nominal.npy"),
                                      str(tmp_path / "whole.npy"), str(tmp_path / "centre.npy"),
                                      "--json", str(record)])
    assert result.exit_code == 0, result.output
    import re

    dx = float(re.search(r"^dx ([-+0-9.]+) \+/- ", result.output, re.M).group(1))
    dh = float(re.search(r"^\|dh\| ([0-9.]+) \+/- ", result.output, re.M).group(1))
    assert abs(dx - 3.0) <= 0.01 and abs(dh - 8.0) <= 0.1
    assert "--tool-offset 0.0030,0.0000" in result.output
    import json

    kept = json.loads(record.read_text())
    assert kept["dx_um"] == pytest.approx(3.0, abs=0.01) and kept["dh_sign_shown"] is False


@pytest.mark.parametrize("text", ["0.6,0", "0,-0.5", "1e-3", "a,b"])
def test_an_offset_no_program_can_take_is_refused(text, tmp_path):
    xy, _ = cartesian_disc(1.2, spacing=0.05)
    np.save(tmp_path / "c.npy", inverse_offset(CosineSurface(0.2), xy, R_T))
    out = tmp_path / "c.nc"
    result = CliRunner().invoke(app, ["toolpath", str(tmp_path / "c.npy"), "-o", str(out),
                                      "--dialect", "gcode", "--tool-radius", str(R_T),
                                      "--r-out", "1", "--feed", "0.1", "--tool-offset", text])
    assert result.exit_code != 0 and not out.exists()
    line = result.output.strip().splitlines()[-1]
    assert "--tool-offset" in line


def test_a_profile_with_no_jerk_to_give_is_refused(tmp_path):
    from tpkern.controller.machine import read_profile
    from tpkern.errors import CloudFormatError

    for value in ("0.0", "-5.0"):
        path = tmp_path / "lathe.toml"
        path.write_text(f"[axes.Z]\nvelocity = 10.0\nacceleration = 100.0\njerk = {value}\n")
        with pytest.raises(CloudFormatError, match=r"axes.Z.jerk must be a number > 0"):
            read_profile(path)


def test_parse_tool_offset():
    assert parse_tool_offset("0.003,-0.008") == SET
    assert parse_tool_offset(None) is None
    with pytest.raises(ToolpathParameterError, match="DX,DH in mm"):
        parse_tool_offset("3")


def test_the_compensated_program_puts_the_tip_on_the_part(tmp_path):
    """Read back from the written G-code (our word reader; rs274 reads it too, autouse), each
    move's tip placed by the tool-set model lies on the nominal tool-center surface (z1 is
    one: the cloud is its inverse offset) within 1 nm outside 20 um of the axis; the program
    written without the offset misses by hundreds of nm."""
    z1 = CosineSurface(0.2)
    xy, _ = cartesian_disc(2.1, spacing=0.02)
    np.save(tmp_path / "z1.npy", inverse_offset(z1, xy, R_T))
    misses = {}
    for name, extra in (("offset", ["--tool-offset", "0.003,-0.008"]), ("plain", [])):
        out = tmp_path / f"{name}.nc"
        result = CliRunner().invoke(app, [
            "toolpath", str(tmp_path / "z1.npy"), "-o", str(out), "--dialect", "gcode",
            "--decimals", "7", "--tool-radius", str(R_T), "--r-out", "2", "--feed", "0.05",
            "--angle-step", "2", "--axes", "xzc", *extra])
        assert result.exit_code == 0, result.output
        kinds, xzc, _ = program_moves(out)
        X, Z, C = xzc[np.array([k == "STRAIGHT_FEED" for k in kinds])].T
        rho, theta = tip_position(X, C, SET)
        exact = z1.height(rho * np.cos(theta), rho * np.sin(theta)) - R_T
        misses[name] = float(np.abs(Z - exact)[rho >= 0.02].max())
    assert misses["offset"] <= 1e-6
    assert misses["plain"] >= 1e-4


def test_a_measurement_without_the_axis_is_refused_in_one_line(tmp_path, sphere_twin):
    """No map covers the spindle axis: one line, exit 1, no record written; --no-centre
    takes dx alone."""
    nominal, whole, _ = sphere_twin
    ring = whole[np.hypot(whole[:, 0], whole[:, 1]) > 1.0]
    np.save(tmp_path / "nominal.npy", nominal)
    np.save(tmp_path / "ring.npy", ring)
    record = tmp_path / "toolset.json"
    args = ["toolset", str(tmp_path / "nominal.npy"), str(tmp_path / "ring.npy"), "--json",
            str(record)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 1 and not record.exists()
    said = " ".join(result.output.split())
    assert "no map covers the spindle axis (the nearest point lies 1" in said
    assert len(result.output.strip().splitlines()) <= 3  # one message, wrapped at 80
    result = CliRunner().invoke(app, args + ["--no-centre"])
    assert result.exit_code == 0 and record.exists()
    assert "dx +3.0" in result.output or "dx +2.9" in result.output
