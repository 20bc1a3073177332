"""The public surface holds: the recorded API, the 0.1.0 import paths as deprecated aliases,
a 0.1.0 plugin verbatim, the scaffold's packages, and the mends `tpkern plugins` names."""
import json
import os
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import tpkern
from tpkern.testing.api_surface import differences, surface

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data"
RECORD = DATA / "api" / f"{tpkern.__version__}.json"


def test_the_public_surface_is_the_recorded_one():
    """A removed name or a changed signature fails here until the record
    (`python -m tpkern.testing.api_surface --write tests/data/api/<version>.json`) and
    CHANGELOG.md say so."""
    assert RECORD.exists(), f"no recorded surface for {tpkern.__version__}: write {RECORD}"
    assert differences(json.loads(RECORD.read_text()), surface()) == []
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert re.search(rf"^## \[{re.escape(tpkern.__version__)}\]", changelog, re.M), (
        "CHANGELOG.md has no section for this version")


def test_the_api_check_fails_on_a_removed_name(tmp_path):
    """In a copy of the package with one name taken out of tpkern.plugin's __all__ (and
    one signature changed), the check exits 1 naming both."""
    copy = tmp_path / "tpkern"
    shutil.copytree(ROOT / "tpkern", copy, ignore=shutil.ignore_patterns("__pycache__"))
    init = copy / "plugin" / "__init__.py"
    init.write_text(init.read_text().replace('"machine_program", ', "", 1))
    hooks = copy / "plugin" / "dialects.py"
    text = hooks.read_text()
    hooks.write_text(text.replace("def machine_axes(path: ToolPath, options: NCOptions)",
                                  "def machine_axes(path: ToolPath, options: NCOptions, "
                                  "flip=False)", 1))
    result = subprocess.run([sys.executable, "-m", "tpkern.testing.api_surface", "--check",
                             str(RECORD)], cwd=tmp_path, capture_output=True, text=True,
                            env=dict(os.environ, PYTHONPATH=str(tmp_path)))
    assert result.returncode == 1, result.stdout + result.stderr
    assert "removed: tpkern.plugin.machine_program" in result.stdout
    assert "changed: tpkern.plugin.machine_axes" in result.stdout and "flip" in result.stdout
    again = subprocess.run([sys.executable, "-m", "tpkern.testing.api_surface", "--check",
                            str(RECORD)], cwd=ROOT, capture_output=True, text=True)
    assert again.returncode == 0, again.stdout


def test_every_plugin_name_is_exported_and_lazy_ones_resolve():
    import tpkern.plugin as plugin

    for name in plugin.__all__:
        assert getattr(plugin, name) is not None, name
    assert set(plugin.__all__) <= set(dir(plugin))
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        plugin.nothing  # noqa: B018


@pytest.mark.parametrize("module", ["tpkern.dialects", "tpkern.sources", "tpkern.nc",
                                    "tpkern.hookspecs"])
def test_the_0_1_0_import_paths_work_and_warn(module):
    """Every public name of 0.1.0's plugin modules (recorded from commit 1c5a9f7) imports
    from where 0.1.0 had it, with a DeprecationWarning naming the new place."""
    import importlib

    names = json.loads((DATA / "api" / "0.1.0-names.json").read_text())["names"]
    sys.modules.pop(module, None)
    with pytest.warns(DeprecationWarning, match=rf"{re.escape(module)} is deprecated .* "
                                                r"removed in 0\.3\.0: .*tpkern\.(plugin|io)"):
        imported = importlib.import_module(module)
    missing = [n for n in names[module] if not hasattr(imported, n)]
    assert missing == []
    top = [n for n in names["tpkern"] if not hasattr(tpkern, n)]
    assert top == []


def pip_target(packages, target):
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--target", str(target), *map(str, packages)], check=True)
    return dict(os.environ, PYTHONPATH=str(target))


