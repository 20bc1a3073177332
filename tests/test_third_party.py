"""A plugin package written outside tpkern, installed with pip, used with no change to tpkern."""
import base64
import hashlib
import os
import subprocess
import sys
import textwrap
import zipfile

import numpy as np

PLUGIN = '''
import numpy as np
from tpkern import hookimpl
from tpkern.plugin.dialects import NCDialect, machine_axes
from tpkern.plugin.sources import GridSource
from tpkern.types import Cloud


class Semicolons(NCDialect):
    name = "acme-semicolon"
    description = "ACME lathe: X;Z;C rows"
    suffix = ".acme"

    def write(self, path, stream, *, options):
        x, z, c = machine_axes(path, options)
        for row in zip(x, z, c):
            stream.write(";".join(f"{v:.{options.decimals}f}" for v in row) + "\\n")


class AcmeHeights(GridSource):
    name = "acme-heights"
    description = "ACME probe: 'ACME' then x y z rows"
    suffixes = (".acm",)
    magic = b"ACME"

    def open(self, path):
        rows = np.loadtxt(path, skiprows=1)
        return Cloud(rows, attrs={"source": str(path)})


@hookimpl
def register_nc_dialects():
    return [Semicolons]


@hookimpl
def register_grid_sources():
    return [AcmeHeights]
'''

def build_wheel(directory):
    """The package as a wheel (PEP 427), built by hand so the test needs no build backend."""
    dist = "acme_tpkern-2.1.dist-info"
    files = {
        "acme_tpkern.py": textwrap.dedent(PLUGIN).encode(),
        f"{dist}/METADATA": b"Metadata-Version: 2.1\nName: acme-tpkern\nVersion: 2.1\n",
        f"{dist}/WHEEL": b"Wheel-Version: 1.0\nGenerator: hand\nRoot-Is-Purelib: true\n"
                         b"Tag: py3-none-any\n",
        f"{dist}/entry_points.txt": b"[tpkern]\nacme = acme_tpkern\n",
    }
    record = []
    for name, data in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
        record.append(f"{name},sha256={digest},{len(data)}")
    record.append(f"{dist}/RECORD,,")
    wheel = directory / "acme_tpkern-2.1-py3-none-any.whl"
    with zipfile.ZipFile(wheel, "w") as archive:
        for name, data in files.items():
            archive.writestr(name, data)
        archive.writestr(f"{dist}/RECORD", "\n".join(record) + "\n")
    return wheel


def test_pip_installed_plugin_adds_a_dialect_and_a_source(tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index",
                    "--target", str(target), str(build_wheel(tmp_path))], check=True)
    env = dict(os.environ, PYTHONPATH=str(target))

    def tpkern(*args):
        return subprocess.run([sys.executable, "-m", "tpkern_cli", *map(str, args)], env=env,
                              capture_output=True, text=True)

    listing = tpkern("plugins")
    assert listing.returncode == 0, listing.stderr
    assert "acme-semicolon" in listing.stdout and "acme-heights" in listing.stdout
    assert "acme-tpkern" in listing.stdout and "2.1" in listing.stdout

    g = (np.arange(41) - 20) * 0.05
    x, y = [a.ravel() for a in np.meshgrid(g, g)]
    np.savetxt(tmp_path / "part.acm", np.column_stack([x, y, 0.01 * x * x]), header="ACME",
               comments="")
    run = tpkern("toolpath", tmp_path / "part.acm", "-o", tmp_path / "part.acme", "--dialect",
                 "acme-semicolon", "--feed", "0.1", "--tool-radius", "0.5")
    assert run.returncode == 0, run.stderr
    rows = np.loadtxt(tmp_path / "part.acme", delimiter=";")
    assert rows.shape[1] == 3 and np.all(np.diff(rows[:, 2]) > 0)
    run = tpkern("toolpath", tmp_path / "part.acm", "-o", tmp_path / "part.zarr", "--feed", "0.1",
                 "--tool-radius", "0.5", "-q")
    assert run.returncode == 0, run.stderr
    export = tpkern("export", tmp_path / "part.zarr", "--dialect", "acme-semicolon", "-o",
                    tmp_path / "again.acme")
    assert export.returncode == 0, export.stderr
    assert (tmp_path / "again.acme").read_text() == (tmp_path / "part.acme").read_text()
