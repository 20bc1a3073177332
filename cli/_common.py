"""What every command shares: error handling, progress bars, the backend, sizes."""
from __future__ import annotations

import contextlib
import re
import sys
from typing import Iterator, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TaskID, TextColumn, TimeElapsedColumn

from tpkern.errors import ToolpathParameterError, TpkernError

from .options import Arch, arch_value

err_console = Console(stderr=True)


@contextlib.contextmanager
def handle_errors() -> Iterator[None]:
    """Turn tpkern's errors into one line and exit code 1 (anything else is a bug: its
    traceback stays); tpkern's warnings into a line each."""
    import warnings

    from tpkern.errors import TpkernWarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, TpkernWarning):
            err_console.print(f"[bold yellow]warning:[/] {escape(str(message))}",
                              highlight=False, soft_wrap=True)
        else:
            shown(message, category, filename, lineno, file, line)

    shown, warnings.showwarning = warnings.showwarning, show
    try:
        yield
    except MemoryError as exc:  # numpy's names the size it could not allocate
        detail = str(exc) or "an allocation failed"
        err_console.print(f"[bold red]error:[/] out of memory: {escape(detail)}; use fewer "
                          "points, or a chunked store (tpkern ingest --chunked) processed in "
                          "tiles (tpkern toolpath --tiled)", highlight=False, soft_wrap=True)
        raise typer.Exit(code=1) from None
    except TpkernError as exc:
        message = str(exc) or exc.__class__.__name__
        # the message verbatim: brackets in it ("tpkern[cad]") are text, not console markup
        err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False,
                          soft_wrap=True)
        raise typer.Exit(code=1) from None
    finally:
        warnings.showwarning = shown


@contextlib.contextmanager
def progress_bar(quiet: bool = False):
    """A progress callback for the library, drawn on stderr (nothing when quiet or not a TTY)."""
    if quiet or not sys.stderr.isatty():
        yield None
        return
    bars = Progress(TextColumn("{task.description:>14}"), BarColumn(), TextColumn(
        "{task.percentage:>3.0f}%"), TimeElapsedColumn(), console=err_console, transient=True)
    tasks: dict[str, TaskID] = {}

    def update(step: str, done: int, total: int) -> None:
        if step not in tasks:
            tasks[step] = bars.add_task(step, total=total)
        bars.update(tasks[step], completed=done, total=total)  # a step begun as 0 of 1

    with bars:
        yield update


def start_backend(arch: Optional[Arch]) -> str:
    """Start the kernels' backend: --arch, else TPKERN_ARCH, else cpu; returns it."""
    from tpkern import runtime

    return runtime.init(arch_value(arch))


SIZE_UNITS = {"": 1, "k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12}
BINARY_UNITS = {"": 1, "k": 2 ** 10, "m": 2 ** 20, "g": 2 ** 30, "t": 2 ** 40}


def parse_bytes(text: str) -> float:
    """'2GB', '800MB', '1.5G', '3e9' -> bytes (decimal units; 'GiB' binary)."""
    match = re.fullmatch(r"\s*([0-9.eE+]+)\s*([kKmMgGtT]?)(i?[bB])?\s*", text)
    try:
        value = float(match.group(1)) if match else float("nan")
    except ValueError:
        value = float("nan")
    if not value > 0:
        raise ToolpathParameterError(f"--memory-limit {text!r}: expected a size such as 2GB "
                                     "or 800MB")
    assert match is not None  # a value > 0 came from it
    binary = match.group(3) and match.group(3).lower().startswith("i")
    return value * (BINARY_UNITS if binary else SIZE_UNITS)[match.group(2).lower()]