def tpkern_cli(env, *args):
    return subprocess.run([sys.executable, "-m", "tpkern_cli", *map(str, args)], env=env,
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def sphere_store(tmp_path_factory):
    folder = tmp_path_factory.mktemp("part")
    result = tpkern_cli(None, "surface", "sphere", "-o", folder / "part.zarr", "--aperture",
                        "2", "--spacing", "0.05")
    assert result.returncode == 0, result.stderr
    return folder / "part.zarr"


def test_the_0_1_0_readme_dialect_verbatim_lists_writes_and_warns(tmp_path, sphere_store):
    """The dialect of 0.1.0's README ("Writing a plugin"), verbatim, as its own package."""
    package = tmp_path / "my-controller"
    package.mkdir()
    shutil.copy(DATA / "v0.1.0" / "my_controller.py", package)
    (package / "pyproject.toml").write_text(
        '[build-system]\nrequires = ["setuptools>=61"]\nbuild-backend = "setuptools.build_meta"'
        '\n\n[project]\nname = "my-controller"\nversion = "0.1"\n\n[tool.setuptools]\n'
        'py-modules = ["my_controller"]\n\n[project.entry-points.tpkern]\n'
        'my-controller = "my_controller"\n')
    env = pip_target([package], tmp_path / "site")
    listing = tpkern_cli(env, "plugins")
    assert listing.returncode == 0, listing.stderr
    assert "my-controller" in listing.stdout and "skipped" not in listing.stdout
    said = " ".join((listing.stdout + listing.stderr).split())
    assert "DeprecationWarning: tpkern.dialects is deprecated" in said
    assert "import NCDialect, NCOptions, machine_axes, machine_program from tpkern.plugin" in said
    assert "plugin 'my-controller' uses a deprecated import" in said
    run = tpkern_cli(env, "toolpath", sphere_store, "-o", tmp_path / "part.txt", "--dialect",
                     "my-controller", "--tool-radius", "0.5", "--feed", "0.1", "--r-out", "1.5")
    assert run.returncode == 0, run.stderr
    rows = [line.split(",") for line in (tmp_path / "part.txt").read_text().splitlines()]
    assert len(rows) > 100 and all(len(r) == 3 for r in rows)
    assert float(rows[0][0]) == 1.5 and float(rows[-1][0]) == 0.0


@pytest.mark.parametrize("kind", ["dialect", "source"])
def test_the_scaffold_is_a_package_that_passes_its_own_tests(kind, tmp_path, sphere_store):
    name = "acme" if kind == "dialect" else "acme-map"
    out = tmp_path / name
    made = tpkern_cli(None, "plugin", "new", kind, name, "-o", out)
    assert made.returncode == 0, made.stderr
    env = pip_target([out], tmp_path / "site")
    tests = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                            str(out)], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert tests.returncode == 0, tests.stdout[-3000:]
    passed = int(re.search(r"(\d+) passed", tests.stdout).group(1))
    assert passed >= (10 if kind == "dialect" else 4), tests.stdout[-500:]
    listing = tpkern_cli(env, "plugins")
    assert re.search(rf"{'NC dialect' if kind == 'dialect' else 'grid source'}\s*│\s*{name}\s",
                     listing.stdout), listing.stdout
    if kind == "dialect":
        run = tpkern_cli(env, "toolpath", sphere_store, "-o", tmp_path / "part.acme",
                         "--dialect", name, "--tool-radius", "0.5", "--feed", "0.1",
                         "--r-out", "1.5")
        assert run.returncode == 0, run.stderr
        text = (tmp_path / "part.acme").read_text()
        assert text.startswith("; tool path by tpkern") and "\nX1.500000 Z" in text
    else:
        part = tmp_path / "part.acme-map"
        heights = "\n".join(" ".join(f"{((i - 20) ** 2 + (j - 20) ** 2) * 2.5e-3 / 40:.9f}"
                                     for i in range(41)) for j in range(41))
        part.write_text(f"ACME-MAP-MAP 41 41 -1.0 -1.0 0.05 0.05\n{heights}\n")
        run = tpkern_cli(env, "toolpath", part, "-o", tmp_path / "part.nc", "--dialect", "gcode",
                         "--tool-radius", "0.5", "--feed", "0.1", "--r-out", "0.8")
        assert run.returncode == 0, run.stderr
        assert "source: " in (tmp_path / "part.nc").read_text()


