"""Ingest at scale: stream a big measurement into a chunked store, never reading it whole.

Gridded inputs (a 2-D ``.npy`` height map, X3P, any grid source with ``open_rows``) become a
``height-map`` store, a block of rows at a time. Point lists (``.npy`` (N, 3) read a block of
rows at a time, ASCII x y z read in blocks of lines, a tpkern ``.zarr`` store chunk by chunk)
become a
``binned`` store (:mod:`tpkern.io.chunked`).
"""
from __future__ import annotations

import io as _io
from pathlib import Path
from typing import Iterator, Optional

import numpy as np

from ..errors import CloudFormatError, ToolpathParameterError
from .chunked import BIN_POINTS, HEIGHT_CHUNK, write_binned, write_height_map
from .files import ASCII_SUFFIXES, CLOUD_SUFFIXES, iter_npy_rows, npy_header

BLOCK_ROWS = 1 << 20  # points read per block from point lists


def accepted(reader, options: dict) -> dict:
    """The options a source's reader takes (a strict checksum, a spacing, ...)."""
    import inspect

    names = inspect.signature(reader).parameters
    return {k: v for k, v in options.items() if k in names}


def ingest_chunked(src, out, *, source: Optional[str] = None, chunk: int = HEIGHT_CHUNK,
                   bin_points: int = BIN_POINTS, progress=None, **options) -> dict:
    """Write ``src`` to the chunked store ``out``; return what was written.

    Returns a dict with ``layout`` ("height-map" or "binned"), ``points`` (finite points) and
    ``streamed`` (False where a source could only be read whole).
    """
    src, out = Path(src), Path(out)
    if out.suffix.lower() != ".zarr":
        raise CloudFormatError(f"{out}: a chunked store is a .zarr folder")
    if not src.exists():
        raise CloudFormatError(f"{src}: no such file")
    from ..plugin.registry import get_registry

    given = {k: v for k, v in options.items() if v is not None}
    # the one rule of tpkern.io.files.open_cloud: a source that recognises the file, else our
    # own (a strict checksum is a reading policy, not an option that names a source)
    reader = get_registry().select_source(
        src, source, own_suffixes=() if set(given) - {"strict"} else CLOUD_SUFFIXES)
    if reader is None:
        blocks = _point_blocks(src)
        if blocks is None:
            raise CloudFormatError(f"{src}: not a point list (N, 3) nor a file an installed "
                                   "grid source reads")
        count = write_binned(out, blocks, bin_points=bin_points,
                             attrs={"source": str(src)}, progress=progress)
        return {"layout": "binned", "points": count, "streamed": True}
    streamed = reader.open_rows(src, **accepted(reader.open_rows, given))
    if streamed is None:  # the source reads only whole files
        cloud = reader.open(src, **accepted(reader.open, given))
        if cloud.grid is None:
            points = cloud.points
            count = write_binned(out, lambda: iter([points]), bin_points=bin_points,
                                 attrs=cloud.attrs, progress=progress)
            return {"layout": "binned", "points": count, "streamed": False}
        grid = cloud.grid
        z = _lattice(cloud.points, grid)
        rows = (z[i:i + 256] for i in range(0, grid.shape[0], 256))
        attrs = cloud.attrs
    else:
        grid, rows, attrs = streamed
    count = write_height_map(out, rows, grid, chunk=chunk, attrs=attrs, progress=progress)
    return {"layout": "height-map", "points": count, "streamed": streamed is not None}


def _lattice(points: np.ndarray, grid) -> np.ndarray:
    """Put a gridded cloud's points back on their lattice nodes (NaN where none)."""
    ny, nx = grid.shape
    z = np.full((ny, nx), np.nan)
    j = np.rint((points[:, 0] - grid.origin[0]) / grid.spacing[0]).astype(np.int64)
    i = np.rint((points[:, 1] - grid.origin[1]) / grid.spacing[1]).astype(np.int64)
    z[i, j] = points[:, 2]
    return z


