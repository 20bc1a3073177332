"""The next tile's window read while this one computes (tiles run here, one after another).

Reading a window (zarr's decoding, the points built from the heights) is mostly single-
threaded, while the kernels of the tile before use both cores only part of the time: a
background thread reads the window of the tile that comes next, and the task takes it from
here instead of reading it again. The thread runs no Taichi kernel. At most one window
waits beside the one in use, so the memory a tile's window takes is held twice at most.
"""
from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from typing import Optional

_pending: dict[tuple, Future] = {}
_pool: Optional[ThreadPoolExecutor] = None


def _key(cloud, tile, halo: float) -> tuple:
    return (str(cloud.path), tile.uy0, tile.uy1, tile.ux0, tile.ux1, float(halo))


def read_ahead(cloud, tile, halo: float) -> None:
    """Start reading ``tile``'s window with a halo of ``halo`` mm in the background."""
    global _pool
    key = _key(cloud, tile, halo)
    if key in _pending:
        return
    # the one read before this is the window the task now starting takes; any older one
    # was never taken (a tile the spiral misses reads none)
    for old in list(_pending)[:-1]:
        _pending.pop(old).cancel()
    _pool = _pool or ThreadPoolExecutor(max_workers=1, thread_name_prefix="tpkern-read")
    _pending[key] = _pool.submit(cloud.window, tile, halo)


def window(cloud, tile, halo: float):
    """``cloud.window(tile, halo)``, taken from the read ahead where one was started."""
    future = _pending.pop(_key(cloud, tile, halo), None)
    return future.result() if future is not None else cloud.window(tile, halo)


def forget() -> None:
    """Drop the windows read ahead and not taken (a run that ends or fails)."""
    for future in _pending.values():
        future.cancel()
    _pending.clear()
