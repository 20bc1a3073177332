"""Built-in sources and dialects through the conformance suites; the registry; bad input."""
import hashlib
import re
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import tpkern
import tpkern.controller.trajectory
from tpkern.errors import CloudFormatError
from tpkern.plugin import hookspecs
from tpkern.plugin.registry import Registry
from tpkern.testing.conformance import AXES, PVT_AXES, GridSourceTests, NCDialectTests
from tpkern_plugins.dialects.gcode import GCode, GCodeG94
from tpkern_plugins.dialects.power_pmac import PowerPMAC, PowerPMACPVT, PowerPMACRotary
from tpkern_plugins.sources.interferometer import GriddedNpySource, X3PSource

DATA = Path(__file__).parent / "data"


# --- NC dialects ------------------------------------------------------------------------------

def parse_pmac(text, mode="spline", pattern=AXES):
    """The interpolated section: the plunge's end point, then the lines between `spline...`
    (or `pvt...`) and the closing `linear`."""
    plunge = re.search(r"^(.*)  // plunge$", text, re.M).group(1)
    section = text.split(f"\n{mode}", 1)[1].split("\nlinear", 1)[0].splitlines()[1:]
    rows = [pattern.fullmatch(line.strip()).groups() for line in section]
    start = [float(v) for v in AXES.fullmatch(plunge).groups()]
    columns = [np.array(col, float) for col in zip(*rows)]
    if pattern is AXES:
        return tuple(np.concatenate([[s], col]) for s, col in zip(start, columns))
    # PVT: X:VX Z:VZ C:VC; the section starts at rest from the plunge
    positions = [np.concatenate([[s], col]) for s, col in zip(start, columns[0::2])]
    velocities = [np.concatenate([[0.0], col]) for col in columns[1::2]]
    return tuple(positions + velocities)


def parse_gcode(text):
    """Cutting moves: G01 X Z C blocks after the G93/G94 line that starts the cut."""
    body = re.split(r"\nG9[34] \(", text, maxsplit=1)[1].split("\n", 1)[1]
    rows = [AXES.search(line).groups() for line in body.splitlines()
            if line.startswith("G01 X")]
    return tuple(np.array(col, float) for col in zip(*rows))


class TestPowerPMAC(NCDialectTests):
    dialect_class = PowerPMAC

    def parse(self, text):
        assert "\nopen prog 1\n" in text and text.rstrip().endswith("close")
        assert re.search(r"^spline\d+\.\d+$", text, re.M)
        return parse_pmac(text)


class TestPowerPMACRotary(NCDialectTests):
    dialect_class = PowerPMACRotary

    def parse(self, text):
        assert "\nopen rotary\n" in text
        return parse_pmac(text)


class TestPowerPMACPVT(NCDialectTests):
    dialect_class = PowerPMACPVT

    def parse(self, text):
        assert re.search(r"^pvt\d+\.\d+$", text, re.M) and "\nspline" not in text
        return parse_pmac(text, mode="pvt", pattern=PVT_AXES)


class TestGCode(NCDialectTests):
    dialect_class = GCode

    def parse(self, text):
        assert "\nG93 " in text and text.rstrip().endswith("M30")
        assert all(" F" in line for line in text.splitlines() if line.startswith("G01 X"))
        return parse_gcode(text)


class TestGCodeG94(NCDialectTests):
    dialect_class = GCodeG94

    def parse(self, text):
        assert "\nG93" not in text
        return parse_gcode(text)


def test_pmac_segment_time_follows_spindle_speed():
    from tpkern.testing.conformance import sample_toolpath

    text = TestPowerPMAC().write(sample_toolpath(step=7.0), spindle_rpm=30.0)
    # 7 deg at 30 rpm (180 deg/s): 38.888... ms, to 1 ps
    assert "\nspline38.888888889\n" in text


# --- grid sources -----------------------------------------------------------------------------

