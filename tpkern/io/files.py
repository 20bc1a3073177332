"""Reading and writing clouds and tool paths by file suffix.

Clouds: ``.npy`` (N, 3) float; ASCII ``.xyz``, ``.csv``, ``.txt`` with x y z per row (commas,
semicolons or white space; ``#`` comment lines and a header of column names allowed); ``.zarr`` the
tpkern store (see :mod:`tpkern.io.store`). Tool paths: ``.csv`` with a first comment line
``# tpkern tool path {json}`` that records the tool and the spiral, the header
``c,x,y,z,X,Z,cx,cy,cz`` and rows of 12 decimals, and ``.zarr`` (float64 exactly). Every
writer writes to a temporary name and renames.
"""
from __future__ import annotations

import io as _io
import re
import tokenize
from pathlib import Path
from typing import Callable, Iterable, Optional

import numpy as np

from ..errors import CloudFormatError
from ..types import TOOLPATH_COLUMNS, Cloud, PathSummary, ToolPath
from .atomic import atomic_path
from .store import (
    read_cloud_store,
    read_toolpath_store,
    write_cloud_store,
    write_toolpath_store,
    write_toolpath_store_blocks,
)

CLOUD_SUFFIXES = (".npy", ".xyz", ".csv", ".txt", ".zarr")
TOOLPATH_SUFFIXES = (".csv", ".zarr")
ASCII_SUFFIXES = (".xyz", ".csv", ".txt")
_SPLIT = re.compile(r"[,;\s]+")


def _suffix(path: Path, allowed: tuple[str, ...], what: str) -> str:
    suffix = path.suffix.lower()
    if suffix not in allowed:
        raise CloudFormatError(
            f"{path}: unknown suffix {path.suffix or '(none)'!r} for a {what}; "
            f"use one of {', '.join(allowed)}")
    return suffix


def _existing(path, allowed: tuple[str, ...], what: str) -> tuple[Path, str]:
    """The path and its suffix, after checking both: one message for either mistake."""
    path = Path(path)
    suffix = _suffix(path, allowed, what)
    if not path.exists():
        raise CloudFormatError(f"{path}: no such file")
    return path, suffix


def read_cloud(path) -> Cloud:
    """Read a surface cloud; see the module docs for the formats."""
    path, suffix = _existing(path, CLOUD_SUFFIXES, "cloud")
    if suffix == ".zarr":
        return read_cloud_store(path)
    if suffix == ".npy":
        return Cloud(read_npy_rows(path), attrs={"source": str(path)})
    return Cloud(read_ascii_rows(path), attrs={"source": str(path)})


def read_npy_rows(path: Path) -> np.ndarray:
    """Rows (N, 3) of a .npy file as float64, with a clear error for a bad or cut file."""
    shape, dtype, _, data_start = npy_header(path)
    if len(shape) != 2 or shape[1] != 3:
        raise CloudFormatError(f"{path}: array has shape {shape}, expected (N, 3) x, y, z")
    if not (np.issubdtype(dtype, np.floating) or np.issubdtype(dtype, np.integer)):
        raise CloudFormatError(f"{path}: dtype {dtype} is not numeric")
    expected = data_start + int(np.prod(shape)) * dtype.itemsize
    actual = path.stat().st_size
    if actual < expected:
        raise CloudFormatError(f"{path}: truncated: the header announces {shape[0]} rows "
                               f"({expected} bytes), the file has {actual} bytes")
    return np.array(np.load(path, mmap_mode="r", allow_pickle=False), dtype=np.float64)


def npy_header(path: Path) -> tuple[tuple, np.dtype, bool, int]:
    """Shape, dtype, Fortran order and data offset of a .npy file."""
    fmt = np.lib.format
    try:
        with open(path, "rb") as f:
            version = fmt.read_magic(f)
            shape, fortran, dtype = (fmt.read_array_header_1_0(f) if version == (1, 0)
                                     else fmt.read_array_header_2_0(f))
            return shape, dtype, fortran, f.tell()
    except (ValueError, OSError, EOFError, SyntaxError, TypeError, MemoryError,
            tokenize.TokenError) as exc:
        # numpy tokenizes the header and reads it with ast.literal_eval: garbage there is a
        # TokenError or a SyntaxError
        raise CloudFormatError(f"{path}: not a readable .npy file ({type(exc).__name__}: "
                               f"{exc})") from None


