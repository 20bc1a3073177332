"""Passes from a blank: a flat stock over a sphere, roughed in passes no deeper than the depth
of cut and never below the finishing offset, read back from the written program; the removed
volume against the closed form; the feed marks' roughness."""
import math
import re
import shutil
import subprocess

import numpy as np
import pytest
from typer.testing import CliRunner

from tpkern.controller.passes import feed_for_roughness, level, rough_count, roughness_nm
from tpkern.surfaces.analytic import EvenAsphere
from tpkern.surfaces.sampling import cartesian_disc
from tpkern.tool.edge import ToolEdge
from tpkern_cli import app

RUNNER = CliRunner()
R, TOOL, R_OUT, STOCK = -40.0, 0.5, 4.0, 0.05
SPHERE = EvenAsphere(radius=R, conic=0.0)
DOC, FINISH = 0.08, 0.01


def tip_height(rho):
    """The tool tip over the convex sphere: the nose center on the sphere of radius
    |R| + r_T about the sphere's center (0, R)."""
    a = abs(R) + TOOL
    return R + np.sqrt(a * a - np.asarray(rho) ** 2) - TOOL


def removed_exactly():
    """int_0^r_out (stock - tip(rho)) 2 pi rho d rho, in closed form."""
    a = abs(R) + TOOL
    return (math.pi * R_OUT ** 2 * (STOCK - R + TOOL)
            - 2.0 * math.pi / 3.0 * (a ** 3 - (a * a - R_OUT ** 2) ** 1.5))