def independent_x3p(path, z_m, dx_m, offset_m=(0.0, 0.0), dtype="<f4", md5_ok=True,
                    main_name="main.xml", folder="", namespace=True, empty_offset=False,
                    extras=()):
    """An X3P written by hand from the ISO 5436-2 layout, not by tpkern; the options make
    the variants other writers produce: every member inside ``folder`` (zipping a folder),
    a root without the namespace, empty <Offset/> elements, extra members (__MACOSX/ forks,
    a mask.png)."""
    raw = np.asarray(z_m, dtype=dtype).tobytes()
    code = {"<f4": "F", "<f8": "D"}[dtype]
    ny, nx = z_m.shape
    md5 = hashlib.md5(raw).hexdigest() if md5_ok else "0" * 32
    root = ('p:ISO5436_2 xmlns:p="http://www.opengps.eu/2008/ISO5436_2"' if namespace
            else "ISO5436_2")
    off_x, off_y = (("<Offset/>", "<Offset/>") if empty_offset else
                    (f"<Offset>{offset_m[0]}</Offset>", f"<Offset>{offset_m[1]}</Offset>"))
    main = f"""<?xml version="1.0" encoding="UTF-8"?>
<{root}><Record1><Revision>ISO5436 - 2000</Revision>
<FeatureType>SUR</FeatureType><Axes>
<CX><AxisType>I</AxisType><DataType>D</DataType><Increment>{dx_m}</Increment>{off_x}</CX>
<CY><AxisType>I</AxisType><DataType>D</DataType><Increment>{dx_m}</Increment>{off_y}</CY>
<CZ><AxisType>A</AxisType><DataType>{code}</DataType></CZ></Axes></Record1>
<Record3><MatrixDimension><SizeX>{nx}</SizeX><SizeY>{ny}</SizeY><SizeZ>1</SizeZ></MatrixDimension>
<DataLink><PointDataLink>bindata/data.bin</PointDataLink><MD5ChecksumPointData>{md5}</MD5ChecksumPointData></DataLink></Record3>
</{root.split()[0]}>""".encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name in extras:
            archive.writestr(name, b"\x00\x05\x16\x07 not a surface")
        archive.writestr(folder + main_name, main)
        archive.writestr(folder + "bindata/data.bin", raw)
    return path


def expected_points(z_mm, h_mm, origin_mm=(0.0, 0.0)):
    ny, nx = z_mm.shape
    gx, gy = np.meshgrid(origin_mm[0] + h_mm * np.arange(nx), origin_mm[1] + h_mm * np.arange(ny))
    return np.column_stack([gx.ravel(), gy.ravel(), z_mm.ravel()])


class TestX3P(GridSourceTests):
    source_class = X3PSource

    def make_file(self, tmp_path):
        rng = np.random.default_rng(3)
        z_m = (rng.normal(size=(30, 40)) * 1e-7).astype("<f4")
        z_m[5:9, 10:14] = np.nan
        path = independent_x3p(tmp_path / "scan.x3p", z_m, 2.5e-5, (-5e-4, -3.75e-4))
        z_mm = z_m.astype(float) * 1000.0
        return path, expected_points(z_mm, 2.5e-5 * 1000.0, (-5e-4 * 1000.0, -3.75e-4 * 1000.0))


class TestNpyGrid(GridSourceTests):
    source_class = GriddedNpySource
    open_options = {"spacing": 0.01, "origin": (0.0, 0.0)}

    def make_file(self, tmp_path):
        z = np.arange(12.0).reshape(3, 4) * 1e-4
        z[1, 2] = np.nan
        np.save(tmp_path / "grid.npy", z)
        return tmp_path / "grid.npy", expected_points(z, 0.01)


def test_vendor_formats_through_surfalize(tmp_path):
    surfalize = pytest.importorskip("surfalize")
    z_um = np.arange(12.0).reshape(3, 4) * 0.01
    surfalize.Surface(z_um, 2.0, 2.0).save(str(tmp_path / "scan.sdf"))
    from tpkern_plugins.sources.interferometer import VendorSource

    cloud = VendorSource().open(tmp_path / "scan.sdf")
    assert np.allclose(cloud.points, expected_points(z_um * 1e-3, 2e-3), rtol=1e-12, atol=0)