def test_the_scaffold_refuses_a_bad_name_and_a_full_folder(tmp_path):
    bad = tpkern_cli(None, "plugin", "new", "dialect", "Acme Lathe", "-o", tmp_path / "x")
    assert bad.returncode == 1 and "plugin name 'Acme Lathe'" in bad.stderr
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("mine")
    full = tpkern_cli(None, "plugin", "new", "source", "acme", "-o", tmp_path / "full")
    assert full.returncode == 1 and "is not empty" in full.stderr
    assert sorted(p.name for p in (tmp_path / "full").iterdir()) == ["keep.txt"]


def broken_plugin(tmp_path, name, text):
    folder = tmp_path / name
    (folder / f"{name}.dist-info").mkdir(parents=True)
    (folder / f"{name}.py").write_text(text)
    (folder / f"{name}.dist-info" / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {name}\nVersion: 1.0\n")
    (folder / f"{name}.dist-info" / "entry_points.txt").write_text(
        f"[tpkern]\n{name} = {name}\n")
    return dict(os.environ, PYTHONPATH=str(folder))


@pytest.mark.parametrize("text, mend", [
    ("from tpkern.plugin.hookspecs import hookimpl\nfrom tpkern.plugin import NoSuchThing\n",
     "cannot import name 'NoSuchThing'"),
    ("from tpkern.io.dialects import NCDialect\n",
     "mend: tpkern.plugin exports what plugins use"),
    ("from tpkern.plugin import hookimpl\n\n@hookimpl\ndef register_nc_dialect():\n"
     "    return []\n",
     "register_nc_dialect is marked @hookimpl but tpkern has no hook of that name (the "
     "hookspecs in tpkern.plugin.hookspecs: register_commands, register_grid_sources, "
     "register_nc_dialects); did you mean register_nc_dialects?"),
])
def test_a_skipped_plugin_is_listed_with_what_failed_and_the_mend(tmp_path, text, mend):
    env = broken_plugin(tmp_path, "shopdialect", text)
    listing = tpkern_cli(env, "plugins")
    assert listing.returncode == 0
    said = " ".join(listing.stdout.split())
    assert "skipped plugin 'shopdialect'" in said and mend in said, said
    run = tpkern_cli(env, "export", tmp_path / "none.zarr", "--dialect", "shopdialect",
                     "-o", tmp_path / "x.nc")
    assert run.returncode == 1
    assert "Plugin 'shopdialect' failed to load" in " ".join(run.stderr.split()), run.stderr


def test_the_registry_names_the_new_import_for_a_moved_one():
    from tpkern.plugin.registry import mend

    exc = ModuleNotFoundError("No module named 'tpkern.dialects'", name="tpkern.dialects")
    assert mend(exc) == " (mend: import from tpkern.plugin)"
    exc = ImportError("cannot import name 'machine_axes' from 'tpkern.io.nc'",
                      name="tpkern.io.nc")
    assert mend(exc) == " (mend: from tpkern.plugin import machine_axes)"
    assert mend(ValueError("x")) == ""


def test_version_everywhere():
    from importlib.metadata import version

    assert version("tpkern") == tpkern.__version__ == "0.2.0"
    result = tpkern_cli(None, "--version")
    assert result.returncode == 0 and result.stdout.strip() == f"tpkern {tpkern.__version__}"


def test_the_example_profile_is_a_command_away(tmp_path):
    from tpkern.controller.machine import read_profile

    out = tmp_path / "lathe.toml"
    result = tpkern_cli(None, "machine", "example", "-o", out)
    assert result.returncode == 0, result.stderr
    shipped = (ROOT / "tpkern" / "data" / "machine-example.toml").read_text()
    assert out.read_text() == shipped
    assert read_profile(out).feed_time_ms == 1000.0
    again = tpkern_cli(None, "machine", "example", "-o", out)
    assert again.returncode == 1 and "exists" in again.stderr


def test_the_wheel_carries_the_example_profile_and_builds_quietly(tmp_path):
    """`pip wheel .` with the package data declared: the profile in the wheel, no setuptools
    warning about tpkern.data."""
    import zipfile

    with warnings.catch_warnings():
        result = subprocess.run([sys.executable, "-m", "pip", "wheel", "-v", "--no-deps", "-w",
                                 str(tmp_path), str(ROOT)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "tpkern.data" not in result.stdout + result.stderr
    wheel = next(tmp_path.glob("tpkern-*.whl"))
    assert "tpkern/data/machine-example.toml" in zipfile.ZipFile(wheel).namelist()