@pytest.fixture(scope="module")
def sphere_cloud(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("passes")
    xy, _ = cartesian_disc(5.0, spacing=0.025)
    np.save(tmp / "sphere.npy", np.column_stack([xy, SPHERE.height(xy[:, 0], xy[:, 1])]))
    return tmp / "sphere.npy"


def passes_of(text):
    """Each pass's (X, Z) moves after its feed per revolution, split at its title."""
    out = {}
    parts = re.split(r"^\(pass (\d+): ([a-z]+)", text, flags=re.M)
    for i in range(1, len(parts), 3):
        number, kind, body = int(parts[i]), parts[i + 1], parts[i + 2]
        feed = body.split("G95", 1)[1]
        moves = re.findall(r"^G01 X(-?[\d.]+) Z(-?[\d.]+)", feed, flags=re.M)
        out[number] = (kind, np.array(moves, dtype=float))
    return out


def test_flat_blank_over_a_sphere(sphere_cloud, tmp_path):
    out = tmp_path / "sphere.ngc"
    result = RUNNER.invoke(app, [str(a) for a in (
        "toolpath", sphere_cloud, "-o", out, "--dialect", "gcode", "--tool-radius", TOOL,
        "--r-out", R_OUT, "--feed", 0.01, "--stock", STOCK, "--depth-of-cut", DOC,
        "--finish-depth", FINISH, "--rough-feed", 0.04, "--tolerance", 1)])
    assert result.exit_code == 0, result.output
    flat = " ".join(result.output.split())
    total = float(re.search(r"passes, [0-9.]+ s, ([0-9.e+]+) mm\^3 removed", flat).group(1))
    assert total == pytest.approx(removed_exactly(), rel=1e-3)
    text = out.read_text()
    passes = passes_of(text)
    kinds = [passes[k][0] for k in sorted(passes)]
    # the sphere falls 0.2 mm to r = 4, plus the stock: ceil((0.05 + 0.2 - 0.01) / 0.08) = 3
    depth = STOCK - tip_height(R_OUT)
    assert kinds == ["rough"] * math.ceil((depth - FINISH) / DOC) + ["finish"]
    previous = None
    for number in sorted(passes):
        kind, moves = passes[number]
        x, z = moves[:, 0], moves[:, 1]
        floor = tip_height(x) + (FINISH if kind == "rough" else 0.0)
        assert np.all(z >= floor - 2e-6), number  # never below the finishing offset
        above = STOCK if previous is None else np.interp(-x, -previous[:, 0], previous[:, 1])
        assert np.all(above - z <= DOC + 2e-6), number  # never deeper than the depth of cut
        previous = moves
    # the finished profile is the sphere's exact envelope (its tool tip)
    assert np.abs(passes[max(passes)][1][:, 1] - tip_height(passes[max(passes)][1][:, 0])
                  ).max() < 2e-6
    if shutil.which("rs274"):
        canon = subprocess.run(["rs274", "-g", str(out)], capture_output=True, text=True,
                               timeout=120)
        assert canon.returncode == 0 and "error" not in canon.stdout.lower()
        assert canon.stdout.count("PROGRAM_END") == 1


def test_one_program_a_pass(sphere_cloud, tmp_path):
    out = tmp_path / "p.pmc"
    result = RUNNER.invoke(app, [str(a) for a in (
        "toolpath", sphere_cloud, "-o", out, "--dialect", "power-pmac", "--tool-radius", TOOL,
        "--r-out", R_OUT, "--feed", 0.02, "--stock", STOCK, "--depth-of-cut", 0.2,
        "--program-per-pass", "--axes", "xzc")])
    assert result.exit_code == 0, result.output
    files = sorted(tmp_path.glob("p_pass*.pmc"))
    # (0.05 + 0.2 - 0.01) / 0.2: two roughing passes and the finishing one
    assert [f.name for f in files] == ["p_pass01.pmc", "p_pass02.pmc", "p_pass03.pmc"]
    assert not out.exists()
    for f in files:
        text = f.read_text()
        assert text.count("open prog") == 1 and text.rstrip().endswith("close")
    # the second pass starts a whole number of turns after the first one ends, forward in C
    ends = [re.findall(r"C(-?[\d.]+)", f.read_text().split("open prog")[1]) for f in files]
    for before, after in zip(ends, ends[1:]):
        assert float(after[0]) >= float(before[-1])


def test_levels_and_counts_by_hand():
    stock, finished = np.array([1.0, 1.0, 0.2]), np.array([0.0, 0.5, 0.3])
    assert rough_count(stock, finished, 0.3, 0.05) == 4  # ceil(0.95 / 0.3)
    assert np.allclose(level(stock, finished, 1, 0.3, 0.05), [0.7, 0.7, 0.2])
    assert np.allclose(level(stock, finished, 4, 0.3, 0.05), [0.05, 0.55, 0.2])


def test_roughness_closed_form_and_with_a_measured_edge():
    assert roughness_nm(0.01, 0.5) == pytest.approx(0.01 ** 2 / 4.0 * 1e6)
    assert feed_for_roughness(roughness_nm(0.013, 0.8), 0.8) == pytest.approx(0.013)
    # a perfect measured edge gives the circle's cusp; a waviness of the edge adds to it
    angles = np.radians(np.linspace(-40.0, 40.0, 161))
    perfect = ToolEdge.from_samples(0.5, 80.0, angles, np.zeros_like(angles), smoothing=1e-9)
    exact = 0.5 - math.sqrt(0.25 - 0.005 ** 2)
    assert roughness_nm(0.01, 0.5, perfect) == pytest.approx(exact * 1e6, rel=2e-3)
    wavy = ToolEdge.from_samples(0.5, 80.0, angles, 2e-5 * np.sin(angles * 200.0),
                                 smoothing=1e-12)
    assert roughness_nm(0.01, 0.5, wavy) > roughness_nm(0.01, 0.5, perfect) + 1.0


def test_timed_passes_are_scheduled_once_each(sphere_cloud, tmp_path, monkeypatch):
    """A three-axis program of passes timed by a machine profile: one schedule a pass (its
    report and its text; the text's pass starts whole turns later, the same schedule with
    C shifted), where each was scheduled twice before."""
    from tpkern.controller import timed
    from tpkern.controller.machine import EXAMPLE_PROFILE

    played = []
    real = timed._play
    monkeypatch.setattr(timed, "_play", lambda *a, **k: played.append(1) or real(*a, **k))
    out = tmp_path / "p.pmc"
    result = RUNNER.invoke(app, [str(a) for a in (
        "toolpath", sphere_cloud, "-o", out, "--dialect", "power-pmac-pvt", "--tool-radius",
        TOOL, "--r-out", 2.0, "--feed", 0.05, "--angle-step", 4, "--stock", STOCK,
        "--depth-of-cut", 0.2, "--axes", "xzc", "--machine", EXAMPLE_PROFILE)])
    assert result.exit_code == 0, result.output
    passes = len(re.findall(r"^// pass \d+: ", out.read_text(), flags=re.M))
    assert passes >= 2 and timed._LAST["program"].timing["rounds"] == 1
    assert len(played) == passes, (len(played), passes)
