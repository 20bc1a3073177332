"""The tpkern zarr store (zarr format 3): clouds and tool paths on disk, chunked.

Layout of a **cloud** store (a zarr v3 group, e.g. ``part.zarr``)::

    part.zarr/
        zarr.json        group attributes, under the key "tpkern":
                           format       "tpkern.cloud"
                           version      1
                           units        "mm"
                           kind         "grid" | "spiral" | "scattered"
                           grid         {"origin": [x0, y0], "spacing": [dx, dy],
                                         "shape": [ny, nx]}   (kind "grid" only)
                           attrs        free metadata (source file, surface, ...)
        points/          float64 array (N, 3): x, y, z in mm, workpiece frame;
                         chunks of CHUNK_ROWS rows x 3; NaN rows are dropouts

Layout of a **tool-path** store::

    path.zarr/
        zarr.json        "tpkern": {format "tpkern.toolpath", version 1, units "mm",
                                    angle_units "deg", z_reference "tool tip",
                                    tool {radius, rake_angle}, spiral {...}, stats {...}}
        c, x, y, z, X, Z, cx, cy, cz/
                         float64 arrays (M,), chunks of CHUNK_ROWS: see tpkern.ToolPath

Clouds larger than memory use the tiled layouts "height-map" and "binned" of
:mod:`tpkern.io.chunked` (attribute "layout"); this module reads them whole.

Points keep the order they were read in (scan order for a spiral, row-major for a grid).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Iterable, cast

import numpy as np

from ..errors import CloudFormatError
from ..types import (
    CLOUD_KINDS,
    TOOLPATH_COLUMNS,
    Cloud,
    CloudKind,
    GridInfo,
    PathSummary,
    RunStats,
    Spiral,
    Tool,
    ToolPath,
)
from .atomic import atomic_path

FORMAT_VERSION = 1
CHUNK_ROWS = 1 << 20
CLOUD_FORMAT = "tpkern.cloud"
TOOLPATH_FORMAT = "tpkern.toolpath"


def _open_group(path: Path, expected: str):
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r")
    except Exception as exc:  # zarr raises several kinds for a folder that is not a store
        raise CloudFormatError(f"{path}: not a zarr store ({exc.__class__.__name__})") from None
    meta = dict(group.attrs).get("tpkern")
    if not isinstance(meta, dict) or meta.get("format") != expected:
        raise CloudFormatError(
            f"{path}: attribute 'tpkern.format' is "
            f"{meta.get('format') if isinstance(meta, dict) else None!r}, "
            f"expected {expected!r}")
    version = meta.get("version", 0)
    if isinstance(version, bool) or not isinstance(version, int):
        raise CloudFormatError(f"{path}: attribute 'tpkern.version' is {version!r}, expected "
                               "a whole number")
    if version > FORMAT_VERSION:
        raise CloudFormatError(
            f"{path}: store format version {meta['version']} is newer than this tpkern reads "
            f"({FORMAT_VERSION})")
    if meta.get("units", "mm") != "mm":
        raise CloudFormatError(f"{path}: attribute 'tpkern.units' is {meta['units']!r}, "
                               "expected 'mm'")
    return group, meta


def _array(group, path: Path, name: str, ndim: int, width: int | None = None) -> np.ndarray:
    import zarr

    if name not in group:
        raise CloudFormatError(f"{path}: array '{name}' is missing")
    if not isinstance(group[name], zarr.Array):
        raise CloudFormatError(f"{path}: '{name}' is a group, not an array")
    data = np.asarray(group[name][...], dtype=np.float64)
    if data.ndim != ndim or (width is not None and data.shape[1] != width):
        raise CloudFormatError(f"{path}: array '{name}' has shape {data.shape}, expected "
                               f"{'(N, %d)' % width if width else '(M,)'}")
    return data


def read_cloud_store(path: Path) -> Cloud:
    group, meta = _open_group(path, CLOUD_FORMAT)
    if meta.get("layout") in ("height-map", "binned"):  # the tiled layouts, read whole
        from .chunked import read_whole

        points, grid, meta = read_whole(path)
        return Cloud(points, kind=meta.get("kind", "scattered"), grid=grid,
                     attrs=dict(meta.get("attrs", {})))
    points = _array(group, path, "points", 2, 3)
    kind = meta.get("kind", "scattered")
    if not isinstance(kind, str) or kind not in CLOUD_KINDS:
        raise CloudFormatError(f"{path}: attribute 'tpkern.kind' is {kind!r}, expected one "
                               f"of {CLOUD_KINDS}")
    attrs = meta.get("attrs", {})
    if not isinstance(attrs, dict):
        raise CloudFormatError(f"{path}: attribute 'tpkern.attrs' is {attrs!r}, expected a "
                               "mapping")
    grid = _grid(path, meta["grid"]) if meta.get("grid") else None
    if grid is not None:
        check_on_grid(path, points, grid)
    return Cloud(points, kind=cast(CloudKind, kind), grid=grid, attrs=dict(attrs))


GRID_TOLERANCE = 1e-6  # of a step: a coordinate written with its lattice's digits is on it
_CHECK_ROWS = 1 << 20


def check_on_grid(path: Path, points: np.ndarray, grid: GridInfo) -> None:
    """Every point on a node of the stored lattice: a file whose grid attribute misstates
    the spacing or the origin is refused, naming the first point off it (the lattice's
    steps feed the filters, the tiles and the normals' stencils)."""
    (x0, y0), (dx, dy), (ny, nx) = grid.origin, grid.spacing, grid.shape
    for first in range(0, len(points), _CHECK_ROWS):
        block = points[first:first + _CHECK_ROWS, :2]
        u, v = (block[:, 0] - x0) / dx, (block[:, 1] - y0) / dy
        iu, iv = np.rint(u), np.rint(v)
        off = ((np.abs(u - iu) > GRID_TOLERANCE) | (np.abs(v - iv) > GRID_TOLERANCE)
               | (iu < 0) | (iu >= nx) | (iv < 0) | (iv >= ny))
        off &= np.isfinite(block).all(axis=1)
        if off.any():
            k = int(np.flatnonzero(off)[0])
            head = points[:4096, 0]
            steps = np.diff(np.unique(np.round(head[np.isfinite(head)], 9)))
            seen = f"; the points' x step is {float(np.min(steps)):.6g} mm" if steps.size else ""
            raise CloudFormatError(
                f"{path}: attribute 'tpkern.grid' (origin {grid.origin}, spacing "
                f"{grid.spacing} mm, shape {grid.shape}) disagrees with the points: point "
                f"{first + k} at x = {block[k, 0]:.6f}, y = {block[k, 1]:.6f} mm is on no "
                f"node{seen}")


def _grid(path: Path, g) -> GridInfo:
    """The stored lattice, each field checked: origin and spacing two numbers, the shape two
    whole numbers."""
    try:
        origin = tuple(float(v) for v in g["origin"])
        spacing = tuple(float(v) for v in g["spacing"])
        shape = tuple(int(v) for v in g["shape"])
        if len(origin) != 2 or len(spacing) != 2 or len(shape) != 2:
            raise ValueError("two values each")
        if any(isinstance(v, bool) for v in (*g["origin"], *g["spacing"], *g["shape"])):
            raise ValueError("numbers, not true/false")
    except (TypeError, KeyError, ValueError, OverflowError) as exc:
        raise CloudFormatError(f"{path}: attribute 'tpkern.grid' is {g!r}, expected origin, "
                               f"spacing and shape of two numbers each ({exc})") from None
    return GridInfo(origin, spacing, shape)


def write_cloud_store(cloud: Cloud, path: Path) -> None:
    import zarr

    meta: dict[str, Any] = {"format": CLOUD_FORMAT, "version": FORMAT_VERSION, "units": "mm",
                            "kind": cloud.kind, "attrs": cloud.attrs}
    if cloud.grid is not None:
        meta["grid"] = {"origin": list(cloud.grid.origin), "spacing": list(cloud.grid.spacing),
                        "shape": list(cloud.grid.shape)}
    with atomic_path(path, directory=True) as tmp:
        group = zarr.open_group(str(tmp), mode="w", zarr_format=3)
        group.attrs["tpkern"] = meta
        rows = max(min(CHUNK_ROWS, len(cloud)), 1)
        arr = group.create_array("points", shape=cloud.points.shape, dtype="float64",
                                 chunks=(rows, 3), fill_value=np.nan)
        arr[...] = cloud.points


def write_toolpath_store(path_data: ToolPath, path: Path) -> None:
    write_toolpath_store_blocks(path_data.summary(), [path_data], path)


def write_toolpath_store_blocks(summary: PathSummary, blocks: Iterable[ToolPath],
                                path: Path) -> None:
    """Write a tool-path store from consecutive blocks of ``summary.points`` points."""
    import zarr

    meta: dict[str, Any] = {"format": TOOLPATH_FORMAT, "version": FORMAT_VERSION, "units": "mm",
                            "angle_units": "deg", "z_reference": "tool tip",
                            "tool": dataclasses.asdict(summary.tool),
                            "spiral": dataclasses.asdict(summary.spiral),
                            "stats": summary.stats.as_dict()}
    with atomic_path(path, directory=True) as tmp:
        group = zarr.open_group(str(tmp), mode="w", zarr_format=3)
        group.attrs["tpkern"] = meta
        rows = max(min(CHUNK_ROWS, summary.points), 1)
        arrays = {name: group.create_array(name, shape=(summary.points,), dtype="float64",
                                           chunks=(rows,)) for name in TOOLPATH_COLUMNS}
        start = 0
        for part in blocks:
            stop = start + len(part)
            for name, values in part.columns().items():
                arrays[name][start:stop] = values
            start = stop
        if start != summary.points:
            raise CloudFormatError(f"{path}: got {start} tool-path points, expected "
                                   f"{summary.points}")


def read_toolpath_store(path: Path) -> ToolPath:
    group, meta = _open_group(path, TOOLPATH_FORMAT)
    columns = {name: _array(group, path, name, 1) for name in TOOLPATH_COLUMNS}
    lengths = {len(v) for v in columns.values()}
    if len(lengths) != 1:
        raise CloudFormatError(f"{path}: tool-path arrays differ in length {sorted(lengths)}")
    return ToolPath(**columns, tool=Tool(**meta.get("tool", {})),
                    spiral=Spiral(**meta.get("spiral", {})),
                    stats=RunStats.from_dict(meta.get("stats")))


def record_program(path: Path, record: dict) -> None:
    """Add to a tool-path store the record of a program written from it (dialect, options,
    predicted executed error); the latest program wins."""
    import zarr

    group, meta = _open_group(Path(path), TOOLPATH_FORMAT)
    meta = dict(meta)
    meta["program"] = record
    zarr.open_group(str(path), mode="r+").attrs["tpkern"] = meta


def recorded_program(path: Path) -> dict | None:
    """The record of the last program written from a tool-path store, or None."""
    _, meta = _open_group(Path(path), TOOLPATH_FORMAT)
    return meta.get("program")
