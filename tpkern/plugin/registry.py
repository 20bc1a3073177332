"""The plugin registry: one pluggy PluginManager, built-ins first, then entry points.

``TPKERN_LOAD_PLUGINS`` (comma separated) restricts loading to the named plugins: built-in
module names such as ``tpkern_plugins.dialects.gcode``, or entry-point names; set but empty,
it loads none. ``TPKERN_TRACE_PLUGINS=1`` prints every registration hook call to stderr.
A plugin that fails to import, or registers a name already taken, warns (RuntimeWarning) and
is skipped; the rest keeps working.
"""
from __future__ import annotations

import difflib
import importlib
import os
import sys
import warnings
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Optional

import pluggy

from ..errors import TpkernError
from . import hookspecs
from .dialects import NCDialect
from .sources import GridSource

ENTRY_POINT_GROUP = "tpkern"
ENV_LOAD = "TPKERN_LOAD_PLUGINS"
ENV_TRACE = "TPKERN_TRACE_PLUGINS"

BUILTIN_PLUGINS = (
    "tpkern_plugins.sources.interferometer",
    "tpkern_plugins.sources.spiral_probe",
    "tpkern_plugins.sources.cad_export",
    "tpkern_plugins.dialects.power_pmac",
    "tpkern_plugins.dialects.gcode",
)