def test_vendor_format_without_surfalize_says_how_to_install(tmp_path, monkeypatch):
    from tpkern_plugins.sources.interferometer import VendorSource

    monkeypatch.setitem(sys.modules, "surfalize", None)  # as if not installed
    (tmp_path / "scan.datx").write_bytes(b"\x89HDF")
    with pytest.raises(CloudFormatError, match=r"scan.datx: .*pip install 'tpkern\[vendor\]'"):
        VendorSource().open(tmp_path / "scan.datx")


@pytest.mark.parametrize("variant", [
    {"folder": "scan_001/"},                                    # a zipped folder
    {"namespace": False},                                       # root ISO5436_2, no namespace
    {"empty_offset": True},                                     # <Offset/>: origin 0
    {"folder": "scan_001/", "extras": ("__MACOSX/scan_001/._main.xml", "__MACOSX/._scan_001",
                                       "scan_001/mask.png")},   # macOS forks, a mask
])
def test_x3p_as_other_programs_write_it(tmp_path, variant):
    """Each variant reads with the heights of an independent parse of the same archive (the
    data member read straight with numpy); before, a folder gave "main.xml is missing"."""
    z_m = np.random.default_rng(3).normal(size=(5, 7)) * 1e-7
    path = independent_x3p(tmp_path / "v.x3p", z_m, 2e-5, (1e-4, -2e-4), **variant)
    cloud = X3PSource().open(path)
    with zipfile.ZipFile(path) as archive:
        data = next(n for n in archive.namelist() if n.endswith("bindata/data.bin"))
        heights = np.frombuffer(archive.read(data), "<f4").astype(np.float64) * 1e3
    assert np.array_equal(cloud.points[:, 2], heights)
    origin = (0.0, 0.0) if variant.get("empty_offset") else (0.1, -0.2)
    assert np.allclose(cloud.points[0, :2], origin, atol=1e-15)
    assert np.allclose(cloud.points[1, :2] - cloud.points[0, :2], (0.02, 0.0), atol=1e-15)


@pytest.mark.parametrize("make, message", [
    (lambda p: p.write_bytes(b"PK\x03\x04 this is no zip") or p, "bad zip"),
    (lambda p: independent_x3p(p, np.zeros((3, 3)), 1e-5, main_name="other.xml"),
     "main.xml is missing"),
    (lambda p: independent_x3p(p, np.zeros((3, 3)), 1e-5, md5_ok=False), "checksum mismatch"),
])
def test_corrupt_x3p_names_the_problem(tmp_path, make, message):
    path = tmp_path / "bad.x3p"
    make(path)
    with pytest.raises(CloudFormatError, match=message) as info:
        X3PSource().open(path)
    assert "bad.x3p" in str(info.value)


def test_x3p_wrong_grid_size(tmp_path):
    path = independent_x3p(tmp_path / "short.x3p", np.zeros((4, 5)), 1e-5)
    text = zipfile.ZipFile(path).read("main.xml").decode().replace("<SizeX>5<", "<SizeX>6<")
    raw = zipfile.ZipFile(path).read("bindata/data.bin")
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("main.xml", text)
        archive.writestr("bindata/data.bin", raw)
    with pytest.raises(CloudFormatError, match="6 x 4 F values need"):
        X3PSource().open(path)


def test_interferometer_grid_with_dropouts_gives_a_path_without_nan(tmp_path):
    x = (np.arange(161) - 80) * 0.01
    gx, gy = np.meshgrid(x, x)
    z_m = (0.002 * gx ** 2 + 0.001 * gy ** 2) / 1000.0
    r = np.hypot(gx, gy)
    z_m[(r > 0.3) & (r < 0.33)] = np.nan  # a ring of dropouts
    z_m[::17, ::13] = np.nan
    src = independent_x3p(tmp_path / "scan.x3p", z_m, 1e-5, (-8e-4, -8e-4), dtype="<f8")
    result = CliRunner().invoke(_app(), ["toolpath", str(src), "-o", str(tmp_path / "p.nc"),
                                         "--dialect", "gcode", "--r-out", "0.7", "--feed", "0.02"])
    assert result.exit_code == 0, result.output
    x_, z_, c_ = parse_gcode((tmp_path / "p.nc").read_text())
    assert len(x_) > 1000 and np.isfinite(z_).all() and "nan" not in (tmp_path / "p.nc").read_text()


