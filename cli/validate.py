"""tpkern validate: the seed paper's Tables 2 and 3, recomputed beside its figures."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from tpkern.paper.validation import validate_tables

from ._common import handle_errors, progress_bar, start_backend
from .options import ArchOpt


def validate(
    points: Annotated[float, typer.Option(
        help="Cloud size N (disc of radius 12 mm, h = sqrt(144 pi / N)). The paper's sizes: "
             "2.5e5, 1e6, 4e6, 16e6 (Table 2 is at 4e6).")] = 2.5e5,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
    arch: ArchOpt = None,
    all_tables: Annotated[bool, typer.Option(
        "--all", help="Recompute Tables 1-5, Figs. 6, 9, 10 and the noise study at the "
             "paper's sizes into a Markdown report with PNG figures (about 15 min on 2 "
             "cores).")] = False,
    quick: Annotated[bool, typer.Option(
        help="With --all: small clouds, for a check in a minute.")] = False,
    out: Annotated[Path, typer.Option("-o", "--out",
                                      help="Folder of the --all report.")] = Path("docs"),
) -> None:
    """Recompute the seed paper's Tables 2 and 3 beside its figures.

    Table 2: z0, alpha = 2/5/10 deg, rho >= 0.5 mm; Table 3: z1, b = 3/1/0.1; linear
    interpolation, r_T = 1 mm, feed 0.01 mm/rev, 1 deg steps.

    Errors are |Z - exact| over the whole spiral in nm; the paper's figures are shown where it
    gives them for that N.
    """
    if all_tables:
        from tpkern.paper.report import write_report

        with handle_errors():
            start_backend(arch)
            with progress_bar(False) as progress:
                report = write_report(out, quick=quick, progress=progress)
        typer.echo(f"wrote {report}")
        return
    with handle_errors():
        start_backend(arch)
        with progress_bar(as_json) as progress:
            rows = validate_tables(points, progress=progress)
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    table = Table(title=f"tpkern vs seed paper, linear, N = {points:g} (disc of 12 mm)")
    for col in ("surface", "param", "e_max nm", "e_mean nm", "sigma nm", "paper e_max",
                "paper e_mean", "paper sigma"):
        table.add_column(col, justify="right")
    for r in rows:
        label = "alpha" if r["surface"] == "z0" else "b"
        paper = r["paper"] or {}
        table.add_row(r["surface"], f"{label}={r['parameter']:g}", f"{r['e_max']:.4f}",
                      f"{r['e_mean']:.4f}", f"{r['sigma']:.4f}",
                      *(f"{paper[k]:.4f}" if k in paper else "-"
                        for k in ("e_max", "e_mean", "sigma")))
    Console(width=120).print(table)  # the eight columns need more than 80
