"""The corrective loop on a machine that does not repeat (tpkern.testing.machine_twin), the
six-degree-of-freedom registration, and the gains by band."""
import numpy as np
import pytest

from tpkern.correction.form_error import AXIS_EXCLUSION_MM, grid_indices
from tpkern.correction.registration import NAMES, register_rigid, rotation
from tpkern.surfaces.analytic import EvenAsphere, Sphere, TiltedPlane, XYPolynomial
from tpkern.surfaces.sampling import cartesian_disc
from tpkern.testing.machine_twin import MachineTwin, floor_rms_nm, loop_on_twin
from tpkern.types import Cloud

FREEFORM = XYPolynomial({(2, 0): 0.004, (0, 2): 0.002, (1, 1): 0.001, (3, 0): 2e-4,
                         (1, 2): -3e-4})


def measured_as(surface, motion, radius=5.3, spacing=0.08, noise_nm=2.0):
    """The part measured in its own frame moved by ``motion`` (NAMES order): an instrument
    point q sees the part point n with q = R n + t."""
    xy, _ = cartesian_disc(radius, spacing=spacing)
    rot = rotation(*motion[3:])
    # q = R n + t: solve n for each q's (x, y) by fixed-point steps (tilts are small)
    n = xy.copy()
    for _ in range(6):
        full = np.column_stack([n, surface.height(n[:, 0], n[:, 1])])
        q = full @ rot.T + motion[:3]
        n = n + (xy - q[:, :2])
    full = np.column_stack([n, surface.height(n[:, 0], n[:, 1])])
    z = (full @ rot.T + motion[:3])[:, 2]
    return np.column_stack([xy, z + np.random.default_rng(0).normal(0, noise_nm * 1e-6,
                                                                    len(xy))])


def test_a_turned_and_shifted_freeform_is_registered_within_its_uncertainty():
    """Turned by 2 deg, shifted by 50 um (and tilted, lifted): clocking to 0.01 deg and the
    shift to 0.5 um, every parameter within twice its stated standard uncertainty."""
    xy, grid = cartesian_disc(5.0, spacing=0.05)
    nominal = Cloud(FREEFORM.sample(xy), kind="grid", grid=grid)
    truth = np.array([0.05, -0.03, 2e-4, 3e-5, -2e-5, np.radians(2.0)])
    found = register_rigid(measured_as(FREEFORM, truth), nominal.points,
                           grid_indices(nominal))
    assert found.unobservable == ()
    error = np.array([found.values[n] for n in NAMES]) - truth
    u = np.array([found.uncertainty[n] for n in NAMES])
    assert abs(np.degrees(error[5])) < 0.01 and np.abs(error[:2]).max() < 0.5e-3
    assert np.all(np.abs(error) <= 2 * u), (error, u)
    assert np.all(u > 0)


@pytest.mark.parametrize("surface, unseen", [
    (EvenAsphere(50.0, -0.5, (1e-5,)), {"clocking"}),     # rotationally symmetric
    (TiltedPlane(1.0), {"clocking", "dx", "dy"}),         # a plane: its shifts are a piston
    (Sphere(50.0), {"clocking", "dx", "dy"}),             # a sphere's shift is one of its tilts
])
def test_what_the_surface_cannot_show_is_reported_not_fitted(surface, unseen):
    xy, _ = cartesian_disc(5.0, spacing=0.1)
    found = register_rigid(measured_as(surface, np.array([0.01, 0, 0, 0, 0, 0])),
                           surface.sample(xy))
    assert set(found.unobservable) == unseen
    assert all(found.values[n] == 0.0 and found.uncertainty[n] == 0.0 for n in unseen)
    report = found.as_report()
    assert all(not report[n]["observable"] for n in unseen)


TWINS = 8  # machines, each its own seed: the floor's realisations vary from cut to cut