def iter_npy_rows(path: Path, rows: int):
    """Blocks of ``rows`` leading-axis rows of a C-order .npy file as float64, read with
    plain file reads (a memory map would keep every page it touched resident)."""
    shape, dtype, fortran, offset = npy_header(path)
    if fortran or dtype.hasobject:
        raise CloudFormatError(f"{path}: a Fortran-order or object .npy cannot be streamed")
    width = int(np.prod(shape[1:])) if len(shape) > 1 else 1
    with open(path, "rb") as f:
        f.seek(offset)
        for start in range(0, shape[0], rows):
            count = min(rows, shape[0] - start)
            block = np.fromfile(f, dtype=dtype, count=count * width)
            if block.size != count * width:
                raise CloudFormatError(f"{path}: truncated at row {start + block.size // width}"
                                       f" of {shape[0]}")
            yield block.astype(np.float64, copy=False).reshape((count,) + tuple(shape[1:]))


def read_ascii_rows(path: Path) -> np.ndarray:
    """Rows (N, 3) of an ASCII file; a bad row is named by its line number."""
    text = path.read_text(errors="replace")
    lines = text.splitlines()
    header_skip = 0
    for number, line in enumerate(lines):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        fields = [f.lower() for f in _SPLIT.split(stripped) if f]
        if fields and all(f.isidentifier() for f in fields):  # column names: x,y,z or rho,...
            header_skip = number + 1
        break
    if not any(line.strip() and not line.strip().startswith("#") for line in lines[header_skip:]):
        raise CloudFormatError(f"{path}: no points (empty file)")
    body = "\n".join(lines[header_skip:])
    delimiter = "," if "," in body else (";" if ";" in body else None)
    try:
        data = np.loadtxt(_io.StringIO(body), comments="#", delimiter=delimiter, ndmin=2,
                          dtype=np.float64)
    except ValueError:
        raise CloudFormatError(_first_bad_row(path, lines, header_skip)) from None
    if data.size == 0:
        raise CloudFormatError(f"{path}: no points (empty file)")
    if data.shape[1] != 3:
        raise CloudFormatError(f"{path}: rows have {data.shape[1]} fields, expected 3 (x y z)")
    return data


def _first_bad_row(path: Path, lines: list[str], start: int) -> str:
    width = None
    for number in range(start, len(lines)):
        stripped = lines[number].split("#", 1)[0].strip()
        if not stripped:
            continue
        fields = [f for f in _SPLIT.split(stripped) if f]
        try:
            [float(f) for f in fields]
        except ValueError:
            return f"{path}: line {number + 1}: cannot read {stripped[:60]!r} as numbers x y z"
        if width is None:
            width = len(fields)
        if len(fields) != width or len(fields) != 3:
            return f"{path}: line {number + 1}: {len(fields)} fields, expected 3 (x y z)"
    return f"{path}: cannot read as x y z rows"


def write_cloud(cloud: Cloud, path) -> None:
    """Write a cloud by suffix (.npy, .xyz/.csv/.txt, .zarr), atomically."""
    path = Path(path)
    suffix = _suffix(path, CLOUD_SUFFIXES, "cloud")
    if suffix == ".zarr":
        write_cloud_store(cloud, path)
        return
    with atomic_path(path) as tmp:
        if suffix == ".npy":
            with open(tmp, "wb") as f:
                np.save(f, cloud.points)
        else:
            sep = "," if suffix == ".csv" else " "
            np.savetxt(tmp, cloud.points, fmt="%.17g", delimiter=sep,
                       header=sep.join("xyz") if suffix == ".csv" else "x y z (mm)",
                       comments="" if suffix == ".csv" else "# ")


CSV_RECORD = "# tpkern tool path "  # the first line of a CSV tool path, then JSON


