"""What every command shares: error handling, progress bars, option types."""
from __future__ import annotations

import contextlib
import sys
from typing import Iterator

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from tpkern.errors import TpkernError

err_console = Console(stderr=True)


@contextlib.contextmanager
def handle_errors() -> Iterator[None]:
    """Turn tpkern's errors (and unreadable files) into one line and exit code 1."""
    try:
        yield
    except (TpkernError, OSError, ValueError) as exc:
        message = str(exc) or exc.__class__.__name__
        err_console.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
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