@pytest.fixture(scope="module")
def twin_runs():
    """Every twin's loops: adaptive with 1 part a pass (the shop's stated repeatability) and
    3 parts a pass, and gain 1 in every band with 1 part a pass; the last pass's residual
    over the floor of the parts it judges, and every pass's PVs."""
    xy, grid = cartesian_disc(5.0, spacing=0.125)
    nominal = Cloud(FREEFORM.sample(xy), kind="grid", grid=grid)
    area = np.hypot(*xy.T) >= AXIS_EXCLUSION_MM
    runs = []
    for seed in range(TWINS):
        twin = MachineTwin(FREEFORM, measure_spacing=0.11, seed=seed)
        floor = floor_rms_nm(twin, xy[area])
        runs.append({"one": loop_on_twin(twin, nominal, xy, area, 1, repeatability_nm=floor),
                     "three": loop_on_twin(twin, nominal, xy, area, 3),
                     "fixed": loop_on_twin(twin, nominal, xy, area, 1, adaptive=False)})
    return runs


def test_the_loop_reaches_the_non_repeatable_floor(twin_runs):
    """After 3 passes, on 8 twins: 3 parts a pass, every twin within 1.15x the floor; 1 part a
    pass, the median within 1.15x (sqrt(1 + 1/3) = 1.155 is what averaging three parts' own
    errors allows in expectation, where they all lie in the corrected band); a loop of gain 1
    stays above 1.35x at the median and is worse on most twins; PV never rises from one pass
    to the next beyond its scatter over parts cut with one program."""
    last = {kind: np.array([run[kind][0][-1] for run in twin_runs]) for kind in twin_runs[0]}
    assert all(run["one"][0][0] > 1.5 for run in twin_runs)  # there is something to correct
    assert last["three"].max() <= 1.15, last["three"]
    assert np.median(last["one"]) <= 1.15, last["one"]
    assert np.median(last["fixed"]) >= 1.35, last["fixed"]
    assert (last["one"] < last["fixed"]).sum() >= TWINS - 2, (last["one"], last["fixed"])
    for run in twin_runs:
        for _ratios, pv in (run["one"], run["three"]):
            scatter = float(np.std(pv[-1]))  # PV over the parts cut with one program
            means = [np.mean(p) for p in pv]
            assert all(b <= a + 3 * scatter for a, b in zip(means, means[1:])), means


@pytest.fixture(scope="module")
def loop_files(tmp_path_factory):
    """A nominal height map on disk and the twin's measurements of two passes' parts."""
    from tpkern.io.files import write_cloud

    folder = tmp_path_factory.mktemp("loop")
    xy, grid = cartesian_disc(3.0, spacing=0.1)
    nominal = Cloud(FREEFORM.sample(xy), kind="grid", grid=grid)
    write_cloud(nominal, folder / "nominal.zarr")
    twin = MachineTwin(FREEFORM, aperture=3.0, measure_spacing=0.09)
    parts = [twin.cut(nominal, i) for i in range(2)]
    files = []
    for i, part in enumerate(parts):
        np.save(folder / f"m{i}.npy", part.measure(i))
        files.append(folder / f"m{i}.npy")
    return folder, files


def loop_cli(*args):
    from typer.testing import CliRunner

    from tpkern_cli import app

    return CliRunner().invoke(app, ["loop", *map(str, args)])


def started_loop(loop_files, out):
    folder, files = loop_files
    result = loop_cli("init", folder / "nominal.zarr", "-o", out, "--feed", "0.1",
                      "--angle-step", "5", "--tool-radius", "0.5", "--dialect", "gcode")
    assert result.exit_code == 0, result.output
    result = loop_cli("add", out, *files)
    assert result.exit_code == 0, result.output
    return out