# --- registry ---------------------------------------------------------------------------------

def _app():
    from tpkern_cli import app

    return app


def test_builtins_are_registered():
    registry = Registry(load_entry_points=False)
    assert {"x3p", "npy-grid"} <= set(registry.sources)
    assert {"power-pmac", "power-pmac-rotary", "gcode", "gcode-g94"} <= set(registry.dialects)
    assert registry.dialects["gcode"].package == "tpkern"


def test_entry_point_discovery_from_an_installed_distribution(monkeypatch, tmp_path):
    monkeypatch.syspath_prepend(str(DATA / "fake_plugin"))
    registry = Registry()
    assert registry.dialects["fake-csv"].package == "tpkern-fake"
    assert registry.dialects["fake-csv"].version == "0.1"
    import io

    from tpkern.plugin.dialects import NCOptions
    from tpkern.testing.conformance import sample_toolpath

    out = io.StringIO()
    registry.dialect("fake-csv").write(sample_toolpath(), out, options=NCOptions())
    assert out.getvalue().count("\n") == len(sample_toolpath())


def test_plugin_failing_at_import_only_warns(monkeypatch):
    monkeypatch.setattr("tpkern.plugin.registry.BUILTIN_PLUGINS",
                        ("tpkern_plugins.does_not_exist", "tpkern_plugins.dialects.gcode"))
    with pytest.warns(RuntimeWarning, match="does_not_exist.*failed to load"):
        registry = Registry(load_entry_points=False)
    assert "gcode" in registry.dialects


def test_duplicate_name_warns_and_first_wins(monkeypatch, tmp_path):
    (tmp_path / "dup_plugin.py").write_text(
        "from tpkern import hookimpl\n"
        "from tpkern_plugins.dialects.gcode import GCode\n"
        "class Other(GCode):\n    description = 'impostor'\n"
        "@hookimpl\ndef register_nc_dialects():\n    return [Other]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr("tpkern.plugin.registry.BUILTIN_PLUGINS",
                        ("tpkern_plugins.dialects.gcode", "dup_plugin"))
    with pytest.warns(RuntimeWarning, match="'gcode' is already registered"):
        registry = Registry(load_entry_points=False)
    assert registry.dialects["gcode"].cls is GCode


def test_load_restriction_by_environment(monkeypatch):
    monkeypatch.setenv("TPKERN_LOAD_PLUGINS", "tpkern_plugins.dialects.power_pmac")
    registry = Registry()
    assert set(registry.dialects) == {"power-pmac", "power-pmac-rotary", "power-pmac-pvt"}
    assert not registry.sources


def test_trace_by_environment(monkeypatch, capsys):
    monkeypatch.setenv("TPKERN_TRACE_PLUGINS", "1")
    Registry(load_entry_points=False)
    assert "register_nc_dialects() -> ['gcode', 'gcode-g94']" in capsys.readouterr().err


def test_nothing_can_open_lists_the_sources(tmp_path):
    (tmp_path / "part.step").write_text("ISO-10303-21;")
    with pytest.raises(tpkern.TpkernError, match="no installed grid source.*x3p"):
        Registry(load_entry_points=False).guess_source(tmp_path / "part.step")


def test_every_hookspec_is_documented_in_the_plugin_guide():
    guide = (Path(__file__).parents[1] / "docs" / "plugins.md").read_text()
    specs = [name for name in dir(hookspecs) if name.startswith("register_")]
    assert specs
    for name in specs:
        assert f"`{name}" in guide, f"hook {name} is not in docs/plugins.md's hook reference"