def _point_blocks(src: Path):
    """A re-iterable source of (n, 3) blocks for point-list files, or None for grids."""
    suffix = src.suffix.lower()
    if suffix == ".npy":
        shape = npy_header(src)[0]
        if len(shape) == 2 and shape[1] == 3:
            return lambda: iter_npy_rows(src, BLOCK_ROWS)
        return None
    if suffix in ASCII_SUFFIXES:
        return lambda: _ascii_blocks(src)
    if suffix == ".zarr":
        import zarr

        from .chunked import is_chunked

        if is_chunked(src):
            raise CloudFormatError(f"{src}: already a chunked store")
        group = zarr.open_group(str(src), mode="r")
        if "points" not in group:
            raise CloudFormatError(f"{src}: array 'points' is missing")
        points = group["points"]
        if not isinstance(points, zarr.Array):
            raise CloudFormatError(f"{src}: 'points' is a group, not an array")
        return lambda: (np.asarray(points[i:i + BLOCK_ROWS], dtype=np.float64)
                        for i in range(0, points.shape[0], BLOCK_ROWS))
    return None


def _ascii_blocks(path: Path, lines_per_block: int = BLOCK_ROWS) -> Iterator[np.ndarray]:
    """x y z rows of an ASCII file, a block of lines at a time; bad rows named by line."""
    import itertools
    import re

    split = re.compile(r"[,;\s]+")
    with open(path, errors="replace") as f:
        number = 0
        delimiter = None
        header_done = False
        while True:
            lines = list(itertools.islice(f, lines_per_block))
            if not lines:
                break
            first_line = number
            number += len(lines)
            if not header_done:
                for k, line in enumerate(lines):
                    stripped = line.strip()
                    if not stripped or stripped.startswith("#"):
                        continue
                    fields = [x.lower() for x in split.split(stripped) if x]
                    if fields and all(x.isidentifier() for x in fields):
                        lines[k] = "#" + line
                    header_done = True
                    break
                sample = "".join(lines)
                delimiter = "," if "," in sample else (";" if ";" in sample else None)
            try:
                data = np.loadtxt(_io.StringIO("".join(lines)), comments="#",
                                  delimiter=delimiter, ndmin=2, dtype=np.float64)
            except ValueError:
                from .files import _first_bad_row

                message = _first_bad_row(path, [x.rstrip("\n") for x in lines], 0)
                raise CloudFormatError(_renumber(message, first_line)) from None
            if data.size and data.shape[1] != 3:
                raise CloudFormatError(f"{path}: rows have {data.shape[1]} fields, expected 3 "
                                       "(x y z)")
            if data.size:
                yield data


def _renumber(message: str, offset: int) -> str:
    import re

    return re.sub(r"line (\d+)", lambda m: f"line {int(m.group(1)) + offset}", message, count=1)


def ingest_file(src, out, *, source: Optional[str] = None, chunked: bool = False,
                placement=None, chunk: int = HEIGHT_CHUNK, bin_points: int = BIN_POINTS,
                progress=None, **options) -> dict:
    """Store a measurement as a tpkern cloud: whole (placed as asked, any cloud format) or,
    with ``chunked``, streamed into a chunked store. Returns what was written: ``points``,
    ``dropouts``, ``kind`` or ``layout``, ``streamed``, ``placement`` (a summary line)."""
    from .files import open_cloud, save_cloud
    from .placement import Placement, describe

    placement = placement or Placement()
    given = {k: v for k, v in options.items() if v is not None}
    if chunked:
        whole_only = [k for k in given if k not in ("spacing", "strict")] + (
            ["placement"] if placement.given else [])
        if whole_only:
            raise ToolpathParameterError(
                f"a chunked ingest streams grids and point lists; {', '.join(whole_only)} "
                "need a whole-file ingest")
        done = ingest_chunked(src, out, source=source, chunk=chunk, bin_points=bin_points,
                              progress=progress, **given)
        return {**done, "dropouts": None, "kind": None, "placement": None}
    cloud = placement.apply(open_cloud(src, source, **given))
    save_cloud(cloud, out)  # the placement rides in the cloud's attributes
    return {"points": len(cloud), "dropouts": int((~np.isfinite(cloud.points).all(axis=1)).sum()),
            "kind": cloud.kind, "layout": None, "streamed": False,
            "placement": describe(cloud)}
