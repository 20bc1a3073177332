"""A new plugin package from a template: ``tpkern plugin new dialect|source NAME -o DIR``.

The package is pip-installable and complete: a pyproject with the entry point, one module with
a working minimal dialect (X Z C rows, one per point) or grid source (a text height map), the
shipped conformance suite wired up in ``tests/``, and a README. It passes its own tests
unchanged; the author then edits the writer or the reader for their controller or format.
Everything it imports is in :mod:`tpkern.plugin`.
"""
from __future__ import annotations

import re
from pathlib import Path

from ..errors import ToolpathParameterError

KINDS = ("dialect", "source")
NAME = re.compile(r"^[a-z][a-z0-9-]*$")

PYPROJECT = '''\
[build-system]
requires = ["setuptools>=61"]
build-backend = "setuptools.build_meta"

[project]
name = "tpkern-{name}"
version = "0.1.0"
description = "{description}"
requires-python = ">=3.9"
dependencies = ["tpkern>={tpkern_minor}"]

[project.optional-dependencies]
test = ["pytest>=7"]

# how tpkern finds the plugin: the entry-point group "tpkern"
[project.entry-points.tpkern]
{name} = "{module}"

[tool.setuptools]
py-modules = ["{module}"]

[tool.pytest.ini_options]
testpaths = ["tests"]
'''

DIALECT = '''\
"""{description}: a tpkern NC dialect (written by `tpkern plugin new dialect {name}`).

One row per tool-path point, ``X.. Z.. C..``, after a header of ``;`` comment lines. Edit
``write_stream`` for your controller's syntax; keep ``trajectory`` saying how it moves
between the rows ("linear": straight lines, as G01).
"""
from tpkern.plugin import (
    NCDialect,
    header_facts,
    hookimpl,
    machine_program,
    motion_facts,
    program_for_blocks,
)


class {cls}(NCDialect):
    name = "{name}"                  # what `tpkern toolpath --dialect` takes
    description = "{description}"
    suffix = ".{name}"
    comment_prefix = ";"
    trajectory = "linear"

    def write(self, path, stream, *, options):
        self.write_stream(path.summary(), [path], stream, options=options)

    def write_stream(self, summary, blocks, stream, *, options):
        # the points the controller is to pass through (timed by a machine profile where
        # one is given), in machine axes: signs, Z reference and offset applied
        program = program_for_blocks(summary, blocks, self, options)
        (x, z, c), _ = machine_program(program, summary.tool.radius, options)
        for fact in header_facts(summary, options) + motion_facts(self.trajectory):
            stream.write(f"; {{fact}}\\n")
        d = options.decimals
        for row in zip(x, z, c):
            stream.write(f"X{{row[0]:.{{d}}f}} Z{{row[1]:.{{d}}f}} C{{row[2]:.{{d}}f}}\\n")


@hookimpl
def register_nc_dialects():
    return [{cls}]
'''

DIALECT_TESTS = '''\
"""tpkern's conformance suite for NC dialects, run on this one."""
import re

import numpy as np

from tpkern.plugin import NCDialectTests
from {module} import {cls}

ROW = re.compile(r"^X(-?[0-9.]+) Z(-?[0-9.]+) C(-?[0-9.]+)$")


class Test{cls}(NCDialectTests):
    dialect_class = {cls}

    def parse(self, text):
        rows = [ROW.match(line) for line in text.splitlines()]
        values = np.array([[float(v) for v in m.groups()] for m in rows if m])
        return values[:, 0], values[:, 1], values[:, 2]
'''