class UnknownPluginError(TpkernError, KeyError):
    """No installed source or dialect has that name, or nothing can open a file."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class UnknownHookError(TpkernError):
    """A plugin implements a hook tpkern does not have (a misspelt name)."""


# import paths of tpkern 0.1.0 that moved, and where their names are now
MOVED = {"tpkern.dialects": "tpkern.plugin", "tpkern.sources": "tpkern.plugin",
         "tpkern.nc": "tpkern.plugin (program_for) or tpkern.io.nc",
         "tpkern.hookspecs": "tpkern.plugin", "tpkern.registry": "tpkern.plugin.registry"}


def mend(exc: Exception) -> str:
    """What to change, where tpkern knows it: a moved or missing import names the public
    one; an unknown hook is named by its error."""
    if isinstance(exc, ImportError) and exc.name:
        if exc.name in MOVED:
            return f" (mend: import from {MOVED[exc.name]})"
        missing = str(exc).split("'")[1] if str(exc).startswith("cannot import name") else ""
        from . import __all__ as public

        if missing in public:
            return f" (mend: from tpkern.plugin import {missing})"
        if exc.name.startswith("tpkern.") and exc.name not in sys.modules:
            return (" (mend: tpkern.plugin exports what plugins use: "
                    "python -c 'import tpkern.plugin; print(tpkern.plugin.__all__)')")
    return ""


@dataclass(frozen=True)
class Registered:
    """A registered class and where it came from."""

    cls: Any  # a GridSource or NCDialect subclass
    plugin: str
    package: str
    version: str


class Registry:
    """Grid sources and NC dialects of every loaded plugin, by name."""

    def __init__(self, load_entry_points: bool = True, only: Optional[set[str]] = None):
        self.pm = pluggy.PluginManager("tpkern")
        self.pm.add_hookspecs(hookspecs)
        self.trace = os.environ.get(ENV_TRACE, "") not in ("", "0")
        if only is None and ENV_LOAD in os.environ:
            only = {n.strip() for n in os.environ[ENV_LOAD].split(",") if n.strip()}
        self._origin: dict[str, tuple[str, str]] = {}
        self.failures: dict[str, str] = {}  # plugin name -> what failed and the mend
        self.deprecations: dict[str, list[str]] = {}  # plugin name -> deprecated imports
        for module in BUILTIN_PLUGINS:
            if only is None or module in only:
                self._load(module, lambda m=module: importlib.import_module(m), "tpkern", None)
        if load_entry_points:
            for ep in entry_points(group=ENTRY_POINT_GROUP):
                if only is None or ep.name in only:
                    dist = getattr(ep, "dist", None)
                    self._load(ep.name, ep.load, dist.name if dist else "?",
                               dist.version if dist else "?")
        self.sources = self._collect("register_grid_sources", GridSource, "grid source")
        self.dialects = self._collect("register_nc_dialects", NCDialect, "NC dialect")

    def _load(self, name, loader, package, version) -> None:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                plugin = loader()
            self._check_hooks(plugin)
            self.pm.register(plugin, name=name)
        except Exception as exc:  # a broken plugin must not break tpkern
            self.failures[name] = f"{exc.__class__.__name__}: {exc}{mend(exc)}"
            warnings.warn(f"tpkern plugin {name!r} failed to load and is skipped: "
                          f"{self.failures[name]}", RuntimeWarning, stacklevel=3)
            return
        finally:
            for w in caught:  # said again where the caller's filters decide
                if issubclass(w.category, DeprecationWarning) and "tpkern" in str(w.message):
                    self.deprecations.setdefault(name, []).append(str(w.message))
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        if version is None:
            from .. import __version__ as version
        self._origin[name] = (package, version)

    def _check_hooks(self, plugin) -> None:
        """A function marked @hookimpl under a name tpkern has no hook for is an error
        naming the hooks (pluggy would leave it silently uncalled)."""
        known = {n for n in dir(hookspecs) if n.startswith("register_")}
        for attr in dir(plugin):
            if attr.startswith("_") or attr in known:
                continue
            if self.pm.parse_hookimpl_opts(plugin, attr) is not None:
                close = difflib.get_close_matches(attr, sorted(known), n=1)
                hint = f"; did you mean {close[0]}?" if close else ""
                raise UnknownHookError(
                    f"{attr} is marked @hookimpl but tpkern has no hook of that name (the "
                    f"hookspecs in tpkern.plugin.hookspecs: {', '.join(sorted(known))}){hint}")

    def _collect(self, hook: str, base: type, what: str) -> dict[str, Registered]:
        found: dict[str, Registered] = {}
        for impl in getattr(self.pm.hook, hook).get_hookimpls():  # in load order
            try:
                classes = list(impl.function() or [])
            except Exception as exc:
                warnings.warn(f"tpkern plugin {impl.plugin_name!r}: {hook} raised "
                              f"{exc.__class__.__name__}: {exc}; skipped", RuntimeWarning,
                              stacklevel=2)
                continue
            if self.trace:
                sys.stderr.write(f"tpkern plugins: {impl.plugin_name}.{hook}() -> "
                                 f"{[getattr(c, 'name', c) for c in classes]}\n")
            for cls in classes:
                name = getattr(cls, "name", None)
                if not (isinstance(cls, type) and issubclass(cls, base) and name):
                    warnings.warn(f"tpkern plugin {impl.plugin_name!r} registered {cls!r}, "
                                  f"not a named {base.__name__}; skipped", RuntimeWarning,
                                  stacklevel=2)
                elif name in found:
                    warnings.warn(f"tpkern plugin {impl.plugin_name!r}: {what} {name!r} is "
                                  f"already registered by {found[name].plugin!r}; skipped",
                                  RuntimeWarning, stacklevel=2)
                else:
                    package, version = self._origin.get(impl.plugin_name, ("?", "?"))
                    found[name] = Registered(cls, impl.plugin_name, package, version)
        return found

    # -- look-ups -----------------------------------------------------------------------------

    def source(self, name: str) -> GridSource:
        if name not in self.sources:
            raise UnknownPluginError(f"no grid source named {name!r}; installed: "
                                     f"{', '.join(sorted(self.sources)) or 'none'}"
                                     f"{self._failed_note(name)}")
        return self.sources[name].cls()

    def dialect(self, name: str) -> NCDialect:
        if name not in self.dialects:
            raise UnknownPluginError(f"no NC dialect named {name!r}; installed: "
                                     f"{', '.join(sorted(self.dialects)) or 'none'}"
                                     f"{self._failed_note(name)}")
        return self.dialects[name].cls()

    def _failed_note(self, name: str) -> str:
        """Why a name may be missing: a plugin that failed to load (its own, by name)."""
        if name in self.failures:
            return f". Plugin {name!r} failed to load: {self.failures[name]}"
        if self.failures:
            return (f". {len(self.failures)} plugin(s) failed to load "
                    f"({', '.join(sorted(self.failures))}): `tpkern plugins` says why")
        return ""

    def select_source(self, path: Path, source: Optional[str] = None,
                      own_suffixes: tuple = ()) -> Optional[GridSource]:
        """The one rule that picks a file's reader, for every command: the named ``source``;
        else an installed source that recognises the file (magic bytes, a header) wins;
        else None where tpkern reads the suffix itself (``own_suffixes``); else an error
        that lists the installed sources."""
        if source:
            return self.source(source)
        for entry in self.sources.values():
            candidate = entry.cls()
            if candidate.guess_can_open(Path(path)):
                return candidate
        if Path(path).suffix.lower() in own_suffixes:
            return None
        return self.guess_source(path)

    def guess_source(self, path: Path) -> GridSource:
        """The first source whose ``guess_can_open`` accepts ``path``."""
        for entry in self.sources.values():
            source = entry.cls()
            if source.guess_can_open(Path(path)):
                return source
        listing = "; ".join(f"{n} ({', '.join(e.cls.suffixes) or 'no suffix'})"
                            for n, e in sorted(self.sources.items()))
        raise UnknownPluginError(f"{path}: no installed grid source can open this file. "
                                 f"Installed sources: {listing or 'none'}; name the one to read "
                                 "it with: --source NAME (Python: source=NAME).")


_registry: Optional[Registry] = None


def get_registry() -> Registry:
    """The process-wide registry, loaded on first use."""
    global _registry
    if _registry is None:
        _registry = Registry()
    return _registry


def reset_registry() -> None:
    """Forget the loaded registry (tests, and after installing a plugin)."""
    global _registry
    _registry = None