def _csv_record(tool, spiral) -> str:
    import dataclasses
    import json

    return CSV_RECORD + json.dumps({"tool": dataclasses.asdict(tool),
                                    "spiral": dataclasses.asdict(spiral)}) + "\n"


def write_toolpath(path_data: ToolPath, path) -> None:
    """Write a tool path by suffix (.csv: the record line of its tool and spiral, the header
    c,x,y,z,X,Z,cx,cy,cz and the rows; or .zarr)."""
    path = Path(path)
    suffix = _suffix(path, TOOLPATH_SUFFIXES, "tool path")
    if suffix == ".zarr":
        write_toolpath_store(path_data, path)
        return
    table = np.column_stack(list(path_data.columns().values()))
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(_csv_record(path_data.tool, path_data.spiral))
        f.write(",".join(TOOLPATH_COLUMNS) + "\n")
        write_fixed(f, table)


def write_toolpath_blocks(summary: PathSummary, blocks: Callable[[], Iterable[ToolPath]],
                          path) -> None:
    """Write a tool path that is not held in memory from its consecutive blocks, by suffix.

    ``blocks()`` yields the points in order; the file appears, complete, when the last block
    is written (temporary name, then rename). Same formats as :func:`write_toolpath`.
    """
    path = Path(path)
    suffix = _suffix(path, TOOLPATH_SUFFIXES, "tool path")
    if suffix == ".zarr":
        write_toolpath_store_blocks(summary, blocks(), path)
        return
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(_csv_record(summary.tool, summary.spiral))
        f.write(",".join(TOOLPATH_COLUMNS) + "\n")
        for part in blocks():
            write_fixed(f, np.column_stack(list(part.columns().values())))


CSV_DECIMALS = 12  # 1e-12 mm = 1e-6 nm: far below any path error; .zarr keeps float64 exactly
_BLOCK_ROWS = 50_000


def write_fixed(f, table: np.ndarray, decimals: int = CSV_DECIMALS) -> None:
    """Fixed-decimal CSV rows, a block at a time, each number as ``"%.<d>f"`` writes it
    (correctly rounded; :func:`tpkern.io.fixed.format_fixed`, 2x faster than Python's
    formatting and 6x than numpy.savetxt)."""
    from .fixed import format_fixed

    for start in range(0, table.shape[0], _BLOCK_ROWS):
        f.write(format_fixed(table[start:start + _BLOCK_ROWS], decimals))


def read_toolpath(path, tool_radius: float | None = None,
                  rake_angle: float | None = None) -> ToolPath:
    """Read a tool path written by :func:`write_toolpath`.

    A CSV without the record line (written by another program or an older tpkern) has no
    tool: ``tool_radius`` (and ``rake_angle``, default 0) must then be given, and the spiral
    is read off the points (r_out, r_in, the feed from the first step). Given where the file
    records a different tool, they are an error: the path was computed for its own tool.
    """
    import dataclasses

    from ..types import Spiral, Tool, typical_angle_step

    path, suffix = _existing(path, TOOLPATH_SUFFIXES, "tool path")
    if suffix == ".zarr":
        found = read_toolpath_store(path)
        record = {"tool": dataclasses.asdict(found.tool)}
    else:
        try:
            record, made, header, table = _toolpath_csv(path)
        except UnicodeDecodeError as exc:
            raise CloudFormatError(f"{path}: not a text file (byte {exc.start} is no "
                                   "UTF-8 text)") from None
        if made is not None:
            tool, spiral = made
        if table.shape[1] != len(header):
            raise CloudFormatError(
                f"{path}: rows have {table.shape[1]} fields, header has {len(header)}")
        columns = {c: table[:, header.index(c)].copy() for c in TOOLPATH_COLUMNS}
        if record is None:
            if tool_radius is None:
                raise CloudFormatError(
                    f"{path}: a CSV tool path without tpkern's record line (line 1, "
                    f"'{CSV_RECORD.strip()} {{...}}') does not say its tool: give "
                    "its tool_radius (and rake_angle)")
            tool = Tool(tool_radius, rake_angle or 0.0)
            c, X = columns["c"], columns["X"]
            step = typical_angle_step(c, 1.0)
            feed = (float(X[0] - X[1]) * 360.0 / abs(float(c[1] - c[0]))
                    if len(c) > 1 and c[1] != c[0] else 0.01)
            spiral = Spiral(r_out=float(X[0]), r_in=float(X[-1]), feed=max(feed, 1e-12),
                            angle_step=step)
        found = ToolPath(**columns, tool=tool, spiral=spiral)
    given = {"radius": tool_radius, "rake_angle": rake_angle}
    for name, value in given.items():
        if record is not None and value is not None and value != record["tool"][name]:
            raise CloudFormatError(
                f"{path}: the path was computed for tool {name.replace('_', ' ')} "
                f"{record['tool'][name]}, not {value}: compute it again for that tool")
    return found


