"""The tpkern command line: thin commands over the library."""
from __future__ import annotations

from typing import Annotated

import typer

import tpkern

from .correct import correct, error, simulate
from .demo import demo
from .fts import fts_table
from .ingest import ingest, plugins
from .loop import loop_app
from .nc import export
from .plugin import machine_app, plugin_app
from .surface import surface
from .toolpath import toolpath
from .toolset import toolset
from .validate import validate

app = typer.Typer(
    name="tpkern",
    help="Diamond-turning tool paths straight from point clouds: normals by plane fitting, "
         "the tool-center cloud, a steady-X spiral and its heights, in Taichi kernels. "
         "Lengths in mm, angles in degrees. Start with `tpkern demo`.",
    context_settings={"help_option_names": ["-h", "--help"]},
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"tpkern {tpkern.__version__}")
        raise typer.Exit()


@app.callback()
def main_options(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """tpkern: point cloud -> normals -> tool-center cloud -> steady-X tool path."""


app.command()(toolpath)
app.command()(surface)
app.command()(demo)
app.command()(validate)
app.command()(ingest)
app.command()(export)
app.command()(plugins)
app.command()(correct)
app.command()(error)
app.command()(simulate)
app.command()(toolset)
app.command("fts-table")(fts_table)
app.add_typer(loop_app, name="loop")
app.add_typer(plugin_app, name="plugin")
app.add_typer(machine_app, name="machine")


def _plugin_commands() -> None:
    import warnings

    # tpkern's own deprecations (a plugin's old imports) reach the shop: Python would show
    # them only in __main__
    warnings.filterwarnings("default", category=DeprecationWarning, message=r"tpkern\.")

    from tpkern.plugin.registry import get_registry

    get_registry().pm.hook.register_commands(app=app)


_plugin_commands()


def main() -> None:
    from tpkern.runtime import keep_freed_memory

    keep_freed_memory()  # this process is ours: large arrays reuse freed pages
    app()
