"""The command line: the seed's cases through `tpkern toolpath`, the other commands, bad input."""
import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

import tpkern
from tpkern_cli import app

runner = CliRunner()
COLUMNS = "c,x,y,z,X,Z,cx,cy,cz"


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


# --- clouds made with numpy alone, independently of tpkern (disc-12 convention) -------------

def disc_grid(n_points, radius=12.0):
    h = math.sqrt(math.pi * radius ** 2 / n_points)
    m = int(radius / h)
    x, y = np.meshgrid(np.arange(-m, m + 1) * h, np.arange(-m, m + 1) * h)
    keep = x ** 2 + y ** 2 <= radius ** 2
    return x[keep], y[keep]


def independent_z1_cloud(b, n_points, r_tool=1.0):
    x, y = disc_grid(n_points)
    k = math.pi / 8
    fx = -b * k * np.sin(k * x) * np.cos(k * y)
    fy = -b * k * np.cos(k * x) * np.sin(k * y)
    rho = np.hypot(x, y)
    safe = np.where(rho > 0, rho, 1)
    ux, uy = np.where(rho > 0, x / safe, 1.0), np.where(rho > 0, y / safe, 0.0)
    radial = -(fx * ux + fy * uy)  # normal (-fx, -fy, 1) projected on the radial-Z plane
    norm = np.hypot(radial, 1.0)
    return np.column_stack([x - r_tool * radial / norm * ux, y - r_tool * radial / norm * uy,
                            b * np.cos(k * x) * np.cos(k * y) - r_tool / norm])


def read_path(path):
    with open(path) as f:
        assert f.readline().startswith("# tpkern tool path {")  # the tool and spiral record
        assert f.readline().strip() == COLUMNS
    table = np.loadtxt(path, delimiter=",", skiprows=2)
    return dict(zip(COLUMNS.split(","), table.T))


def test_toolpath_cli_on_independent_z1_cloud(tmp_path):
    # 2.5E5 points, b = 3: seed 209.34 / 70.39 nm, faithful scipy 209.28 / 70.52 nm
    np.save(tmp_path / "z1.npy", independent_z1_cloud(3.0, 2.5e5))
    result = run("toolpath", tmp_path / "z1.npy", "-o", tmp_path / "p.csv", "--r-out", 10)
    assert result.exit_code == 0, result.output
    p = read_path(tmp_path / "p.csv")
    error = np.abs(p["z"] - 3.0 * np.cos(math.pi * p["x"] / 8) * np.cos(math.pi * p["y"] / 8)) * 1e6
    assert error.max() < 209.8 and error.mean() < 71.0
    assert len(error) == 360001
    assert np.allclose(p["Z"], p["z"] - 1.0) and np.allclose(p["X"], np.hypot(p["x"], p["y"]))
    assert "points read 249,989" in result.output


@pytest.mark.parametrize("mode, limit", [("cubic", 0.2), ("high-order", 0.2)])
def test_toolpath_cli_cubic_and_high_order_modes(tmp_path, mode, limit):
    # the same independent 2.5E5 cloud: linear 209 nm; cubic 0.12 nm (quadratic-fit normals,
    # its default; 30.49 nm with plane-fit), high-order 0.12 nm (whole spiral to the covered
    # radius)
    np.save(tmp_path / "z1.npy", independent_z1_cloud(3.0, 2.5e5))
    result = run("toolpath", tmp_path / "z1.npy", "-o", tmp_path / "p.csv", "--interp", mode)
    assert result.exit_code == 0, result.output
    p = read_path(tmp_path / "p.csv")
    error = np.abs(p["z"] - 3.0 * np.cos(math.pi * p["x"] / 8) * np.cos(math.pi * p["y"] / 8)) * 1e6
    assert error.max() < limit
    assert np.hypot(p["x"], p["y"]).max() > 11.9  # to the edge of the 12 mm disc