def _toolpath_csv(path: Path):
    """A CSV tool path's record line and the tool and spiral it holds (None, None without
    one), its header and its table."""
    import json

    from ..types import Spiral, Tool

    with open(path) as f:
        first = f.readline()
        record = made = None
        if first.startswith(CSV_RECORD.rstrip()):
            try:
                record = json.loads(first[len(CSV_RECORD):])
                made = Tool(**record["tool"]), Spiral(**record["spiral"])
            except (ValueError, KeyError, TypeError) as exc:
                raise CloudFormatError(f"{path}: line 1: the tool path record cannot be "
                                       f"read ({exc})") from None
            first = f.readline()
        header = first.strip().split(",")
        missing = [c for c in TOOLPATH_COLUMNS if c not in header]
        if missing:
            raise CloudFormatError(f"{path}: header lacks column(s) {', '.join(missing)}")
        try:
            table = np.loadtxt(f, delimiter=",", ndmin=2)
        except ValueError as exc:
            raise CloudFormatError(f"{path}: {exc}") from None
    return record, made, header, table


def open_cloud(path, source: Optional[str] = None, **options) -> Cloud:
    """Read a cloud from any file: the reader is the one
    :meth:`tpkern.plugin.registry.Registry.select_source` picks (a named source; else a source that
    recognises the file; else tpkern's own formats). ``options`` go to the source (None:
    not given); tpkern's own formats take none. ``strict`` (refuse a file whose own
    checksum disagrees though its data verify) goes to the sources that check one."""
    import inspect

    from ..plugin.registry import get_registry

    path = Path(path)
    strict = options.pop("strict", None)
    given = {k: v for k, v in options.items() if v is not None}
    if not path.exists() and not source:
        raise CloudFormatError(f"{path}: no such file")
    reader = get_registry().select_source(path, source,
                                          own_suffixes=() if given else CLOUD_SUFFIXES)
    if reader is None:
        try:
            return read_cloud(path)
        except OSError as exc:
            raise CloudFormatError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    accepted = inspect.signature(reader.open).parameters
    unknown = [k for k in given if k not in accepted]
    if unknown:
        raise CloudFormatError(f"{path}: grid source {reader.name!r} takes no option(s) "
                               f"{', '.join(unknown)}")
    if strict and "strict" in accepted:
        given["strict"] = True
    try:
        return reader.open(path, **given)
    except OSError as exc:  # a permission, a folder where a file should be
        raise CloudFormatError(f"{path}: cannot read it ({exc.strerror or exc})") from None


def save_cloud(cloud: Cloud, out) -> None:
    """Write a cloud: tpkern's own formats directly, else through a source that writes the
    suffix."""
    from ..plugin.registry import get_registry

    out = Path(out)
    if out.suffix.lower() in CLOUD_SUFFIXES:
        write_cloud(cloud, out)
        return
    for entry in get_registry().sources.values():
        if entry.cls.can_write and out.suffix.lower() in entry.cls.suffixes:
            entry.cls().write(cloud, out)
            return
    raise CloudFormatError(f"{out}: unknown suffix {out.suffix!r} for a cloud; use one of "
                           f"{', '.join(CLOUD_SUFFIXES)} or a format a grid source writes")
