"""Progress reporting without printing: the library calls a callback, the CLI draws the bar."""
from __future__ import annotations

import contextlib
import time
from typing import Callable, Iterator, Optional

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


class StepTimer:
    """Seconds per step of a run: ``with timer("normals"): ...`` adds to ``timer.seconds``.

    With ``progress``, each step is also reported as begun (0 of 1) and done (1 of 1), so a
    step that counts no parts of its own (a kernel over every point at once) still shows."""

    def __init__(self, progress: Optional[ProgressCallback] = None):
        self.started = time.perf_counter()
        self.seconds: dict[str, float] = {}
        self.progress = progress

    @contextlib.contextmanager
    def __call__(self, step: str) -> Iterator[None]:
        t = time.perf_counter()
        try:
            with one_step(self.progress, step):
                yield
        finally:
            self.seconds[step] = self.seconds.get(step, 0.0) + time.perf_counter() - t

    def total(self) -> float:
        return time.perf_counter() - self.started


@contextlib.contextmanager
def one_step(progress: Optional[ProgressCallback], step: str) -> Iterator[None]:
    """A step with no parts to count (a run's page): shown at 0 % while it runs, then done,
    so that a bar's elapsed time tells the user what is being waited for."""
    if progress is not None:
        progress(step, 0, 1)
    yield
    if progress is not None:
        progress(step, 1, 1)
