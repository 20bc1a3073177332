"""Chunked cloud stores for clouds larger than memory, read tile by tile (tiles: pipeline.tiles).

Two layouts of the tpkern cloud store (group attribute ``tpkern.layout``) keep a cloud in
XY-local pieces, so that a tile and its halo can be read without the rest:

``"height-map"`` (kind grid): array ``height`` (ny, nx) float64, chunks (cy, cx); node (i, j)
    lies at x = x0 + j dx, y = y0 + i dy; NaN marks a node without a point (dropout, outside
    the aperture).
``"binned"`` (kind scattered): the points sorted into square XY bins of side S, bin (by, bx)
    covering [ox + bx S, ox + (bx + 1) S) x [oy + by S, ...). Array ``points`` (R, 3): bin b
    fills rows bin_start[b] ... bin_start[b] + bin_count[b], and NaN rows pad it to
    bin_start[b + 1], a multiple of ``BIN_ROWS`` (the chunk length), so every chunk belongs
    to one bin and tiles never write the same chunk. Arrays ``bin_start`` (nb + 1,) and
    ``bin_count`` (nb,) int64, bins in row-major order (by, bx).

Both record ``points_valid``, the number of finite points. ``tpkern.read_cloud`` reads either
whole, in the same point order (row-major nodes; bins in row-major order), so a tiled run and
an in-memory run see the same cloud.

A **tile** is a block of chunks (height map) or bins (binned). It owns the points of its
block and the spiral points whose XY falls in its block (the border tiles extend to
infinity). A :class:`Window` is the tile's points with a halo around them, and knows how far
each position lies from the window's *open* sides (those where the cloud goes on outside it):
an answer computed inside the window equals the whole cloud's answer exactly when everything
it depends on lies closer than that distance.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Optional

import numpy as np

from ..errors import CloudFormatError
from ..types import GridInfo
from .atomic import atomic_path
from .chunk_cache import height_block

FORMAT_VERSION = 1
HEIGHT_CHUNK = 1024   # default height-map chunk side, nodes (8 MiB of float64)
BIN_ROWS = 4096       # chunk rows of a binned store's points; bins are padded to a multiple
BIN_POINTS = 65536    # points per bin aimed at by ingest


@dataclass(frozen=True)
class Tile:
    """A block of units (chunks or bins): rows uy0:uy1, columns ux0:ux1 of the unit grid."""

    number: int
    uy0: int
    uy1: int
    ux0: int
    ux1: int


@dataclass
class Window:
    """A tile's points and its halo, in the cloud's point order.

    Attributes
    ----------
    points : ndarray (n, 3)
        The finite points of the window.
    owned : ndarray (n,) bool
        Points the tile owns (its block, no halo).
    open_lo, open_hi : ndarray (2,)
        The lines x = open_lo[0], y = open_lo[1] (and open_hi) beyond which the cloud goes on
        outside the window; -inf / +inf where the window reaches the cloud's edge.
    slots : object
        Where the window's rows live in the store (for writing per-point results back).
    """

    points: np.ndarray
    owned: np.ndarray
    open_lo: np.ndarray
    open_hi: np.ndarray
    slots: Any = None  # each layout's own tuple

    def inside_distance(self, xy: np.ndarray) -> np.ndarray:
        """Distance from each XY to the nearest open side (inf when none is open)."""
        xy = np.asarray(xy)
        room = np.full(xy.shape[0], np.inf)
        for axis in (0, 1):  # column by column, and only the open sides
            column = xy[:, axis]
            if np.isfinite(self.open_lo[axis]):
                np.minimum(room, column - self.open_lo[axis], out=room)
            if np.isfinite(self.open_hi[axis]):
                np.minimum(room, self.open_hi[axis] - column, out=room)
        return room


def _read_meta(path: Path):
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r")
    except Exception as exc:  # zarr raises several kinds for a folder that is not a store
        raise CloudFormatError(f"{path}: not a zarr store ({exc.__class__.__name__})") from None
    meta = dict(group.attrs).get("tpkern")
    if not isinstance(meta, dict) or meta.get("format") != "tpkern.cloud":
        raise CloudFormatError(f"{path}: not a tpkern cloud store (attribute 'tpkern.format')")
    return group, meta


def is_chunked(path) -> bool:
    """Whether ``path`` is a tpkern cloud store in a tiled layout."""
    path = Path(path)
    if path.suffix.lower() != ".zarr" or not path.is_dir():
        return False
    try:
        _, meta = _read_meta(path)
    except CloudFormatError:
        return False
    return meta.get("layout") in ("height-map", "binned")


def open_chunked(path) -> "ChunkedCloud":
    """Open a tiled cloud store for reading windows."""
    path = Path(path)
    group, meta = _read_meta(path)
    layout = meta.get("layout")
    if layout == "height-map":
        return HeightMapCloud(path, group, meta)
    if layout == "binned":
        return BinnedCloud(path, group, meta)
    raise CloudFormatError(f"{path}: attribute 'tpkern.layout' is {layout!r}; tiled processing "
                           "needs a 'height-map' or 'binned' store (tpkern ingest --chunked)")


def _field(meta: dict, path: Path, name: str, length: int) -> list:
    value = meta.get(name)
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise CloudFormatError(f"{path}: attribute 'tpkern.{name}' is {value!r}, expected "
                               f"{length} numbers")
    return list(value)


class ChunkedCloud(ABC):
    """A cloud store in a tiled layout: the one interface the tiled pipeline reads.

    Attributes every layout sets: ``path``, ``meta``, ``kind`` ("grid" or "scattered"),
    ``units`` (rows and columns of its units: chunks or bins), ``points_valid`` (finite
    points), ``typical_spacing`` (mm).
    """

    path: Path
    meta: dict
    kind: str
    units: tuple
    points_valid: int
    typical_spacing: float

    @property
    @abstractmethod
    def points_stored(self) -> int:
        """Points a whole read sees, dropouts included (a height map's NaN nodes)."""

    @abstractmethod
    def window_points(self, per_side: int, halo: float) -> float:
        """Points in the window of a tile of ``per_side`` units a side with ``halo`` mm."""

    @abstractmethod
    def unit_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit row and column of each XY, clamped (border units reach out)."""

    @abstractmethod
    def unit_bounds(self, tile: Tile) -> tuple[np.ndarray, np.ndarray]:
        """The XY box a tile owns (inf where it is a border tile)."""

    @abstractmethod
    def window(self, tile: Tile, halo: float) -> Window:
        """The tile's points with ``halo`` mm around them, in the store's point order."""

    @abstractmethod
    def create_point_array(self, work, name: str, columns: int, dtype: str = "float64",
                           fill=np.nan) -> None:
        """A work-store array of ``columns`` values per point of the store ("center": the
        tool centers; the envelope's flags and residuals)."""

    @abstractmethod
    def write_points(self, work, name: str, tile: Tile, window: Window,
                     values: np.ndarray) -> None:
        """Store the values (n_owned, columns) of the tile's own points (whole chunks only:
        no other tile writes them)."""

    @abstractmethod
    def read_points(self, work, name: str, window: Window) -> np.ndarray:
        """The values (n, columns) of a window's points."""

    def finite_values(self, work, name: str):
        """A float array's finite values, chunk row by chunk row (no point leaves one
        non-finite but where the store holds no point: its fill, NaN)."""
        array = work[name]
        for start in range(0, array.shape[0], array.chunks[0]):
            rows = np.asarray(array[start:start + array.chunks[0]])
            yield rows[np.isfinite(rows)]

    def create_center_array(self, work) -> None:
        self.create_point_array(work, "center", 3)

    def write_centers(self, work, tile: Tile, window: Window, centers: np.ndarray) -> None:
        self.write_points(work, "center", tile, window, centers)

    def read_centers(self, work, window: Window) -> np.ndarray:
        return self.read_points(work, "center", window)


class HeightMapCloud(ChunkedCloud):
    """A gridded cloud stored as a chunked 2-D height map."""

    kind = "grid"

    def __init__(self, path: Path, group, meta: dict):
        self.path, self.meta = path, meta
        grid = meta.get("grid") or {}
        self.origin = np.array(_field(grid, path, "origin", 2), dtype=np.float64)
        self.spacing = np.array(_field(grid, path, "spacing", 2), dtype=np.float64)
        if "height" not in group:
            raise CloudFormatError(f"{path}: array 'height' is missing")
        self.height = group["height"]
        if self.height.ndim != 2:
            raise CloudFormatError(f"{path}: array 'height' has shape {self.height.shape}, "
                                   "expected (ny, nx)")
        self.shape = tuple(int(n) for n in self.height.shape)
        if list(self.shape) != list(grid.get("shape", self.shape)):
            raise CloudFormatError(f"{path}: attribute 'tpkern.grid.shape' {grid.get('shape')} "
                                   f"differs from array 'height' {list(self.shape)}")
        if not (self.spacing > 0).all():
            raise CloudFormatError(f"{path}: attribute 'tpkern.grid.spacing' must be > 0 mm")
        self.chunk = tuple(int(c) for c in self.height.chunks)
        self.units = (math.ceil(self.shape[0] / self.chunk[0]),
                      math.ceil(self.shape[1] / self.chunk[1]))
        self.points_valid = int(meta.get("points_valid", self.shape[0] * self.shape[1]))
        self.typical_spacing = float(np.sqrt(self.spacing.prod()))

    @property
    def points_stored(self) -> int:
        return self.shape[0] * self.shape[1]

    def window_points(self, per_side: int, halo: float) -> float:
        nodes = per_side * np.array(self.chunk, dtype=float) + 2 * halo / self.spacing[::-1]
        return float(np.prod(nodes))

    # -- geometry ---------------------------------------------------------------------------
    def node_range(self, tile: Tile) -> tuple[int, int, int, int]:
        """The rows i0:i1 and columns j0:j1 of the nodes a tile owns."""
        cy, cx = self.chunk
        return (tile.uy0 * cy, min(tile.uy1 * cy, self.shape[0]),
                tile.ux0 * cx, min(tile.ux1 * cx, self.shape[1]))

    def unit_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit (chunk) row and column of each XY, clamped to the grid (border units reach out)."""
        node = np.floor((xy[:, :2] - self.origin) / self.spacing + 0.5)
        j = np.clip(node[:, 0], 0, self.shape[1] - 1).astype(np.int64) // self.chunk[1]
        i = np.clip(node[:, 1], 0, self.shape[0] - 1).astype(np.int64) // self.chunk[0]
        return i, j

    def unit_bounds(self, tile: Tile) -> tuple[np.ndarray, np.ndarray]:
        """The XY box a tile owns (inf where it is a border tile)."""
        i0, i1, j0, j1 = self.node_range(tile)
        lo = self.origin + (np.array([j0, i0]) - 0.5) * self.spacing
        hi = self.origin + (np.array([j1, i1]) - 0.5) * self.spacing
        lo[[tile.ux0 == 0, tile.uy0 == 0]] = -np.inf
        hi[[tile.ux1 >= self.units[1], tile.uy1 >= self.units[0]]] = np.inf
        return lo, hi

    # -- reading ----------------------------------------------------------------------------
    def window(self, tile: Tile, halo: float) -> Window:
        """The tile's nodes with ``halo`` mm around them (whole nodes, clipped to the grid)."""
        i0, i1, j0, j1 = self.node_range(tile)
        hy, hx = (int(math.ceil(halo / s)) for s in self.spacing[::-1])
        r0, r1 = max(i0 - hy, 0), min(i1 + hy, self.shape[0])
        c0, c1 = max(j0 - hx, 0), min(j1 + hx, self.shape[1])
        z = height_block(self, r0, r1, c0, c1)  # through the run's chunk cache, if any
        finite = np.isfinite(z)
        # each node's x and y picked from its column's and row's through the finite mask,
        # row by row: no (N,) temporaries, the same arithmetic (4x faster than whole masks)
        x = self.origin[0] + np.arange(c0, c1) * self.spacing[0]
        y = self.origin[1] + np.arange(r0, r1) * self.spacing[1]
        counts = np.count_nonzero(finite, axis=1)
        points = np.empty((int(counts.sum()), 3))
        start = 0
        for row, count in enumerate(counts.tolist()):
            if count:
                mask, rows = finite[row], points[start:start + count]
                rows[:, 0], rows[:, 1], rows[:, 2] = x[mask], y[row], z[row][mask]
                start += count
        own = np.zeros(z.shape, dtype=bool)
        own[i0 - r0:i1 - r0, j0 - c0:j1 - c0] = True
        owned = own[finite]
        # the nearest node left out on each open side
        lo = self.origin + (np.array([c0, r0]) - 1) * self.spacing
        hi = self.origin + np.array([c1, r1]) * self.spacing
        lo[[c0 == 0, r0 == 0]] = -np.inf
        hi[[c1 == self.shape[1], r1 == self.shape[0]]] = np.inf
        return Window(points, owned, lo, hi, slots=(r0, r1, c0, c1, finite))

    # -- per-point results in the work store ------------------------------------------------
    def create_point_array(self, work, name: str, columns: int, dtype: str = "float64",
                           fill=np.nan) -> None:
        if name not in work:
            work.create_array(name, shape=self.shape + (columns,), dtype=dtype,
                              chunks=self.chunk + (columns,), fill_value=fill,
                              compressors=None)

    def write_points(self, work, name: str, tile: Tile, window: Window,
                     values: np.ndarray) -> None:
        r0, r1, c0, c1, finite = window.slots
        i0, i1, j0, j1 = self.node_range(tile)
        array = work[name]
        # the tile's own points are the finite nodes of its own block, in the same row-major
        # order: the block's mask places them
        own = finite[i0 - r0:i1 - r0, j0 - c0:j1 - c0]
        columns = array.shape[-1]
        block = np.full(own.shape + (columns,), array.fill_value, dtype=array.dtype)
        # rows placed by flat index: 3x faster than a boolean mask over two of three axes
        block.reshape(-1, columns)[np.flatnonzero(own)] = values.reshape(-1, columns)
        array[i0:i1, j0:j1] = block

    def read_points(self, work, name: str, window: Window) -> np.ndarray:
        r0, r1, c0, c1, finite = window.slots
        values = np.asarray(work[name][r0:r1, c0:c1])
        return np.compress(finite.ravel(), values.reshape(-1, values.shape[-1]), axis=0)


class BinnedCloud(ChunkedCloud):
    """A scattered cloud stored sorted into square XY bins."""

    kind = "scattered"

    def __init__(self, path: Path, group, meta: dict):
        self.path, self.meta = path, meta
        bins = meta.get("bins") or {}
        self.origin = np.array(_field(bins, path, "origin", 2), dtype=np.float64)
        self.size = float(bins.get("size", 0.0))
        self.units = tuple(int(n) for n in _field(bins, path, "shape", 2))
        if not self.size > 0:
            raise CloudFormatError(f"{path}: attribute 'tpkern.bins.size' must be > 0 mm")
        for name in ("points", "bin_start", "bin_count"):
            if name not in group:
                raise CloudFormatError(f"{path}: array '{name}' is missing")
        self.points = group["points"]
        self.bin_start = np.asarray(group["bin_start"][...], dtype=np.int64)
        self.bin_count = np.asarray(group["bin_count"][...], dtype=np.int64)
        nb = self.units[0] * self.units[1]
        if self.bin_start.shape != (nb + 1,) or self.bin_count.shape != (nb,):
            raise CloudFormatError(f"{path}: arrays 'bin_start' / 'bin_count' do not match "
                                   f"the {self.units[0]} x {self.units[1]} bins")
        self.points_valid = int(meta.get("points_valid", self.bin_count.sum()))
        self.typical_spacing = float(np.sqrt(self.size * self.size * nb
                                             / max(self.points_valid, 1)))

    @property
    def points_stored(self) -> int:
        return self.points_valid

    def window_points(self, per_side: int, halo: float) -> float:
        side = per_side * self.size / self.typical_spacing + 2 * halo / self.typical_spacing
        return side * side

    def unit_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b = np.floor((xy[:, :2] - self.origin) / self.size)
        bx = np.clip(b[:, 0], 0, self.units[1] - 1).astype(np.int64)
        by = np.clip(b[:, 1], 0, self.units[0] - 1).astype(np.int64)
        return by, bx

    def unit_bounds(self, tile: Tile) -> tuple[np.ndarray, np.ndarray]:
        lo = self.origin + np.array([tile.ux0, tile.uy0]) * self.size
        hi = self.origin + np.array([tile.ux1, tile.uy1]) * self.size
        lo[[tile.ux0 == 0, tile.uy0 == 0]] = -np.inf
        hi[[tile.ux1 >= self.units[1], tile.uy1 >= self.units[0]]] = np.inf
        return lo, hi

    def _row_runs(self, by0, by1, bx0, bx1) -> list[tuple[int, int]]:
        nbx = self.units[1]
        return [(int(self.bin_start[by * nbx + bx0]), int(self.bin_start[by * nbx + bx1]))
                for by in range(by0, by1)]

    def window(self, tile: Tile, halo: float) -> Window:
        """The tile's bins and the bins within ``halo`` mm around them."""
        h = int(math.ceil(halo / self.size))
        by0, by1 = max(tile.uy0 - h, 0), min(tile.uy1 + h, self.units[0])
        bx0, bx1 = max(tile.ux0 - h, 0), min(tile.ux1 + h, self.units[1])
        runs = self._row_runs(by0, by1, bx0, bx1)
        rows = [np.asarray(self.points[a:b], dtype=np.float64) for a, b in runs]
        block = np.concatenate(rows) if rows else np.empty((0, 3))
        finite = np.isfinite(block).all(axis=1)
        owned_rows = np.zeros(block.shape[0], dtype=bool)
        offset = 0
        for (a, b), by in zip(runs, range(by0, by1)):
            if tile.uy0 <= by < tile.uy1:
                lo, hi = self._row_runs(by, by + 1, tile.ux0, tile.ux1)[0]
                owned_rows[offset + lo - a:offset + hi - a] = True
            offset += b - a
        lo = self.origin + np.array([bx0, by0]) * self.size
        hi = self.origin + np.array([bx1, by1]) * self.size
        lo[[bx0 == 0, by0 == 0]] = -np.inf
        hi[[bx1 == self.units[1], by1 == self.units[0]]] = np.inf
        return Window(np.compress(finite, block, axis=0), owned_rows[finite], lo, hi,
                      slots=(by0, runs, finite))

    def create_point_array(self, work, name: str, columns: int, dtype: str = "float64",
                           fill=np.nan) -> None:
        if name not in work:
            work.create_array(name, shape=(self.points.shape[0], columns), dtype=dtype,
                              chunks=(BIN_ROWS, columns), fill_value=fill, compressors=None)

    def write_points(self, work, name: str, tile: Tile, window: Window,
                     values: np.ndarray) -> None:
        """Store the values of the tile's own bins (whole chunks, see BIN_ROWS)."""
        by0, runs, finite = window.slots
        array = work[name]
        block = np.full((finite.shape[0], array.shape[-1]), array.fill_value,
                        dtype=array.dtype)
        block[np.flatnonzero(finite)[window.owned]] = values.reshape(-1, array.shape[-1])
        offset = 0
        for by, (a, b) in zip(range(by0, by0 + len(runs)), runs):
            if tile.uy0 <= by < tile.uy1:
                own_a, own_b = self._row_runs(by, by + 1, tile.ux0, tile.ux1)[0]
                array[own_a:own_b] = block[offset + own_a - a:offset + own_b - a]
            offset += b - a

    def read_points(self, work, name: str, window: Window) -> np.ndarray:
        _, runs, finite = window.slots
        rows = [np.asarray(work[name][a:b]) for a, b in runs]
        block = (np.concatenate(rows) if rows
                 else np.empty((0, work[name].shape[-1]), dtype=work[name].dtype))
        return np.compress(finite, block, axis=0)


def write_height_map(path, rows: Iterable[np.ndarray], grid: GridInfo, *,
                     chunk: int = HEIGHT_CHUNK, attrs: Optional[dict] = None,
                     progress=None) -> int:
    """Write a height-map store from blocks of consecutive rows (each (r, nx) float64).

    The rows of one chunk row are gathered before writing, so the memory used is one chunk
    row of the map. Returns the number of finite nodes.
    """
    import zarr

    ny, nx = grid.shape
    chunk_y, chunk_x = min(chunk, ny), min(chunk, nx)
    valid = 0
    with atomic_path(Path(path), directory=True) as tmp:
        group = zarr.open_group(str(tmp), mode="w", zarr_format=3)
        height = group.create_array("height", shape=(ny, nx), dtype="float64",
                                    chunks=(chunk_y, chunk_x), fill_value=np.nan)
        pending, start = [], 0
        filled = 0
        for block in rows:
            block = np.asarray(block, dtype=np.float64)
            if block.ndim != 2 or block.shape[1] != nx:
                raise CloudFormatError(f"{path}: a block of rows has shape {block.shape}, "
                                       f"expected (rows, {nx})")
            pending.append(block)
            filled += block.shape[0]
            while filled - start >= chunk_y or (filled == ny and filled > start):
                stack = np.concatenate(pending)
                take = min(chunk_y, stack.shape[0])
                height[start:start + take] = stack[:take]
                valid += int(np.isfinite(stack[:take]).sum())
                pending = [stack[take:]] if take < stack.shape[0] else []
                start += take
                if progress:
                    progress("ingest", start, ny)
        if filled != ny:
            raise CloudFormatError(f"{path}: got {filled} rows of the height map, expected {ny}")
        group.attrs["tpkern"] = {
            "format": "tpkern.cloud", "version": FORMAT_VERSION, "units": "mm", "kind": "grid",
            "layout": "height-map", "points_valid": valid,
            "grid": {"origin": list(map(float, grid.origin)),
                     "spacing": list(map(float, grid.spacing)), "shape": [ny, nx]},
            "attrs": attrs or {}}
    return valid


def write_binned(path, blocks, *, bin_points: int = BIN_POINTS, attrs: Optional[dict] = None,
                 progress=None) -> int:
    """Write a binned store from a re-iterable source of point blocks (each (n, 3)).

    ``blocks()`` is called three times (extent, counts, points), so memory holds one block
    and the per-bin buffers, never the cloud. Non-finite rows are dropped. Returns the number
    of points stored.
    """
    import tempfile

    import zarr

    lo, hi, total = np.full(2, np.inf), np.full(2, -np.inf), 0
    for block in blocks():
        block = _finite_rows(block)
        if block.shape[0]:
            lo = np.minimum(lo, block[:, :2].min(axis=0))
            hi = np.maximum(hi, block[:, :2].max(axis=0))
            total += block.shape[0]
    if total == 0:
        raise CloudFormatError(f"{path}: the input has no finite points")
    extent = np.maximum(hi - lo, 1e-9)
    size = float(np.sqrt(extent.prod() * bin_points / total))
    size = max(size, float(extent.max()) / 4096)  # at most 4096 bins a side
    shape = (int(extent[1] // size) + 1, int(extent[0] // size) + 1)
    nb = shape[0] * shape[1]

    def bin_of(block):
        b = np.floor((block[:, :2] - lo) / size).astype(np.int64)
        return np.minimum(b[:, 1], shape[0] - 1) * shape[1] + np.minimum(b[:, 0], shape[1] - 1)

    count = np.zeros(nb, dtype=np.int64)
    for block in blocks():
        block = _finite_rows(block)
        count += np.bincount(bin_of(block), minlength=nb)
    padded = -(-count // BIN_ROWS) * BIN_ROWS
    start = np.zeros(nb + 1, dtype=np.int64)
    np.cumsum(padded, out=start[1:])
    with atomic_path(Path(path), directory=True) as tmp, \
            tempfile.TemporaryDirectory(dir=Path(path).parent) as spill:
        # bucket the points by bin on disk, then write every bin's rows in one piece
        spill_dir = Path(spill)
        done = 0
        for block in blocks():
            block = _finite_rows(block)
            b = bin_of(block)
            order = np.argsort(b, kind="stable")
            b, block = b[order], block[order]
            edges = np.flatnonzero(np.diff(b)) + 1
            for piece, key in zip(np.split(block, edges), b[np.r_[0, edges]] if b.size else []):
                with open(spill_dir / f"{key}.bin", "ab") as f:
                    f.write(piece.tobytes())
            done += block.shape[0]
            if progress:
                progress("binning", done, total)
        group = zarr.open_group(str(tmp), mode="w", zarr_format=3)
        points = group.create_array("points", shape=(int(start[-1]), 3), dtype="float64",
                                    chunks=(BIN_ROWS, 3), fill_value=np.nan)
        for key in np.flatnonzero(count):
            rows = np.fromfile(spill_dir / f"{key}.bin", dtype=np.float64).reshape(-1, 3)
            out = np.full((int(padded[key]), 3), np.nan)
            out[:rows.shape[0]] = rows
            points[int(start[key]):int(start[key + 1])] = out
        group.create_array("bin_start", data=start, chunks=(max(nb + 1, 1),))
        group.create_array("bin_count", data=count, chunks=(max(nb, 1),))
        group.attrs["tpkern"] = {
            "format": "tpkern.cloud", "version": FORMAT_VERSION, "units": "mm",
            "kind": "scattered", "layout": "binned", "points_valid": int(total),
            "bins": {"origin": lo.tolist(), "size": size, "shape": list(shape)},
            "attrs": attrs or {}}
    return int(total)


def _finite_rows(block) -> np.ndarray:
    block = np.asarray(block, dtype=np.float64)
    if block.ndim != 2 or block.shape[1] != 3:
        raise CloudFormatError(f"a block of points has shape {block.shape}, expected (n, 3)")
    return block[np.isfinite(block).all(axis=1)]


def read_whole(path) -> tuple[np.ndarray, Optional[GridInfo], dict]:
    """All points of a tiled store: every node row-major (NaN where none), or the points of
    every bin in bin order."""
    cloud = open_chunked(path)
    if isinstance(cloud, HeightMapCloud):
        z = np.asarray(cloud.height[...], dtype=np.float64)
        ny, nx = cloud.shape
        x = cloud.origin[0] + np.arange(nx) * cloud.spacing[0]
        y = cloud.origin[1] + np.arange(ny) * cloud.spacing[1]
        points = np.empty((ny * nx, 3))
        points[:, 0] = np.tile(x, ny)
        points[:, 1] = np.repeat(y, nx)
        points[:, 2] = z.ravel()
        grid = GridInfo((float(cloud.origin[0]), float(cloud.origin[1])),
                        (float(cloud.spacing[0]), float(cloud.spacing[1])),
                        (int(ny), int(nx)))
        return points, grid, cloud.meta
    assert isinstance(cloud, BinnedCloud)  # the one other layout
    rows = np.asarray(cloud.points[...], dtype=np.float64)
    keep = np.zeros(rows.shape[0], dtype=bool)  # the bins' points, not their padding
    for start, count in zip(cloud.bin_start[:-1], cloud.bin_count):
        keep[start:start + count] = True
    return rows[keep], None, cloud.meta


def iter_height_rows(path, rows: int = 256) -> Iterator[np.ndarray]:
    """Blocks of rows of a height-map store (for re-chunking or export)."""
    cloud = open_chunked(path)
    if not isinstance(cloud, HeightMapCloud):
        raise CloudFormatError(f"{path}: holds XY bins, not a height map's rows")
    for start in range(0, cloud.shape[0], rows):
        yield np.asarray(cloud.height[start:start + rows], dtype=np.float64)