def tree_bytes(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_a_loop_folder_keeps_every_pass_and_refuses_a_hand_edit(loop_files, tmp_path):
    loop = started_loop(loop_files, tmp_path / "loop")
    result = loop_cli("next", loop)
    assert result.exit_code == 0, result.output
    assert "gains" in result.output and "floor" in result.output
    import json

    manifest = json.loads((loop / "loop.json").read_text())
    assert [p["number"] for p in manifest["passes"]] == [0, 1]
    report = json.loads((loop / "pass-01" / "report.json").read_text())
    assert report["gains"]["measurements"] == 2
    assert len(report["registration"]) == 2 and len(report["zernike_repeatable"]) == 16
    for name in ("program.nc", "correction.npy", "corrected.zarr", "report.html",
                 "gains_and_trend.png", "measured_error.png"):
        assert (loop / "pass-01" / name).exists(), name
    # the correction is against the original nominal: pass 1's program cuts nominal - it
    correction = np.load(loop / "pass-01" / "correction.npy")
    assert np.isfinite(correction).all() and np.abs(correction).max() > 10e-6
    # the manifest itself edited by hand: the field named
    kept = (loop / "loop.json").read_text()
    broken = json.loads(kept)
    del broken["options"]["cutoff"]
    (loop / "loop.json").write_text(json.dumps(broken))
    result = loop_cli("next", loop)
    assert result.exit_code == 1 and "loop.json: field 'options'" in result.output
    assert not (loop / "pass-02").exists()
    (loop / "loop.json").write_text(kept)
    # a file edited by hand is refused, naming it
    (loop / "pass-01" / "report.json").write_text("{}")
    result = loop_cli("status", loop)
    assert result.exit_code == 1 and "pass-01/report.json" in result.output
    assert "changed since the loop wrote it" in result.output


def test_a_killed_loop_next_leaves_nothing_half_written_and_reruns_to_the_same_bytes(
        loop_files, tmp_path, monkeypatch):
    """Interrupted inside the pass folder, between the folder and the manifest, and killed
    (SIGKILL) at three moments: every time the rerun gives the uninterrupted run's bytes."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from tpkern.correction import loop_folder

    reference = started_loop(loop_files, tmp_path / "reference")
    assert loop_cli("next", reference).exit_code == 0
    expected = tree_bytes(reference)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    for where in ("_pictures", "_write_manifest"):
        loop = started_loop(loop_files, tmp_path / f"stopped-in-{where}")
        with monkeypatch.context() as patch:
            patch.setattr(loop_folder, where, interrupted)
            with pytest.raises(KeyboardInterrupt):
                loop_folder.next_pass(loop)
        left = sorted(p.name for p in loop.iterdir())
        # inside the folder: only a temporary name; after it: a pass the manifest lacks
        assert ("pass-01" in left) == (where == "_write_manifest"), left
        assert loop_cli("next", loop).exit_code == 0
        assert tree_bytes(loop) == expected, where
    # killed at a quarter, half and three quarters of an uninterrupted run's time
    timed = started_loop(loop_files, tmp_path / "timed")
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "tpkern_cli", "loop", "next", str(timed)],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    whole = time.perf_counter() - started
    killed = 0
    for delay in (0.25 * whole, 0.5 * whole, 0.75 * whole):
        loop = started_loop(loop_files, tmp_path / f"killed-{delay:.2f}")
        process = subprocess.Popen([sys.executable, "-m", "tpkern_cli", "loop", "next",
                                    str(loop)], stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL)
        time.sleep(delay)
        if process.poll() is not None:
            continue  # it finished first: no kill to recover from (its page names its argv)
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
        killed += 1
        import json

        listed = [p["number"] for p in json.loads((loop / "loop.json").read_text())["passes"]]
        if 1 not in listed:  # killed before the pass was recorded: the rerun finishes it
            result = loop_cli("next", loop)
            assert result.exit_code == 0, result.output
        assert tree_bytes(loop) == expected, delay
    assert killed >= 2, whole


def test_loop_next_writes_the_loop_page_before_the_manifest_records_the_pass(
        loop_files, tmp_path, monkeypatch):
    """The manifest is the pass's last write: a kill after it had left a recorded pass
    whose LOOP/report.html was the one before (seen once in the kill test above)."""
    from tpkern.correction import loop_folder

    loop = started_loop(loop_files, tmp_path / "loop")
    page = loop / "report.html"
    before = page.read_bytes() if page.exists() else b""
    seen = []
    real = loop_folder._write_manifest

    def recording(folder, manifest):
        if any(p["number"] == 1 for p in manifest["passes"]):
            seen.append(page.read_bytes() if page.exists() else b"")
        real(folder, manifest)

    monkeypatch.setattr(loop_folder, "_write_manifest", recording)
    assert loop_cli("next", loop).exit_code == 0
    assert len(seen) == 1 and seen[0] == page.read_bytes() != before
    assert b"pass-01/report.html" in seen[0]


def test_correct_takes_several_measurements_and_gains_by_band(loop_files, tmp_path):
    from typer.testing import CliRunner

    from tpkern_cli import app

    folder, files = loop_files
    out = tmp_path / "pass"
    result = CliRunner().invoke(app, ["correct", str(folder / "nominal.zarr"), *map(str, files),
                                      "-o", str(out), "--register", "--tool-radius", "0.5",
                                      "--feed", "0.1", "--angle-step", "5"])
    assert result.exit_code == 0, result.output
    import json

    report = json.loads((out / "report.json").read_text())
    gains = report["repeatability"]
    assert gains["measurements"] == 2 and gains["nonrepeatable_from"].startswith("the scatter")
    assert all(0.0 <= b["gain"] <= 1.0 for b in gains["bands"])
    assert len(report["registration"]) == 2
    # one measurement with the shop's stated repeatability: gains by band too
    result = CliRunner().invoke(app, ["correct", str(folder / "nominal.zarr"), str(files[0]),
                                      "-o", str(tmp_path / "one"), "--repeatability", "15",
                                      "--tool-radius", "0.5", "--feed", "0.1",
                                      "--angle-step", "5"])
    assert result.exit_code == 0, result.output
    one = json.loads((tmp_path / "one" / "report.json").read_text())
    assert one["repeatability"]["nonrepeatable_from"] == "the stated repeatability, 15 nm"
    result = CliRunner().invoke(app, ["correct", str(folder / "nominal.zarr"), str(files[0]),
                                      "-o", str(tmp_path / "none"), "--repeatability", "0"])
    assert result.exit_code == 1 and "repeatability must be > 0 nm" in result.output
    assert not (tmp_path / "none").exists()


def test_loop_init_takes_the_machine_the_tolerance_and_the_axes(tmp_path):
    """A loop's programs are production programs: a rotationally symmetric nominal with
    --axes auto and --machine gives an X-Z program at the profile's spindle, its cycle in
    the pass's report; the profile is kept in the loop folder and hashed; a freeform with
    --tolerance and --machine gives a timed three-axis program."""
    import json

    from tpkern.controller.machine import EXAMPLE_PROFILE
    from tpkern.io.files import write_cloud

    xy, grid = cartesian_disc(3.0, spacing=0.05)
    sphere = Sphere(40.0)
    write_cloud(Cloud(np.column_stack([xy, sphere.height(xy[:, 0], xy[:, 1])]), kind="grid",
                      grid=grid), tmp_path / "sphere.zarr")
    loop = tmp_path / "sphere-loop"
    result = loop_cli("init", tmp_path / "sphere.zarr", "-o", loop, "--dialect", "gcode",
                      "--tool-radius", "0.5", "--feed", "0.02", "--r-out", "2.5",
                      "--machine", EXAMPLE_PROFILE)
    assert result.exit_code == 0, result.output
    report = json.loads((loop / "pass-00" / "report.json").read_text())
    assert report["axes"] == "xz" and report["cycle_s"] > 0
    text = (loop / "pass-00" / "program.nc").read_text()
    assert "two-axis program" in text and "G95" in text
    assert report["cycle_s"] == pytest.approx(2.5 / (0.02 * 2000 / 60.0), rel=1e-2)
    manifest = json.loads((loop / "loop.json").read_text())
    assert manifest["options"]["machine"] is True and "machine.toml" in manifest["files"]
    assert (loop / "machine.toml").read_bytes() == EXAMPLE_PROFILE.read_bytes()

    xy, grid = cartesian_disc(2.0, spacing=0.05)
    write_cloud(Cloud(FREEFORM.sample(xy), kind="grid", grid=grid), tmp_path / "free.zarr")
    result = loop_cli("init", tmp_path / "free.zarr", "-o", tmp_path / "free-loop",
                      "--dialect", "power-pmac-pvt", "--tool-radius", "0.5", "--feed", "0.05",
                      "--r-out", "1.5", "--machine", EXAMPLE_PROFILE, "--tolerance", "1")
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "free-loop" / "pass-00" / "report.json").read_text())
    assert "axes" not in report and report["cycle_s"] > 0
    assert "timed by the machine profile" in (tmp_path / "free-loop" / "pass-00" /
                                              "program.pmc").read_text()


@pytest.mark.parametrize("args, says", [
    (("--axes", "xy"), "axes must be one of auto, xz, xzc, got 'xy'"),
    (("--tolerance", "-1"), "tolerance must be > 0 nm"),
    (("--tool-offset", "1.5,0"), "DX is not smaller than the nose radius 1 mm"),
])
def test_loop_init_refuses_bad_program_options_writing_nothing(tmp_path, args, says):
    from tpkern.io.files import write_cloud

    xy, grid = cartesian_disc(1.0, spacing=0.1)
    write_cloud(Cloud(FREEFORM.sample(xy), kind="grid", grid=grid), tmp_path / "n.zarr")
    result = loop_cli("init", tmp_path / "n.zarr", "-o", tmp_path / "loop", *args)
    assert result.exit_code == 1 and says in " ".join(result.output.split())
    assert not (tmp_path / "loop").exists()


def test_every_loop_pass_reads_the_tool_set_and_writes_for_the_offset_kept(tmp_path):
    """A sphere cut by a tool 3 um past the axis (tpkern.tool.tool_set's twin, 2 nm noise):
    the pass's report fits dx against the cloud that pass cut, within 0.1 um and 2 sigma;
    --tool-offset given to init and to next is kept and moves the programs' X."""
    import json

    from tpkern.io.files import write_cloud
    from tpkern.tool.tool_set import ToolSet, twin_heights

    sphere = Sphere(40.0)
    xy, grid = cartesian_disc(3.0, spacing=0.05)
    write_cloud(Cloud(np.column_stack([xy, sphere.height(xy[:, 0], xy[:, 1])]), kind="grid",
                      grid=grid), tmp_path / "sphere.zarr")
    fine, _ = cartesian_disc(3.0, spacing=0.025)
    cut = twin_heights(sphere.height, fine, ToolSet(0.003, 0.0), 0.5, 0.002, symmetric=True)
    noise = 2e-6 * np.random.default_rng(5).standard_normal(len(fine))
    np.save(tmp_path / "part.npy", np.column_stack([fine, cut + noise]))
    loop = tmp_path / "loop"
    result = loop_cli("init", tmp_path / "sphere.zarr", "-o", loop, "--dialect", "gcode",
                      "--tool-radius", "0.5", "--feed", "0.05", "--r-out", "2.5",
                      "--axes", "xzc", "--angle-step", "5", "--tool-offset", "0.001,0",
                      "--repeatability", "2")
    assert result.exit_code == 0, result.output
    first = [line for line in (loop / "pass-00" / "program.nc").read_text().splitlines()
             if line.startswith("G01 X")][0]
    assert float(first.split()[1][1:]) == pytest.approx(2.5 - 0.001, abs=1e-6)
    assert loop_cli("add", loop, tmp_path / "part.npy").exit_code == 0
    result = loop_cli("next", loop, "--tool-offset", "0.003,0")
    assert result.exit_code == 0, result.output
    import re

    said = float(re.search(r"tool set: dx ([-+0-9.]+) \+/- ", result.output).group(1))
    assert abs(said - 3.0) <= 0.1
    report = json.loads((loop / "pass-01" / "report.json").read_text())
    found = report["tool_set"]
    assert abs(found["dx_um"] - 3.0) <= 0.1
    assert abs(found["dx_um"] - 3.0) <= 2 * found["dx_sigma_um"] + 1e-3
    assert found["against"] == "nominal.zarr"
    manifest = json.loads((loop / "loop.json").read_text())
    assert manifest["options"]["tool_offset"] == [0.003, 0.0]