def test_toolpath_cli_smoothing_lowers_noise(tmp_path):
    rng = np.random.default_rng(11)
    cloud = independent_z1_cloud(1.0, 2.5e5)
    cloud[:, 2] += rng.normal(0.0, 5e-6, len(cloud))  # 5 nm of height noise
    np.save(tmp_path / "noisy.npy", cloud)
    errors = []
    for extra in ([], ["--smooth", "0.3"]):
        result = run("toolpath", tmp_path / "noisy.npy", "-o", tmp_path / "p.csv", "--interp",
                     "high-order", "--r-out", 11, *extra)
        assert result.exit_code == 0, result.output
        p = read_path(tmp_path / "p.csv")
        errors.append(np.abs(p["z"] - np.cos(math.pi * p["x"] / 8)
                             * np.cos(math.pi * p["y"] / 8)) * 1e6)
    assert errors[1].mean() < 0.6 * errors[0].mean()


def test_toolpath_cli_on_independent_z0_cloud(tmp_path):
    a = math.tan(math.radians(10.0))
    x, y = disc_grid(2.5e5)
    np.savetxt(tmp_path / "z0.xyz", np.column_stack([x, y, a * x]), header="tilted plane")
    result = run("toolpath", tmp_path / "z0.xyz", "-o", tmp_path / "p.zarr", "--r-out", 10,
                 "--quiet")
    assert result.exit_code == 0, result.output
    import zarr

    g = zarr.open_group(str(tmp_path / "p.zarr"), mode="r")
    px, py, pz = (g[n][...] for n in "xyz")
    r2 = px ** 2 + py ** 2
    exact = a * px + np.sqrt(1 + a * a * np.where(r2 > 0, px ** 2 / np.where(r2 > 0, r2, 1), 1))
    error = np.abs(pz - exact)[r2 >= 0.25] * 1e6
    assert error.max() < 62.0  # the seed's 4E6 3.90 nm scaled by h^2 to 2.5E5


def test_nan_rows_are_dropped_and_counted(tmp_path):
    x, y = disc_grid(2e4, radius=3.0)
    pts = np.column_stack([x, y, 0.01 * x * x])
    pts[::97, 2] = np.nan
    pts[5, 0] = np.inf
    np.save(tmp_path / "holes.npy", pts)
    result = run("toolpath", tmp_path / "holes.npy", "-o", tmp_path / "p.csv", "--feed", 0.05)
    assert result.exit_code == 0, result.output
    dropped = int(np.sum(~np.isfinite(pts).all(axis=1)))
    assert f"dropped (NaN/inf) {dropped:,}" in result.output
    assert np.isfinite(np.loadtxt(tmp_path / "p.csv", delimiter=",", skiprows=2)).all()


@pytest.fixture
def small_cloud(tmp_path):
    x, y = disc_grid(5e3, radius=2.0)
    path = tmp_path / "small.npy"
    np.save(path, np.column_stack([x, y, 0.02 * y]))
    return path


@pytest.mark.parametrize("args, message", [
    (["--tool-radius", "0"], "tool radius must be > 0"),
    (["--feed", "-0.01"], "feed must be > 0"),
    (["--neighbors", "2"], "neighbours k_n must lie in 3...32"),
    (["--r-out", "5"], "covers radius"),
])
def test_bad_parameters_fail_cleanly(tmp_path, small_cloud, args, message):
    out = tmp_path / "p.csv"
    result = run("toolpath", small_cloud, "-o", out, *args)
    assert result.exit_code == 1
    assert message in result.output and "Traceback" not in result.output
    assert not out.exists() and not list(tmp_path.glob(".p.csv*"))


def few_points(t):
    np.save(t / "few.npy", np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]))
    return t / "few.npy"


def collinear(t):
    np.save(t / "line.npy", np.column_stack([np.arange(50.0), np.zeros(50), np.zeros(50)]))
    return t / "line.npy"


def duplicate(t):
    x, y = [a.ravel() for a in np.meshgrid(np.arange(9.0), np.arange(9.0))]
    np.save(t / "dup.npy", np.vstack([np.column_stack([x, y, np.zeros(81)]), [[4, 4, 0]]]))
    return t / "dup.npy"


def truncated(t):
    np.save(t / "full.npy", np.zeros((1000, 3)))
    data = (t / "full.npy").read_bytes()
    (t / "cut.npy").write_bytes(data[:5000])
    return t / "cut.npy"


def wrong_suffix(t):
    (t / "part.igs").write_text("IGES")
    return t / "part.igs"