SOURCE = '''\
"""{description}: a tpkern grid source (written by `tpkern plugin new source {name}`).

Reads (and writes) a text height map: a first line ``{magic} nx ny x0 y0 dx dy`` (mm), then
ny rows of nx heights in mm, ``nan`` where the instrument saw nothing. Edit ``open`` for
your instrument's format; raise CloudFormatError naming the file and the field.
"""
from pathlib import Path

import numpy as np

from tpkern.plugin import Cloud, CloudFormatError, GridInfo, GridSource, hookimpl

MAGIC = "{magic}"


class {cls}(GridSource):
    name = "{name}"                  # what `--source` takes
    description = "{description}"
    suffixes = (".{name}",)
    magic = MAGIC.encode()
    can_write = True

    def open(self, path):
        path = Path(path)
        with open(path) as f:
            head = f.readline().split()
            if not head or head[0] != MAGIC or len(head) != 7:
                raise CloudFormatError(f"{{path}}: first line must be "
                                       f"'{{MAGIC}} nx ny x0 y0 dx dy'")
            try:
                nx, ny = int(head[1]), int(head[2])
                x0, y0, dx, dy = (float(v) for v in head[3:])
                z = np.loadtxt(f, ndmin=2)
            except ValueError as exc:
                raise CloudFormatError(f"{{path}}: {{exc}}") from None
        if z.shape != (ny, nx):
            raise CloudFormatError(f"{{path}}: heights have shape {{z.shape}}, the first line "
                                   f"says {{ny}} rows of {{nx}}")
        gx, gy = np.meshgrid(x0 + dx * np.arange(nx), y0 + dy * np.arange(ny))
        points = np.column_stack([gx.ravel(), gy.ravel(), z.ravel()])
        return Cloud(points, kind="grid", grid=GridInfo((x0, y0), (dx, dy), (ny, nx)),
                     attrs={{"source": str(path), "format": "{name}"}})

    def write(self, cloud, path):
        if cloud.grid is None:
            raise CloudFormatError(f"{{path}}: a {name} file holds a gridded cloud")
        (x0, y0), (dx, dy), (ny, nx) = cloud.grid.origin, cloud.grid.spacing, cloud.grid.shape
        z = cloud.points[:, 2].reshape(ny, nx)
        partial = Path(str(path) + ".partial")  # complete or absent: renamed when written
        with open(partial, "w") as f:
            f.write(f"{{MAGIC}} {{nx}} {{ny}} {{x0!r}} {{y0!r}} {{dx!r}} {{dy!r}}\\n")
            np.savetxt(f, z, fmt="%.17g")
        partial.replace(path)


@hookimpl
def register_grid_sources():
    return [{cls}]
'''

SOURCE_TESTS = '''\
"""tpkern's conformance suite for grid sources, run on this one."""
import numpy as np

from tpkern.plugin import GridSourceTests
from {module} import MAGIC, {cls}


class Test{cls}(GridSourceTests):
    source_class = {cls}

    def make_file(self, tmp_path):
        nx, ny, x0, y0, d = 5, 4, -1.0, -0.75, 0.5
        gx, gy = np.meshgrid(x0 + d * np.arange(nx), y0 + d * np.arange(ny))
        z = 0.01 * gx * gx + 0.02 * gy
        z[1, 2] = np.nan  # a dropout
        path = tmp_path / "part.{name}"
        with open(path, "w") as f:
            f.write(f"{{MAGIC}} {{nx}} {{ny}} {{x0}} {{y0}} {{d}} {{d}}\\n")
            np.savetxt(f, z, fmt="%.17g")
        return path, np.column_stack([gx.ravel(), gy.ravel(), z.ravel()])
'''

README = '''\
# tpkern-{name}

{description}: a tpkern {kind} plugin, written by `tpkern plugin new {kind} {name}`.

    pip install .            # tpkern finds it through the entry point "tpkern"
    tpkern plugins           # lists {name}
    pip install ".[test]" && pytest   # tpkern's conformance suite for a {kind}

{usage}

Everything the module imports is in `tpkern.plugin`, the public surface for plugin authors
(its `__all__`); see tpkern's plugin docs.
'''


def write_plugin(kind: str, name: str, out: Path) -> list[Path]:
    """Write the package for a new ``kind`` ("dialect" or "source") named ``name`` into the
    new folder ``out``; returns the files written."""
    from .. import __version__

    if kind not in KINDS:
        raise ToolpathParameterError(f"plugin kind {kind!r}: one of {', '.join(KINDS)}")
    if not NAME.match(name):
        raise ToolpathParameterError(f"plugin name {name!r}: lower-case letters, digits and "
                                     "'-', starting with a letter (it is what --dialect or "
                                     "--source takes)")
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise ToolpathParameterError(f"{out}: exists and is not empty; give a new folder")
    module = "tpkern_" + name.replace("-", "_")
    cls = "".join(part.capitalize() for part in name.split("-")) + (
        "Dialect" if kind == "dialect" else "Source")
    what = "X Z C rows for the " if kind == "dialect" else "text height maps of the "
    fields = dict(name=name, module=module, cls=cls, kind=kind, magic=name.upper() + "-MAP",
                  description=f"{what}{name} {'controller' if kind == 'dialect' else 'instrument'}",
                  tpkern_minor=".".join(__version__.split(".")[:2]))
    usage = (f"    tpkern toolpath part.zarr -o part.{name} --dialect {name} ..."
             if kind == "dialect" else
             f"    tpkern toolpath part.{name} -o part.nc --dialect gcode ...")
    module_text, tests = (DIALECT, DIALECT_TESTS) if kind == "dialect" else (SOURCE, SOURCE_TESTS)
    files = {"pyproject.toml": PYPROJECT, f"{module}.py": module_text,
             f"tests/test_{module}.py": tests, "README.md": README}
    written = []
    for relative, template in files.items():
        path = out / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(template.format(usage=usage, **fields))
        written.append(path)
    return written
