"""`tpkern plugin new` and `tpkern machine example`: the files a new user starts from."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._common import handle_errors
from .summary import say

plugin_app = typer.Typer(
    help="Write a new plugin package: `tpkern plugin new dialect NAME -o DIR` (or source).",
    no_args_is_help=True)
machine_app = typer.Typer(help="Machine profiles: `tpkern machine example -o lathe.toml`.",
                          no_args_is_help=True)


@plugin_app.command("new")
def new(
    kind: Annotated[str, typer.Argument(help="dialect (an NC controller) or source (a file "
                                             "format).")],
    name: Annotated[str, typer.Argument(help="What --dialect or --source will take, e.g. "
                                             "acme.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="The new package's folder.")],
) -> None:
    """Write a pip-installable plugin package: pyproject with the entry point, a module with
    a working minimal dialect or source, tpkern's conformance tests wired up, a README.

    Example: tpkern plugin new dialect acme -o acme && pip install ./acme && pytest acme
    """
    from tpkern.plugin.scaffold import write_plugin

    with handle_errors():
        files = write_plugin(kind, name, out)
    say(f"wrote {out}/ ({', '.join(str(f.relative_to(out)) for f in files)}): "
        f"`pip install {out}` and `tpkern plugins` lists {name!r}; `pytest {out}` runs the "
        "conformance suite")


@machine_app.command("example")
def example(
    out: Annotated[Path, typer.Option("--out", "-o", help="Where to write the profile, e.g. "
                                                          "lathe.toml.")],
) -> None:
    """Write the example machine profile (axes, spindle, feeds, controller) to edit for your
    lathe; `--machine lathe.toml` then times every program within it."""
    from importlib.resources import files

    from tpkern.errors import ToolpathParameterError
    from tpkern.io.atomic import atomic_path

    with handle_errors():
        if out.exists():
            raise ToolpathParameterError(f"{out}: exists; give a new name (nothing written)")
        text = files("tpkern").joinpath("data/machine-example.toml").read_text()
        with atomic_path(out) as tmp:
            tmp.write_text(text)
    say(f"wrote {out}: the example profile; edit its limits to your machine's")