def test_cli_plugins_export_and_ingest(tmp_path):
    runner = CliRunner()
    app = _app()
    result = runner.invoke(app, ["plugins"])
    assert result.exit_code == 0 and "power-pmac" in result.output and "x3p" in result.output
    x = (np.arange(81) - 40) * 0.025
    gx, gy = np.meshgrid(x, x)
    np.save(tmp_path / "h.npy", 0.001 * gx * gy)
    result = runner.invoke(app, ["ingest", str(tmp_path / "h.npy"), "-o", str(tmp_path / "h.x3p"),
                                 "--spacing", "0.025"])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["ingest", str(tmp_path / "h.x3p"), "-o", str(tmp_path / "h.zarr")])
    assert result.exit_code == 0, result.output
    x3p = tpkern.io.files.read_cloud(tmp_path / "h.zarr")
    # X3P stores metres: mm -> m -> mm is exact to the last bit or two
    assert np.allclose(x3p.points[:, 2], (0.001 * gx * gy).ravel(), rtol=1e-15, atol=0)
    result = runner.invoke(app, ["ingest", str(tmp_path / "h.npy"), "-o", str(tmp_path / "h.dxf"),
                                 "--spacing", "0.025"])
    assert result.exit_code == 1 and "unknown suffix '.dxf'" in result.output
    result = runner.invoke(app, ["toolpath", str(tmp_path / "h.zarr"), "-o",
                                 str(tmp_path / "p.zarr"), "--feed", "0.05", "-q"])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["export", str(tmp_path / "p.zarr"), "--dialect", "power-pmac",
                                 "-o", str(tmp_path / "p.pmc"), "--decimals", "7"])
    assert result.exit_code == 0, result.output
    path = tpkern.io.files.read_toolpath(tmp_path / "p.zarr")
    x_, z_, c_ = parse_pmac((tmp_path / "p.pmc").read_text())
    # the controller's way points (duplicated ends) over the cut equal the path to the last digit
    lead = tpkern.controller.trajectory.LEAD_POINTS
    way = tpkern.controller.trajectory.way_points(z_)[lead:lead + len(path)]
    assert len(c_) == len(path) + 2 * lead
    assert np.abs(way - path.Z).max() <= 0.5e-7 * (1 + 1e-9)
    result = runner.invoke(app, ["export", str(tmp_path / "p.zarr"), "--dialect", "heidenhain",
                                 "-o", str(tmp_path / "p.h")])
    assert result.exit_code == 1 and "installed: gcode" in result.output
    assert not (tmp_path / "p.h").exists()


def test_plugin_raising_at_import_only_warns(monkeypatch, tmp_path):
    (tmp_path / "angry_plugin.py").write_text("raise RuntimeError('licence server down')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr("tpkern.plugin.registry.BUILTIN_PLUGINS",
                        ("angry_plugin", "tpkern_plugins.dialects.power_pmac"))
    with pytest.warns(RuntimeWarning, match="angry_plugin.*licence server down"):
        registry = Registry(load_entry_points=False)
    assert "power-pmac" in registry.dialects