@pytest.mark.parametrize("make, message", [
    # the points' own errors name the file they came from, as the readers' errors do
    (few_points, "few.npy: the cloud has 3 valid points, fewer than k_n"),
    (collinear, "line.npy: "), (duplicate, "dup.npy: 2 point(s) with duplicate XY"),
    (truncated, "cut.npy: truncated"),
    (wrong_suffix, "no installed grid source can open this file. Installed sources: npy-grid"),
    (wrong_suffix, "name the one to read it with: --source NAME"),  # the option, by name
    (lambda t: t / "absent.npy", "no such file"),
])
def test_bad_clouds_fail_cleanly(tmp_path, make, message):
    out = tmp_path / "p.csv"
    result = run("toolpath", make(tmp_path), "-o", out)
    assert result.exit_code == 1, result.output
    assert message in " ".join(result.output.split()) and "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) <= 4  # one message (wrapped at 80 columns)
    assert not out.exists()


def test_geometry_errors_name_their_file_once():
    from tpkern.errors import CloudGeometryError, HaloError, ToolpathParameterError, naming

    with pytest.raises(HaloError, match=r"^a\.zarr: tile 3's halo is too small$"):
        with naming("a.zarr"):
            raise HaloError("tile 3's halo is too small")
    with pytest.raises(CloudGeometryError, match=r"^a\.npy: 4 points$"):  # named already
        with naming("a.npy"):
            raise CloudGeometryError("a.npy: 4 points")
    with pytest.raises(ToolpathParameterError, match=r"^feed must be > 0$"):  # not the file's
        with naming("a.npy"):
            raise ToolpathParameterError("feed must be > 0")


def test_unknown_output_suffix(tmp_path, small_cloud):
    result = run("toolpath", small_cloud, "-o", tmp_path / "p.nc")
    assert result.exit_code == 1 and "unknown suffix" in result.output


@pytest.mark.parametrize("grid, extra", [("cartesian", ["--points", "2000"]),
                                         ("halton", ["--points", "2000"]),
                                         ("spiral", ["--dr", "0.1", "--ds", "0.1"])])
def test_surface_command(tmp_path, grid, extra):
    out = tmp_path / f"{grid}.zarr"
    result = run("surface", "asphere", "-p", "radius=-20", "-p", "conic=-1", "-p", "a4=1e-5",
                 "--grid", grid, "--aperture", 3, *extra, "-o", out)
    assert result.exit_code == 0, result.output
    from tpkern.io import read_cloud
    from tpkern.surfaces.analytic import EvenAsphere

    cloud = read_cloud(out)
    assert cloud.kind == {"cartesian": "grid", "halton": "scattered", "spiral": "spiral"}[grid]
    exact = EvenAsphere(-20.0, -1.0, (1e-5,)).height(cloud.points[:, 0], cloud.points[:, 1])
    assert np.abs(cloud.points[:, 2] - exact).max() < 1e-15
    assert np.hypot(cloud.points[:, 0], cloud.points[:, 1]).max() <= 3.0 + 1e-12


def test_surface_command_rejects_unknown_parameter(tmp_path):
    result = run("surface", "z1", "-p", "c=3", "-o", tmp_path / "z.npy")
    assert result.exit_code == 1 and "no parameter(s) c" in result.output


def test_validate_json(tmp_path):
    result = run("validate", "--points", "2e4", "--json")
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert [(r["surface"], r["parameter"]) for r in rows] == [
        ("z0", 2.0), ("z0", 5.0), ("z0", 10.0), ("z1", 3.0), ("z1", 1.0), ("z1", 0.1)]
    h = math.sqrt(144 * math.pi / 2e4)
    for r in rows[3:]:  # linear e_max = b (pi/8)^2 h^2 / 4
        bound = r["parameter"] * (math.pi / 8) ** 2 * h * h / 4 * 1e6
        assert r["e_max"] == pytest.approx(bound, rel=0.01)


