"""The public surface for plugin authors: everything a grid source or an NC dialect needs.

    from tpkern.plugin import GridSource, NCDialect, hookimpl, machine_axes

What this module exports (``__all__``) and what ``tpkern`` exports are the promise: they change
by deprecation and a changelog entry, and ``tests/test_api.py`` holds them to the recorded
surface (``tests/data/api/``). Everything else in tpkern is internal and may move. Under it:
the hooks (:mod:`.hookspecs`), the grid-source contract (:mod:`.sources`), the NC-dialect
contract (:mod:`.dialects`) and the registry that loads the built-ins and the entry points
(:mod:`.registry`).
"""
from __future__ import annotations

from typing import Any

from ..errors import (
    BeyondCloudError,
    CloudFormatError,
    CloudGeometryError,
    ToolpathParameterError,
    TpkernError,
)
from ..types import Cloud, GridInfo, PathSummary, Spiral, Tool, ToolPath
from .dialects import (
    Z_REFERENCES,
    NCDialect,
    NCOptions,
    machine_axes,
    machine_profile_axes,
    machine_program,
    program_feeds,
)
from .hookspecs import hookimpl, hookspec
from .sources import GridSource

# imported on first use: program_for sits in tpkern.io, which imports this package's
# contracts; the conformance suites import pytest, which a plugin's users need not have
_LAZY = {
    "program_for": ("tpkern.io.nc", "program_for"),
    "program_for_blocks": ("tpkern.io.nc", "program_for_blocks"),
    "header_facts": ("tpkern.io.nc", "header_facts"),
    "motion_facts": ("tpkern.io.nc", "motion_facts"),
    "NCDialectTests": ("tpkern.testing.conformance", "NCDialectTests"),
    "GridSourceTests": ("tpkern.testing.conformance", "GridSourceTests"),
}

__all__ = [
    # the hooks
    "hookimpl", "hookspec",
    # the contracts
    "GridSource", "NCDialect", "NCOptions", "Z_REFERENCES",
    # what a dialect calls to write a program
    "header_facts", "machine_axes", "machine_profile_axes", "machine_program", "motion_facts",
    "program_feeds", "program_for", "program_for_blocks",
    # the data it reads and writes
    "Cloud", "GridInfo", "PathSummary", "Spiral", "Tool", "ToolPath",
    # the errors to raise (each a TpkernError: the CLI turns them into one line)
    "BeyondCloudError", "CloudFormatError", "CloudGeometryError", "ToolpathParameterError",
    "TpkernError",
    # the conformance suites (need pytest)
    "GridSourceTests", "NCDialectTests",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        module, attribute = _LAZY[name]
        return getattr(importlib.import_module(module), attribute)
    raise AttributeError(f"module 'tpkern.plugin' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
