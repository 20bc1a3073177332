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

from ._common import err_console, handle_errors, load_cloud, save_cloud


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
) -> None:
    """Read a measurement with a grid source and store it as a tpkern cloud.

    Example: tpkern ingest scan.x3p -o scan.zarr
    """
    with handle_errors():
        cloud = load_cloud(src, source, spacing=spacing, columns=columns, resample=resample)
        save_cloud(cloud, out)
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
