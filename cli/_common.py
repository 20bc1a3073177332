"""What every command shares: error handling, progress bars, option types."""
from __future__ import annotations

import contextlib
import sys
from typing import Annotated, Iterator, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from tpkern.errors import TpkernError

err_console = Console(stderr=True)

CenterOpt = Annotated[Optional[str], typer.Option(
    "--center", help="Put the part's axis at x = y = 0: auto (the centre of the smallest "
    "circle enclosing the valid points) or X,Y in mm. Vendor maps start at a corner.",
    show_default=False)]
ApertureOpt = Annotated[Optional[float], typer.Option(
    "--aperture", help="Clear aperture radius, mm (after --center): points beyond it become "
    "NaN.", show_default=False)]
FlipZOpt = Annotated[bool, typer.Option(
    "--flip-z", help="z -> -z: a departure map against heights.")]
UnitsOpt = Annotated[Optional[str], typer.Option(
    "--units", help="The file's length unit where it states none: mm, um, nm, m or in.",
    show_default=False)]


def placed(cloud, center, aperture, flip_z, units, quiet: bool = False):
    """The cloud placed on the spindle axis (tpkern.placement), the summary line printed."""
    from tpkern.placement import describe, parse_center, place

    cloud = place(cloud, parse_center(center), aperture, flip_z, units)
    line = describe(cloud)
    if line and not quiet:
        err_console.print(line, highlight=False)
    return cloud


@contextlib.contextmanager
def handle_errors() -> Iterator[None]:
    """Turn tpkern's errors (and unreadable files) into one line and exit code 1."""
    try:
        yield
    except MemoryError as exc:  # numpy's names the size it could not allocate
        detail = str(exc) or "an allocation failed"
        err_console.print(f"[bold red]error:[/] out of memory: {escape(detail)}; use fewer "
                          "points, or a chunked store (tpkern ingest --chunked) processed in "
                          "tiles (tpkern toolpath --tiled)", highlight=False, soft_wrap=True)
        raise typer.Exit(code=1) from None
    except (TpkernError, OSError, ValueError) as exc:
        message = str(exc) or exc.__class__.__name__
        # the message verbatim: brackets in it ("tpkern[cad]") are text, not console markup
        err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False,
                          soft_wrap=True)
        raise typer.Exit(code=1) from None


@contextlib.contextmanager
def progress_bar(quiet: bool = False):
    """A progress callback for the library, drawn on stderr (nothing when quiet or not a TTY)."""
    if quiet or not sys.stderr.isatty():
        yield None
        return
    bars = Progress(TextColumn("{task.description:>14}"), BarColumn(), TextColumn(
        "{task.percentage:>3.0f}%"), TimeElapsedColumn(), console=err_console, transient=True)
    tasks: dict[str, int] = {}

    def update(step: str, done: int, total: int) -> None:
        if step not in tasks:
            tasks[step] = bars.add_task(step, total=total)
        bars.update(tasks[step], completed=done)

    with bars:
        yield update


def load_cloud(path, source: str | None = None, **options):
    """Read a cloud: tpkern's own formats directly, anything else through a grid source."""
    import inspect
    from pathlib import Path

    from tpkern.io import CLOUD_SUFFIXES, read_cloud
    from tpkern.registry import get_registry

    path = Path(path)
    given = {k: v for k, v in options.items() if v is not None}
    if not path.exists() and not source:
        return read_cloud(path)  # its error names the file
    registry = get_registry()
    if source:
        reader = registry.source(source)
    else:
        # a source that recognises the file (magic bytes, a header) wins over the plain readers
        reader = next((e.cls() for e in registry.sources.values()
                       if e.cls().guess_can_open(path)), None)
        if reader is None:
            if path.suffix.lower() in CLOUD_SUFFIXES and not given:
                return read_cloud(path)
            reader = registry.guess_source(path)
    accepted = inspect.signature(reader.open).parameters
    unknown = [k for k in given if k not in accepted]
    if unknown:
        raise ValueError(f"grid source {reader.name!r} takes no option(s) "
                         f"{', '.join('--' + k.replace('_', '-') for k in unknown)}")
    return reader.open(path, **given)


def nc_options_from(decimals: int, x_sign: int, c_sign: int, z_reference: str,
                    z_offset: float, spindle_rpm: float, source: str,
                    precompensate: str = "exact"):
    from tpkern.dialects import NCOptions

    return NCOptions(decimals=decimals, x_sign=x_sign, c_sign=c_sign, z_reference=z_reference,
                     z_offset=z_offset, spindle_rpm=spindle_rpm, source=source,
                     precompensate=precompensate)


def save_cloud(cloud, out) -> None:
    """Write a cloud: tpkern's own formats directly, else through a source that writes it."""
    from pathlib import Path

    from tpkern.io import CLOUD_SUFFIXES, write_cloud
    from tpkern.registry import get_registry

    out = Path(out)
    if out.suffix.lower() in CLOUD_SUFFIXES:
        write_cloud(cloud, out)
        return
    for entry in get_registry().sources.values():
        if entry.cls.can_write and out.suffix.lower() in entry.cls.suffixes:
            entry.cls().write(cloud, out)
            return
    raise ValueError(f"{out}: unknown suffix {out.suffix!r} for a cloud; use one of "
                     f"{', '.join(CLOUD_SUFFIXES)} or a format a grid source writes")
