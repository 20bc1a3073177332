"""Tiles of a chunked cloud: blocks of its units (chunks or bins), as even as the grid allows.

A tile owns the points of its units and the spiral points whose XY falls in them (the border
tiles reach out to infinity). Pass 1 and pass 2 of a tiled run may plan different tiles (the
second pass's halo is larger).
"""
from __future__ import annotations

import numpy as np

from ..io.chunked import Tile


def _splits(units: int, per_side: int) -> np.ndarray:
    """Unit boundaries of ceil(units / per_side) tiles as even as can be."""
    count = -(-units // max(int(per_side), 1))
    return np.array([(i * units) // count for i in range(count + 1)])


def plan_tiles(units: tuple[int, int], per_side: int) -> list[Tile]:
    """Tiles of at most ``per_side`` x ``per_side`` units over a unit grid, row-major, as even
    in size as the grid allows."""
    ys, xs = _splits(units[0], per_side), _splits(units[1], per_side)
    tiles: list[Tile] = []
    for uy0, uy1 in zip(ys[:-1], ys[1:]):
        for ux0, ux1 in zip(xs[:-1], xs[1:]):
            tiles.append(Tile(len(tiles), int(uy0), int(uy1), int(ux0), int(ux1)))
    return tiles


def tile_index(uy: np.ndarray, ux: np.ndarray, units: tuple[int, int],
               per_side: int) -> np.ndarray:
    """The tile number of units (uy, ux) in :func:`plan_tiles`' numbering."""
    ys, xs = _splits(units[0], per_side), _splits(units[1], per_side)
    ty = np.searchsorted(ys, uy, side="right") - 1
    tx = np.searchsorted(xs, ux, side="right") - 1
    return ty * (len(xs) - 1) + tx


# -- writing stores ----------------------------------------------------------------------------
