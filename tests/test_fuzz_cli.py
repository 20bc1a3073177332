"""Every reader as a user meets it: through the command line, on a good file damaged
(Hypothesis, derandomized: truncated, bytes flipped, junk spliced in). Whatever the damage,
either the command reads the file and writes its output, or it exits 1 with one line that
names the file, no traceback, and nothing written: no output, no temporary file left
(CLI_EXAMPLES examples a reader a run)."""
import io
import shutil
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from tpkern.io.files import write_toolpath
from tpkern.surfaces.analytic import Sphere
from tpkern.surfaces.sampling import cartesian_disc
from tpkern_cli import app

CLI_EXAMPLES = 20
SETTINGS = dict(max_examples=CLI_EXAMPLES, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
runner = CliRunner()


def sphere_points(spacing=0.05, radius=0.6):
    xy, _ = cartesian_disc(radius, spacing=spacing)
    return Sphere(20.0).sample(xy)


def ply_bytes(points):
    import plyfile

    vertex = np.array([tuple(p) for p in points], dtype=[("x", "f8"), ("y", "f8"), ("z", "f8")])
    buffer = io.BytesIO()
    plyfile.PlyData([plyfile.PlyElement.describe(vertex, "vertex")], text=True).write(buffer)
    return buffer.getvalue()


def stl_bytes(points, path):
    from stl import mesh

    facets = mesh.Mesh(np.zeros(4, dtype=mesh.Mesh.dtype))
    facets.vectors[:] = points[:12].reshape(4, 3, 3)
    facets.save(str(path))
    return path.read_bytes()


def x3p_bytes(tmp_path, points):
    from tpkern.io.files import save_cloud
    from tpkern.types import Cloud, GridInfo

    ticks = np.arange(-5, 6) * 0.05
    x, y = np.meshgrid(ticks, ticks)  # the whole 11 x 11 lattice: an X3P holds every node
    xy = np.column_stack([x.ravel(), y.ravel()])
    grid = GridInfo(origin=(-0.25, -0.25), spacing=(0.05, 0.05), shape=(11, 11))
    path = tmp_path / "good.x3p"
    save_cloud(Cloud(Sphere(20.0).sample(xy), kind="grid", grid=grid), path)
    return path.read_bytes()


@pytest.fixture(scope="module")
def toolpath_csv(tmp_path_factory):
    import tpkern

    path = tpkern.generate_toolpath(sphere_points(), tool=tpkern.Tool(0.5),
                                    spiral=tpkern.Spiral(r_out=0.3, feed=0.05, angle_step=10.0))
    out = tmp_path_factory.mktemp("path") / "path.csv"
    write_toolpath(path, out)
    return out.read_bytes()


def good_files(tmp_path, reader, toolpath_csv):
    """(the reader's good file name, its bytes, the command line to read it)."""
    points = sphere_points()
    rows = "".join(f"{x:.17g},{y:.17g},{z:.17g}\n" for x, y, z in points)
    if reader == "csv":
        return "cloud.csv", ("x,y,z\n" + rows).encode(), ["ingest", "{in}", "-o", "{out}.npy"]
    if reader == "xyz":
        return "cloud.xyz", rows.replace(",", " ").encode(), ["ingest", "{in}", "-o",
                                                              "{out}.npy"]
    if reader == "txt":
        return "cloud.txt", rows.replace(",", "\t").encode(), ["ingest", "{in}", "-o",
                                                               "{out}.npy"]
    if reader == "npy":
        buffer = io.BytesIO()
        np.save(buffer, points)
        return "cloud.npy", buffer.getvalue(), ["ingest", "{in}", "-o", "{out}.npy"]
    if reader == "ply":
        return "cloud.ply", ply_bytes(points), ["ingest", "{in}", "-o", "{out}.npy"]
    if reader == "stl":
        return "cloud.stl", stl_bytes(points, tmp_path / "good.stl"), [
            "ingest", "{in}", "-o", "{out}.npy"]
    if reader == "x3p":
        return "cloud.x3p", x3p_bytes(tmp_path, points), ["ingest", "{in}", "-o", "{out}.npy"]
    if reader == "probe":
        r = np.hypot(points[:, 0], points[:, 1])
        t = np.degrees(np.arctan2(points[:, 1], points[:, 0]))
        text = "rho,theta,z\n" + "".join(f"{a:.17g},{b:.17g},{c:.17g}\n"
                                         for a, b, c in zip(r, t, points[:, 2]))
        return "scan.csv", text.encode(), ["ingest", "{in}", "--source", "spiral-probe",
                                           "-o", "{out}.npy"]
    if reader == "surface-toml":
        text = '[surface]\ntype = "sphere"\nradius = 20.0\n[sampling]\naperture = 1.0\n'
        return "part.toml", text.encode(), ["ingest", "{in}", "--spacing", "0.1", "-o",
                                            "{out}.npy"]
    if reader == "toolpath-csv":
        return "path.csv", toolpath_csv, ["export", "{in}", "--dialect", "gcode", "-o",
                                          "{out}.nc"]
    if reader == "tool-edge":
        text = "angle_deg,delta_nm\n" + "".join(f"{a},{5 * np.sin(np.radians(3 * a)):.4f}\n"
                                                for a in range(-60, 61, 5))
        cloud = tmp_path / "sphere.npy"
        np.save(cloud, points)
        return "edge.csv", text.encode(), [
            "toolpath", str(cloud), "--tool-edge", "{in}", "--tool-radius", "0.5",
            "--r-out", "0.3", "--feed", "0.05", "-q", "-o", "{out}.csv"]
    if reader == "machine":
        from importlib.resources import files

        return "lathe.toml", files("tpkern").joinpath("data/machine-example.toml").read_bytes(), [
            "export", str(tmp_path / "path.csv"), "--dialect", "power-pmac-pvt", "--machine",
            "{in}", "-q", "-o", "{out}.pmc"]
    raise AssertionError(reader)


DAMAGE = st.one_of(
    st.tuples(st.just("truncate"), st.floats(0.0, 1.0), st.binary(max_size=0)),
    st.tuples(st.just("flip"), st.floats(0.0, 1.0), st.binary(min_size=1, max_size=8)),
    st.tuples(st.just("splice"), st.floats(0.0, 1.0), st.binary(min_size=1, max_size=40)),
)


def damaged(good: bytes, damage) -> bytes:
    kind, where, junk = damage
    at = int(where * len(good))
    if kind == "truncate":
        return good[:at]
    if kind == "flip":
        return good[:at] + bytes(b ^ 0xFF for b in junk) + good[at + len(junk):]
    return good[:at] + junk + good[at:]


READERS = ["csv", "xyz", "txt", "npy", "ply", "stl", "x3p", "probe", "surface-toml",
           "toolpath-csv", "tool-edge", "machine"]


@pytest.mark.parametrize("reader", READERS)
def test_a_damaged_file_is_read_or_refused_in_one_line(tmp_path, reader, toolpath_csv):
    name, good, command = good_files(tmp_path, reader, toolpath_csv)
    (tmp_path / "path.csv").write_bytes(toolpath_csv)  # the machine profile's tool path
    work = tmp_path / "work"

    def outcome(data):
        shutil.rmtree(work, ignore_errors=True)
        work.mkdir()
        source = work / name
        source.write_bytes(data)
        out = work / "out"
        args = [a.replace("{in}", str(source)).replace("{out}", str(out)) for a in command]
        result = runner.invoke(app, args)
        return result, sorted(p.name for p in work.iterdir() if p.name != name)

    def outputs(written):  # a run's page beside its output (tpkern.pages) goes with it
        return [w for w in written if not w.endswith(".report.html")]

    result, written = outcome(good)  # the command reads the good file and writes its output
    assert result.exit_code == 0 and len(outputs(written)) == 1, (result.output,
                                                                   repr(result.exception))

    @settings(**SETTINGS)
    @given(damage=DAMAGE)
    def check(damage):
        data = damaged(good, damage)
        if reader == "x3p" and damage[0] == "flip":  # inside a member, not only the zip's
            data = flipped_member(good, damage)
        result, written = outcome(data)
        text = result.output.strip()
        assert "Traceback" not in text, text
        if result.exit_code == 0:
            assert len(outputs(written)) == 1 and outputs(written)[0].startswith("out."), written
            return
        assert result.exit_code == 1 and isinstance(result.exception, SystemExit), (
            result.exit_code, text, repr(result.exception))
        assert written == [], written  # nothing half-written
        lines = [line for line in text.splitlines() if line.strip()]
        assert len(lines) == 1 and name in lines[0], (text, repr(result.exception))

    check()


def flipped_member(good: bytes, damage) -> bytes:
    """An X3P with one member's bytes flipped (main.xml or the point data), the zip itself
    intact: the damage a reader meets past the archive's own checks."""
    _, where, junk = damage
    source = zipfile.ZipFile(io.BytesIO(good))
    out = io.BytesIO()
    names = source.namelist()
    target = names[int(where * len(names)) % len(names)]
    with zipfile.ZipFile(out, "w") as archive:
        for member in names:
            data = source.read(member)
            if member == target and data:
                at = int(where * len(data)) % len(data)
                data = data[:at] + bytes(b ^ 0xFF for b in junk) + data[at + len(junk):]
            archive.writestr(member, data)
    return out.getvalue()
