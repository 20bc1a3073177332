"""Progress reporting without printing: the library calls a callback, the CLI draws the bar."""
from __future__ import annotations

from typing import Callable, Optional

ProgressCallback = Callable[[str, int, int], None]
"""progress(step, done, total): ``done`` of ``total`` units of ``step`` are finished."""

CHUNK = 1 << 19  # points per kernel launch when reporting progress (launch cost ~0.1 ms)


def chunks(total: int, progress: Optional[ProgressCallback], step: str):
    """Yield (first, last) ranges over ``total`` items, reporting each finished range."""
    size = CHUNK if progress is not None else max(total, 1)
    first = 0
    while first < total:
        last = min(first + size, total)
        yield first, last
        if progress is not None:
            progress(step, last, total)
        first = last