def test_demo(tmp_path):
    result = run("demo", tmp_path / "demo", "--points", "3e4")
    assert result.exit_code == 0, result.output
    names = {p.name for p in (tmp_path / "demo").iterdir()}
    assert {"cloud.zarr", "toolpath.csv", "toolpath_z.png", "toolpath_error.png"} <= names
    assert (tmp_path / "demo" / "toolpath_z.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((tmp_path / "demo" / "summary.json").read_text())
    assert summary["errors_nm"]["e_max"] < 1000


def test_the_page_is_a_step_of_the_progress(tmp_path):
    """The page takes seconds on a large run: the progress shows it as its own step, last,
    done once the page is on disk (not seconds of silence after a finished bar)."""
    from tpkern.pages.paths import write_demo_page
    from tpkern.paper.demo import run_demo

    seen = []

    def progress(step, done, total):
        seen.append((step, done, total, (tmp_path / "demo" / "report.html").exists()))

    run_demo(tmp_path / "demo", 2e4, progress=progress, page=write_demo_page)
    assert seen[-2:] == [("report.html", 0, 1, False), ("report.html", 1, 1, True)]
    assert "report.html" not in {step for step, *_ in seen[:-2]}


def test_every_step_of_a_path_shows_in_the_progress():
    """The default mode's steps count no parts of their own (a kernel over every point at
    once), so a run of 1E7 points had shown no bar at all: each step is reported begun (0 of
    1) and done (1 of 1), in the order they run, and a linear run's counted parts too."""
    from tpkern.surfaces.analytic import Sphere
    from tpkern.surfaces.sampling import cartesian_disc

    points = Sphere(40.0).sample(cartesian_disc(2.0, spacing=0.05)[0])
    spiral = tpkern.Spiral(r_out=1.9, feed=0.05)
    for interp, counted in (("high-order", set()), ("linear", {"normals", "interpolation"})):
        seen = []
        tpkern.generate_toolpath(points, tool=tpkern.Tool(radius=0.5), spiral=spiral,
                                 interp=interp, progress=lambda *a: seen.append(a))
        begun = [step for step, done, total in seen if (done, total) == (0, 1)]
        assert [step for step, done, total in seen if (done, total) == (1, 1)] == begun
        assert begun[0] == "normals" and begun[-1] == "interpolation"
        assert {"tool_center", "spiral"} <= set(begun)
        assert {step for step, done, total in seen if total > 1} == counted


def test_help_and_version():
    assert "steady-X" in run("--help").output
    assert run("--version").output.strip() == f"tpkern {tpkern.__version__}"
    assert "--tool-radius" in run("toolpath", "--help").output


@pytest.mark.parametrize("option, value", [("--arch", "tpu"), ("--interp", "quintic"),
                                           ("--normals", "guess"), ("--z-reference", "top")])
def test_a_choice_outside_its_list_is_a_usage_error(small_cloud, tmp_path, option, value):
    """The method and backend options were free strings, checked deep in the library."""
    result = run("toolpath", small_cloud, "-o", tmp_path / "p.csv", option, value)
    flat = " ".join(result.output.split())
    assert result.exit_code == 2 and f"'{value}' is not one of" in flat
    assert not (tmp_path / "p.csv").exists()


def test_the_library_refuses_unknown_methods_and_backends():
    from tpkern import runtime
    from tpkern.errors import BackendError, ToolpathParameterError
    from tpkern.method import resolve_method

    with pytest.raises(ToolpathParameterError, match="interpolation 'quintic' is not available"):
        resolve_method("quintic")
    with pytest.raises(ToolpathParameterError, match="normal method 'guess' is not available"):
        resolve_method("cubic", "guess")
    with pytest.raises(BackendError, match="arch must be one of"):
        runtime.init("tpu")


def test_tpkern_arch_is_read_when_arch_is_not_given(tmp_path):
    """--arch used to default to "cpu", which always won over TPKERN_ARCH."""
    from typer.testing import CliRunner

    from tpkern_cli import app

    np.save(tmp_path / "flat.npy", np.zeros((10, 3)))
    result = CliRunner().invoke(app, ["toolpath", str(tmp_path / "flat.npy"), "-o",
                                      str(tmp_path / "p.csv")], env={"TPKERN_ARCH": "abacus"})
    assert result.exit_code == 1
    assert "'abacus'" in result.output and "TPKERN_ARCH" in result.output


def test_error_messages_keep_their_brackets(tmp_path):
    """The console's markup ate "[cad]" from "pip install 'tpkern[cad]'"."""
    from typer.testing import CliRunner

    from tpkern_cli import app

    result = CliRunner().invoke(app, ["toolpath", str(tmp_path / "part[cad].xyz"), "-o",
                                      str(tmp_path / "p.csv")])
    assert result.exit_code == 1 and "part[cad].xyz" in " ".join(result.output.split())


def test_r_out_beyond_the_cloud_is_refused_before_any_interpolation(tmp_path, monkeypatch):
    """--r-out 50 on a 12 mm cloud ran ~2 minutes and 1.5 GB before saying so."""
    import tpkern
    import tpkern.pipeline.memory as memory
    from tpkern.paper.accuracy import z1_cloud

    def no_spiral(*args, **kwargs):
        raise AssertionError("the spiral was built before r_out was checked")

    cloud = z1_cloud(1.0, 2.5e4)
    with monkeypatch.context() as patch:  # refused after the offsets, before the spiral
        patch.setattr(memory, "spiral_points", no_spiral)
        with pytest.raises(tpkern.BeyondCloudError, match=r"r_out = 50.0 mm lies beyond"):
            tpkern.generate_toolpath(cloud, spiral=tpkern.Spiral(r_out=50.0))
    np.save(tmp_path / "c.npy", cloud)
    result = runner.invoke(app, ["toolpath", str(tmp_path / "c.npy"), "-o",
                                 str(tmp_path / "p.csv"), "--r-out", "50"])
    assert result.exit_code == 1 and "give an r_out of 11." in " ".join(result.output.split())
    assert not (tmp_path / "p.csv").exists()


def test_a_cloud_beyond_memory_is_refused_in_one_line(tmp_path, monkeypatch):
    """`tpkern surface z1 --points 3e9` ended in a traceback (_ArrayMemoryError, 28.5 GiB)."""
    result = runner.invoke(app, ["surface", "z1", "--points", "3e9", "-o",
                                 str(tmp_path / "big.npy")])
    flat = " ".join(result.output.split())
    assert result.exit_code == 1 and "GiB in memory" in flat and "ask for at most" in flat
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert not (tmp_path / "big.npy").exists()
    # an allocation that fails anyway (estimates are estimates) is one line too
    import sys

    def fail(*args, **kwargs):
        raise MemoryError("Unable to allocate 28.5 GiB for an array with shape (3000000000,)")

    monkeypatch.setattr(sys.modules["tpkern_cli.surface"], "sample_cloud", fail)
    result = runner.invoke(app, ["surface", "z1", "--points", "1e4", "-o",
                                 str(tmp_path / "s.npy")])
    flat = " ".join(result.output.split())
    assert result.exit_code == 1 and "out of memory: Unable to allocate 28.5 GiB" in flat
    assert "Traceback" not in result.output


@pytest.mark.parametrize("dialect", ["gcode", "power-pmac", "power-pmac-pvt"])
def test_no_output_writes_a_negative_zero(tmp_path, dialect):
    """z1 as the tool-center surface with r_T = b: the tool tip is at Z = 0 on the axis, where
    rounding left "-0.000000" in the summary and "Z-0.000000" in the programs."""
    import re

    from tpkern.surfaces.analytic import CosineSurface, inverse_offset
    from tpkern.surfaces.sampling import cartesian_disc

    xy, _ = cartesian_disc(1.3, spacing=0.02)
    np.save(tmp_path / "z1.npy", inverse_offset(CosineSurface(0.5), xy, 0.5))
    out = tmp_path / "z1.prog"
    result = run("toolpath", tmp_path / "z1.npy", "-o", out, "--dialect", dialect,
                 "--tool-radius", 0.5, "--r-out", 1.2, "--feed", 0.05, "--angle-step", 5,
                 "--axes", "xzc")
    assert result.exit_code == 0, result.output
    assert "-0.000000" not in result.output
    text = out.read_text()
    assert re.search(r"Z0\.0+\b", text)  # the axis point is there, written as zero
    assert not re.search(r"[XZC:]-0\.0+(?![0-9])", text)
