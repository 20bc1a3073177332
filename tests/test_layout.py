"""The house rules of the code base, checked on every run: a thin CLI, the method decided in
one module, short functions, every package installed, ruff clean."""
import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CLI_MAX_LINES = 60
LIBRARY_MAX_LINES = 80
MODE_NAMES = r"(linear|cubic|high-order|plane-fit|quadratic-fit|scan-triangulation)"


def sources(folder: str):
    return sorted((ROOT / folder).rglob("*.py"))


def functions(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node.name, node.end_lineno - node.lineno + 1


@pytest.mark.parametrize("folder, limit", [("cli", CLI_MAX_LINES),
                                           ("tpkern", LIBRARY_MAX_LINES)])
def test_functions_are_short(folder, limit):
    """Whole definitions (signature and docstring included)."""
    long = [f"{p.relative_to(ROOT)}:{name} ({n} lines)" for p in sources(folder)
            for name, n in functions(p) if n > limit]
    assert not long, long


def test_the_cli_holds_no_numpy_and_turns_only_tpkern_errors_into_exit_codes():
    import inspect

    from tpkern_cli._common import handle_errors

    for path in sources("cli"):
        text = path.read_text()
        assert not re.search(r"^\s*(import numpy|from numpy)", text, re.M), path
        assert "np." not in text, path
    # anything but the library's own errors (and running out of memory) is a bug to see
    caught = re.findall(r"except ([\w(), ]+?)(?: as \w+)?:", inspect.getsource(handle_errors))
    assert sorted(caught) == ["MemoryError", "TpkernError"], caught


def test_no_mode_is_decided_outside_the_method_module():
    """The method's modes are compared in tpkern/method/strategy.py only, the controller
    models' in tpkern/controller/trajectory.py only: everything else asks the object."""
    owners = {ROOT / "tpkern" / "method" / "strategy.py",
              ROOT / "tpkern" / "controller" / "trajectory.py"}
    pattern = re.compile(rf"(==|!=)\s*[\"']{MODE_NAMES}[\"']|[\"']{MODE_NAMES}[\"']\s*(==|!=)"
                         rf"|\b(interp|normals|interpolation|trajectory)\s*(==|!=)")
    found = [f"{p.relative_to(ROOT)}:{i}" for folder in ("tpkern", "cli", "plugins")
             for p in sources(folder) if p not in owners
             for i, line in enumerate(p.read_text().splitlines(), 1)
             if pattern.search(line.split("#")[0])]
    assert not found, found


def test_every_package_is_installed():
    """pyproject.toml lists the packages one by one: a new folder must be added there."""
    text = (ROOT / "pyproject.toml").read_text()
    block = re.search(r"\[tool\.setuptools\]\s*packages = \[(.*?)\]", text, re.S).group(1)
    listed = set(re.findall(r'"(tpkern(?:\.\w+)*)"', block))
    packages = {".".join(p.parent.relative_to(ROOT).parts)
                for p in (ROOT / "tpkern").rglob("__init__.py")}
    assert packages <= listed, sorted(packages - listed)


def test_ruff_is_clean():
    ruff = shutil.which("ruff") or shutil.which("ruff", path=str(Path(sys.executable).parent))
    if ruff is None:
        pytest.skip("ruff is not installed (pip install '.[test]')")
    result = subprocess.run([ruff, "check", str(ROOT)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout[-3000:]


def mypy(*args: str) -> subprocess.CompletedProcess:
    pytest.importorskip("mypy", reason="mypy is not installed (pip install '.[test]')")
    return subprocess.run([sys.executable, "-m", "mypy", "--config-file",
                           str(ROOT / "pyproject.toml"), *args], capture_output=True, text=True,
                          cwd=ROOT)


def test_mypy_is_clean():
    """The library, the command line and the built-in plugins type-check (pyproject.toml's
    [tool.mypy]: the kernels' Taichi bodies skipped)."""
    result = mypy()
    assert result.returncode == 0, result.stdout[-3000:]


def test_mypy_catches_a_wrong_type_crossing_a_layer(tmp_path):
    """The check is strict enough to see a caller hand a layer the wrong type."""
    caller = tmp_path / "caller.py"
    caller.write_text("from tpkern.controller.two_axis import cycle_time\n"
                      "from tpkern.types import Spiral\n"
                      "Spiral(r_out='10')\n"
                      "cycle_time(Spiral(), 2000.0)\n")
    result = mypy(str(caller))
    assert result.returncode == 1
    assert 'Argument "r_out" to "Spiral" has incompatible type "str"' in result.stdout
    assert 'Argument 1 to "cycle_time" has incompatible type "Spiral"' in result.stdout


def test_the_cli_choices_are_the_librarys():
    """The command line's enum choices are written out for typer; they must stay the lists
    the library checks (a value the CLI offers and the library refuses is a bug)."""
    from tpkern.controller.trajectory import PRECOMPENSATIONS
    from tpkern.correction.form_error import FILTERS
    from tpkern.pipeline.run import AXES_CHOICES
    from tpkern.plugin.dialects import Z_REFERENCES
    from tpkern.runtime import ARCHS
    from tpkern_cli.options import Arch, Axes, FilterKind, Precompensation, ZReference

    for choices, library in ((Arch, ARCHS), (Precompensation, PRECOMPENSATIONS),
                             (FilterKind, FILTERS), (ZReference, Z_REFERENCES),
                             (Axes, AXES_CHOICES)):
        assert tuple(c.value for c in choices) == library, choices


# --- the import graph ------------------------------------------------------------------------

# each room imports only from rooms of a lower rank (or its own); the base modules from the
# base alone. The pipeline runs files to files, so io sits below it; the controller models
# are what the method's axis zone and every writer use. The measured tool needs nothing but
# the base; the analytic surfaces' samplers follow the method's spiral (a probe scan), the
# plugin contracts check options against the controller models and the method, and every
# file reader and writer goes through them; the FTS table runs the pipeline.
RANKS = {"tool": 0, "kernels": 1, "controller": 2, "method": 3, "surfaces": 4, "plugin": 4,
         "io": 5, "pipeline": 6, "correction": 7, "testing": 7, "fts": 7, "paper": 8,
         "pages": 8}
BASE = {"tpkern.errors", "tpkern.types", "tpkern.runtime", "tpkern.progress",
        "tpkern.plugin.hookspecs"}
# at the top of tpkern/ only the base, the package's face and the pictures, and the 0.1.0
# import paths kept as deprecated aliases until 0.3.0 (CHANGELOG.md)
TOP_LEVEL = {"__init__.py", "errors.py", "types.py", "runtime.py", "progress.py", "plots.py",
             "dialects.py", "sources.py", "nc.py", "hookspecs.py"}


def tpkern_imports():
    """Every tpkern module and the tpkern modules it imports, at its top or in a function."""
    def name(path):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)

    modules = {name(p): p for p in sources("tpkern")}
    graph = {}
    for module, path in modules.items():
        package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = (".".join(base + ([node.module] if node.module else []))
                          if node.level else node.module or "")
                found |= {f"{target}.{a.name}" if f"{target}.{a.name}" in modules else target
                          for a in node.names}
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
        graph[module] = {t for t in found if t in modules and t != module}
    return graph


def cycles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_circle():
    """No module imports, at its top or in a function, what imports it back: once nine files
    ran in one circle (the simulation, the checks, the pipeline and the corrective pass)."""
    assert cycles(tpkern_imports()) == []


def test_the_rooms_import_downward_only():
    graph = tpkern_imports()

    def rank(module):
        parts = module.split(".")
        return RANKS.get(parts[1]) if len(parts) > 2 else None

    upward = [f"{a} -> {b}" for a, targets in graph.items() for b in targets
              if rank(a) is not None and rank(b) is not None and rank(b) > rank(a)]
    upward += [f"{a} -> {b}" for a in BASE for b in graph.get(a, ()) if b not in BASE]
    assert upward == []


def test_every_module_has_a_room():
    """A new module goes into a room (a folder with a rank), not loose at the top."""
    package = ROOT / "tpkern"
    loose = sorted(p.name for p in package.glob("*.py"))
    assert set(loose) == TOP_LEVEL
    rooms = sorted(p.name for p in package.iterdir() if (p / "__init__.py").exists())
    assert set(rooms) == set(RANKS)


def test_the_circle_test_catches_a_circle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