def test_register_commands_adds_a_command(monkeypatch, tmp_path):
    import typer

    (tmp_path / "cmd_plugin.py").write_text(
        "import typer\nfrom tpkern import hookimpl\n"
        "def hello():\n    '''Say hello.'''\n    typer.echo('hello from a plugin')\n"
        "@hookimpl\ndef register_commands(app):\n    app.command()(hello)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr("tpkern.plugin.registry.BUILTIN_PLUGINS", ("cmd_plugin",))
    app = typer.Typer()
    app.command()(lambda: None)  # typer needs one command of its own to make a group
    Registry(load_entry_points=False).pm.hook.register_commands(app=app)
    result = CliRunner().invoke(app, ["hello"])
    assert result.exit_code == 0 and "hello from a plugin" in result.output


def test_failing_dialect_leaves_no_program(tmp_path):
    from tpkern.io.nc import write_program
    from tpkern.plugin.dialects import NCDialect, NCOptions
    from tpkern.testing.conformance import sample_toolpath

    class Broken(NCDialect):
        name = "broken"

        def write(self, path, stream, *, options):
            stream.write("open prog 1\n")
            raise RuntimeError("controller buffer full")

    with pytest.raises(RuntimeError):
        write_program(sample_toolpath(), Broken(), tmp_path / "part.pmc", NCOptions())
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("dialect_class", [GCode, GCodeG94])
def test_every_gcode_line_passes_an_independent_rs274_parser(dialect_class):
    """pygcode reads every line of the program; ';' inside a comment (which ends a block on
    ISO/Fanuc-style controllers) had made it reject the header."""
    import io

    from pygcode import Line

    from tpkern.plugin.dialects import NCOptions
    from tpkern.testing.conformance import sample_toolpath

    path = sample_toolpath()
    stream = io.StringIO()
    dialect_class().write(path, stream, options=NCOptions(decimals=7, source="a;b(c)%.zarr"))
    moves = []
    for text in stream.getvalue().splitlines():
        line = Line(text)  # raises on anything it cannot read
        words = {w.letter: float(w.value) for w in line.block.words}
        if "G01" in text and "X" in words:
            moves.append((words["X"], words["Z"], words["C"]))
    moves = np.array(moves)
    assert len(moves) == len(path)
    assert np.abs(moves[:, 0] - path.X).max() <= 0.5e-7 * (1 + 1e-9)
    assert np.abs(moves[:, 1] - path.Z).max() <= 0.5e-7 * (1 + 1e-9)
    assert np.abs(moves[:, 2] - path.c).max() <= 0.5e-7 * (1 + 1e-9)


def edited_after_its_checksum(path, z_m):
    """As x3ptools' csafe-logo.x3p ships: main.xml edited after md5checksum.hex was written
    (its point data, and the MD5 main.xml states for it, intact)."""
    independent_x3p(path, z_m, 1e-5)
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    members["md5checksum.hex"] = (hashlib.md5(members["main.xml"]).hexdigest()
                                  + " *main.xml\n").encode()
    members["main.xml"] = members["main.xml"].replace(b"<Revision>ISO5436 - 2000",
                                                      b"<Revision>ISO5436-2000 ")
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return path


def test_an_x3p_edited_after_its_checksum_reads_with_a_warning(tmp_path):
    """Tried as a new user would: such a file was refused ("checksum mismatch: main.xml has
    MD5 ..., md5checksum.hex says ..."), though its point data verify. Now it is read with a
    warning naming both sums; strict refuses it; corrupted point data stay refused."""
    import warnings

    from tpkern.errors import ChecksumWarning

    z_m = np.arange(12, dtype=float).reshape(3, 4) * 1e-7
    path = edited_after_its_checksum(tmp_path / "logo.x3p", z_m)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cloud = X3PSource().open(path)
    assert np.allclose(cloud.points[:, 2], z_m.ravel() * 1e3, rtol=1e-6)
    message = " ".join(str(w.message) for w in caught if issubclass(w.category, ChecksumWarning))
    with zipfile.ZipFile(path) as archive:
        actual = hashlib.md5(archive.read("main.xml")).hexdigest()
        stated = archive.read("md5checksum.hex").decode().split()[0]
    assert actual in message and stated in message and "logo.x3p" in message
    with pytest.raises(CloudFormatError, match="strict"):
        X3PSource().open(path, strict=True)
    # the data corrupted as well: refused, naming the data's sums
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    members["bindata/data.bin"] = members["bindata/data.bin"][:-1] + b"\x01"
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    with pytest.raises(CloudFormatError, match="bindata/data.bin has MD5"):
        X3PSource().open(path)


def test_the_command_line_shows_the_checksum_warning_and_strict_refuses(tmp_path):
    from typer.testing import CliRunner

    from tpkern_cli import app

    z_m = np.fromfunction(lambda j, i: 1e-7 * (i + j), (40, 40))
    path = edited_after_its_checksum(tmp_path / "logo.x3p", z_m)
    runner = CliRunner()
    done = runner.invoke(app, ["ingest", str(path), "-o", str(tmp_path / "logo.zarr")])
    flat = " ".join(done.output.split())
    assert done.exit_code == 0, done.output
    assert "warning:" in flat and "md5checksum.hex" in flat and "Traceback" not in flat
    refused = runner.invoke(app, ["ingest", str(path), "-o", str(tmp_path / "s.zarr"),
                                  "--strict"])
    assert refused.exit_code == 1 and not (tmp_path / "s.zarr").exists()
