"""Every hook a tpkern plugin can implement.

A plugin is a module (or object) with functions marked ``@tpkern.hookimpl`` named as below.
Hooks are always called with keyword arguments. Built-in plugins are written exactly like
third-party ones; third-party packages register under the entry-point group ``tpkern``.
"""
from __future__ import annotations

import pluggy

hookspec = pluggy.HookspecMarker("tpkern")
hookimpl = pluggy.HookimplMarker("tpkern")


# --- inputs -------------------------------------------------------------------------------

@hookspec
def register_grid_sources() -> list[type]:
    """Return GridSource subclasses this plugin adds (see
    :class:`tpkern.plugin.sources.GridSource`).

    Called once when the registry loads. Return an empty list (or nothing) to add none.
    """
    return []


# --- outputs ------------------------------------------------------------------------------

@hookspec
def register_nc_dialects() -> list[type]:
    """Return NCDialect subclasses this plugin adds (see
    :class:`tpkern.plugin.dialects.NCDialect`).

    Called once when the registry loads. Return an empty list (or nothing) to add none.
    """
    return []


# --- command line -------------------------------------------------------------------------

@hookspec
def register_commands(app) -> None:
    """Add commands to the ``tpkern`` command line.

    ``app`` is the root ``typer.Typer``; call ``app.command()(function)`` or
    ``app.add_typer(...)``. Called once when the command line starts. Returns nothing.
    """
