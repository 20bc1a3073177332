"""tpkern ingest and tpkern plugins: reading measurement files, listing what is installed."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from tpkern.io.ingest import ingest_file
from tpkern.io.placement import Placement
from tpkern.plugin.registry import get_registry

from ._common import handle_errors, progress_bar
from .options import ApertureOpt, CenterOpt, FlipZOpt, SourceOpt, UnitsOpt
from .summary import say


def ingest(
    src: Annotated[Path, typer.Argument(help="Measurement or CAD file (X3P, gridded .npy, ...).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Cloud to write: .zarr (or .npy, "
                                      ".xyz, .csv, .txt, or .x3p for gridded clouds).")],
    source: SourceOpt = None,
    spacing: Annotated[Optional[float], typer.Option(
        help="Grid spacing, mm, for sources that need it (gridded .npy).")] = None,
    columns: Annotated[Optional[str], typer.Option(
        help="Spiral probe: the columns, xyz or rtz (rho, theta in deg, z); default from the "
             "header.")] = None,
    resample: Annotated[Optional[float], typer.Option(
        help="Spiral probe: resample the scan onto a Cartesian grid of this spacing, mm (then "
             "use --neighbours 13 for the tool path).")] = None,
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
    strict: Annotated[bool, typer.Option(
        help="Refuse a file whose own checksum disagrees even where its data verify (an X3P "
             "whose main.xml was edited after md5checksum.hex: read with a warning "
             "otherwise).")] = False,
) -> None:
    """Read a measurement with a grid source and store it as a tpkern cloud.

    With --chunked the input is streamed into a chunked .zarr store, so that a measurement
    larger than memory can go to `tpkern toolpath` tile by tile.

    Example: tpkern ingest scan.x3p -o scan.zarr --chunked
    """
    with handle_errors(), progress_bar(not chunked) as progress:
        done = ingest_file(src, out, source=source, chunked=chunked,
                           placement=Placement(center, aperture, flip_z, units), chunk=chunk,
                           bin_points=bin_points, progress=progress, spacing=spacing,
                           columns=columns, resample=resample, strict=strict or None)
    if done["placement"]:
        say(done["placement"])
    if chunked:
        say(f"wrote {done['points']:,} points to {out} as a {done['layout']} store"
            + ("" if done["streamed"] else " (the source was read whole)"))
    else:
        say(f"read {done['points']:,} points ({done['dropouts']:,} dropouts) as "
            f"{done['kind']}; wrote {out}")


def plugins() -> None:
    """List the installed grid sources and NC dialects, with their package and version; a
    plugin that failed to load with what failed and the mend, and deprecated imports.

    Write a new one with `tpkern plugin new dialect NAME -o DIR` (or `source`)."""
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
    console = Console(width=160)
    console.print(table)
    for name, why in sorted(registry.failures.items()):
        console.print(f"skipped plugin {name!r}: {escape(why)}", highlight=False)
    for name, messages in sorted(registry.deprecations.items()):
        for message in dict.fromkeys(messages):
            console.print(f"plugin {name!r} uses a deprecated import: {escape(message)}",
                          highlight=False)
