"""Where tiles run: in this process, on Dask's local schedulers, or on a Dask cluster.

The tile tasks are plain functions of picklable arguments; results come back to the caller,
which records them in the work store one by one, so a run stopped at any moment keeps every
tile it had finished. Dask is optional: only ``processes`` and a cluster address import it.
"""
from __future__ import annotations

import os
import threading
from typing import Any, Callable, Iterable, Optional

from ..errors import ToolpathParameterError

KERNEL_LOCK = threading.Lock()  # Taichi kernels launch from one thread at a time


class Scheduler:
    """Runs tile tasks.

    Parameters
    ----------
    spec : None, "inline", "processes", an address, or a distributed.Client
        None / "inline": here, one tile after the other (the default; needs no Dask).
        "processes": Dask's local process scheduler, in waves of twice the cores ("threads"
        is refused: Taichi kernels compile on the main thread only).
        "tcp://host:8786" (any Dask scheduler address) or a ``distributed.Client``: the
        cluster's workers, which must see the cloud and the output folder at the same paths.
    """

    def __init__(self, spec=None):
        self.spec = spec
        self.client = None
        self._owns_client = False
        if spec in (None, "inline"):
            self.name, self.workers = "inline", 1
        elif spec == "threads":
            # Taichi builds a kernel's code on the thread that first launches it and asserts
            # that it is the main one: any Dask worker thread stops the run with that assert
            raise ToolpathParameterError(
                "scheduler 'threads': Taichi compiles its kernels on the main thread only, so "
                "tiles cannot run on Dask's threads; use the scheduler 'processes' (the same "
                "result, bit for bit) or a Dask scheduler address")
        elif spec == "processes":
            _import_dask(spec)
            self.name, self.workers = spec, max(os.cpu_count() or 1, 1)
        else:
            try:
                from distributed import Client
            except ImportError:
                raise ToolpathParameterError(
                    f"scheduler {spec!r}: a Dask cluster needs the distributed package: "
                    "pip install 'tpkern[dask]'") from None
            if isinstance(spec, Client):
                self.client = spec
            else:
                try:
                    self.client = Client(spec, set_as_default=False, timeout="20s")
                except (OSError, TimeoutError) as exc:
                    raise ToolpathParameterError(
                        f"scheduler {spec!r}: no Dask scheduler answers there ({exc})") from None
                self._owns_client = True
            info = self.client.scheduler_info()
            self.name = f"dask cluster {info.get('address', '')}".strip()
            self.workers = max(sum(w.get("nthreads", 1) for w in info["workers"].values()), 1)

    def run(self, function: Callable[[Any], Any], items: Iterable[Any],
            on_result: Callable[[Any, Any], None],
            ahead: Optional[Callable[[Any], None]] = None) -> None:
        """Call ``function(item)`` for every item, and ``on_result(item, result)`` here as
        each one ends (inline, ``ahead(next item)`` first: its reading may start)."""
        items = list(items)
        if not items:
            return
        if self.name == "inline":
            for k, item in enumerate(items):
                if ahead is not None and k + 1 < len(items):
                    ahead(items[k + 1])
                on_result(item, function(item))
        elif self.client is None:
            import dask

            wave = 2 * self.workers
            for first in range(0, len(items), wave):
                batch = items[first:first + wave]
                results = dask.compute(*[dask.delayed(function, pure=False)(item)
                                         for item in batch], scheduler=self.name)
                for item, result in zip(batch, results):
                    on_result(item, result)
        else:
            from distributed import as_completed

            futures = {self.client.submit(function, item, pure=False): item for item in items}
            # as_completed takes the default client's loop unless it is given one, and ours is
            # not made the default (the library must not change the caller's Dask setup)
            for future in as_completed(list(futures), loop=self.client.loop):
                on_result(futures[future], future.result())

    def close(self) -> None:
        if self._owns_client and self.client is not None:
            self.client.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _import_dask(spec: str) -> None:
    try:
        import dask  # noqa: F401
    except ImportError:
        raise ToolpathParameterError(
            f"scheduler {spec!r} needs dask: pip install 'tpkern[dask]'") from None
