"""Decoded height-map chunks kept from one tile's window to the next during a tiled run.

A window is its tile with a halo, and the halo reaches into the neighbouring chunks, which
zarr decodes whole: with tiles of 2 x 2 chunks an inner window decodes 16 chunks for the 4 it
owns, and the tile beside it decodes 8 of them again. The 1E8-point map's zstd decoding was
the largest single cost outside the kernels (15 % of the run's CPU time). Within
:func:`keeping_chunks` a window takes the chunks it shares with the window read before it
from here: the tiles run row by row, so the last window's chunks are the ones the next one
shares. The cache lives only as long as the run (a store rewritten at the same path between
runs is never served stale) and holds at most ``capacity`` bytes, least recently used
first out.
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from contextlib import contextmanager
from typing import Iterator, Optional

import numpy as np


class ChunkCache:
    """Whole decoded chunks of height maps, by (store, chunk row, chunk column)."""

    def __init__(self, capacity: int):
        self.capacity = int(capacity)
        self._chunks: OrderedDict[tuple, np.ndarray] = OrderedDict()
        self._held = 0
        self._lock = threading.Lock()
        self.decoded = 0  # chunks read from the store (the rest came from here)

    def block(self, cloud, r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
        """Heights of rows r0:r1, columns c0:c1 of ``cloud`` (a HeightMapCloud), float64."""
        (cy, cx), (ny, nx) = cloud.chunk, cloud.shape
        rows, columns = range(r0 // cy, (r1 - 1) // cy + 1), range(c0 // cx, (c1 - 1) // cx + 1)
        store = str(cloud.path)
        with self._lock:
            found = {(by, bx): self._chunks[(store, by, bx)] for by in rows for bx in columns
                     if (store, by, bx) in self._chunks}
            for by, bx in found:
                self._chunks.move_to_end((store, by, bx))
        missing = [(by, bx) for by in rows for bx in columns if (by, bx) not in found]
        if missing:  # their bounding box in one read: zarr decodes its chunks side by side
            y0, y1 = min(b[0] for b in missing), max(b[0] for b in missing) + 1
            x0, x1 = min(b[1] for b in missing), max(b[1] for b in missing) + 1
            read = np.asarray(cloud.height[y0 * cy:min(y1 * cy, ny), x0 * cx:min(x1 * cx, nx)],
                              dtype=np.float64)
            for by, bx in missing:
                found[(by, bx)] = np.ascontiguousarray(
                    read[(by - y0) * cy:(by - y0 + 1) * cy, (bx - x0) * cx:(bx - x0 + 1) * cx])
            self._keep(store, missing, found)
        out = np.empty((r1 - r0, c1 - c0))
        for (by, bx), chunk in found.items():
            ya, yb = max(r0, by * cy), min(r1, (by + 1) * cy)
            xa, xb = max(c0, bx * cx), min(c1, (bx + 1) * cx)
            out[ya - r0:yb - r0, xa - c0:xb - c0] = chunk[ya - by * cy:yb - by * cy,
                                                          xa - bx * cx:xb - bx * cx]
        return out

    def _keep(self, store: str, missing, found) -> None:
        with self._lock:
            self.decoded += len(missing)
            for key in missing:
                chunk = found[key]
                if (store, *key) not in self._chunks:
                    self._chunks[(store, *key)] = chunk
                    self._held += chunk.nbytes
            while self._held > self.capacity and self._chunks:
                _, old = self._chunks.popitem(last=False)
                self._held -= old.nbytes


_active: Optional[ChunkCache] = None


@contextmanager
def keeping_chunks(capacity: int) -> Iterator[ChunkCache]:
    """Windows read inside share decoded chunks through one cache of ``capacity`` bytes."""
    global _active
    outer, _active = _active, ChunkCache(capacity)
    try:
        yield _active
    finally:
        _active = outer


def height_block(cloud, r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
    """Heights of rows r0:r1, columns c0:c1, through the run's chunk cache where one is kept."""
    cache = _active
    if cache is None:
        return np.asarray(cloud.height[r0:r1, c0:c1], dtype=np.float64)
    return cache.block(cloud, r0, r1, c0, c1)
