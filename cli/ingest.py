"""tpkern ingest and tpkern plugins: reading measurement files, listing what is installed."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from tpkern.registry import get_registry

from ._common import (ApertureOpt, CenterOpt, FlipZOpt, UnitsOpt, err_console, handle_errors,
                      load_cloud, placed, progress_bar, save_cloud)


def ingest(
    src: Annotated[Path, typer.Argument(help="Measurement or CAD file (X3P, gridded .npy, ...).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Cloud to write: .zarr (or .npy, "
                                      ".xyz, .csv, .txt, or .x3p for gridded clouds).")],
    source: Annotated[Optional[str], typer.Option(
        help="Grid source to read with; default: guessed from the file.")] = None,
    spacing: Annotated[Optional[float], typer.Option(
        help="Grid spacing, mm, for sources that need it (gridded .npy).")] = None,
    columns: Annotated[Optional[str], typer.Option(
        help="Spiral probe: the columns, xyz or rtz (rho, theta in deg, z); default from the "
             "header.")] = None,
    resample: Annotated[Optional[float], typer.Option(
        help="Spiral probe: resample the scan onto a Cartesian grid of this spacing, mm (then "
             "use --neighbors 13 for the tool path).")] = None,
    chunked: Annotated[bool, typer.Option(
        help="Write a chunked store for tiled processing, streaming the input (.npy rows "
             "and ASCII lines in blocks, X3P rows): grids become a height map, point lists "
             "XY bins.")] = False,
    chunk: Annotated[int, typer.Option(
        help="Height-map chunk side, nodes (--chunked).")] = 1024,
    bin_points: Annotated[int, typer.Option(
        help="Points per XY bin of a scattered cloud (--chunked).")] = 65536,
    center: CenterOpt = None, aperture: ApertureOpt = None, flip_z: FlipZOpt = False,
    units: UnitsOpt = None,
) -> None:
    """Read a measurement with a grid source and store it as a tpkern cloud.

    With --chunked the input is streamed into a chunked .zarr store, so that a measurement
    larger than memory can go to `tpkern toolpath` tile by tile.

    Example: tpkern ingest scan.x3p -o scan.zarr --chunked
    """
    if chunked:
        from tpkern.ingest import ingest_chunked

        with handle_errors():
            if columns or resample or center or aperture or flip_z or units:
                raise ValueError("--chunked streams grids and point lists; --columns, "
                                 "--resample and the placement options need a whole-file "
                                 "ingest")
            with progress_bar(False) as progress:
                done = ingest_chunked(src, out, source=source, chunk=chunk,
                                      bin_points=bin_points, progress=progress,
                                      spacing=spacing)
        err_console.print(f"wrote {done['points']:,} points to {out} as a "
                          f"{done['layout']} store"
                          + ("" if done["streamed"] else " (the source was read whole)"),
                          highlight=False)
        return
    with handle_errors():
        cloud = placed(load_cloud(src, source, spacing=spacing, columns=columns,
                                  resample=resample), center, aperture, flip_z, units)
        save_cloud(cloud, out)  # the placement rides in the cloud's attributes
    dropouts = int((~np.isfinite(cloud.points).all(axis=1)).sum())
    err_console.print(f"read {len(cloud):,} points ({dropouts:,} dropouts) as {cloud.kind}; "
                      f"wrote {out}", highlight=False)


def plugins() -> None:
    """List the installed grid sources and NC dialects, with their package and version."""
    registry = get_registry()
    table = Table(title="tpkern plugins")
    for col in ("kind", "name", "package", "version", "reads / writes", "description"):
        table.add_column(col)
    for name, entry in sorted(registry.sources.items()):
        table.add_row("grid source", name, entry.package, entry.version,
                      " ".join(entry.cls.suffixes), escape(entry.cls.description))
    for name, entry in sorted(registry.dialects.items()):
        table.add_row("NC dialect", name, entry.package, entry.version, entry.cls.suffix,
                      escape(entry.cls.description))
    Console(width=160).print(table)
