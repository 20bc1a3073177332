"""On-machine spiral probe scans: rows (rho, theta, z) or (x, y, z) in scan order.

CSV (a header ``rho,theta,z`` or ``x,y,z``; theta in degrees) or ``.npy`` (N, 3) with the
columns named by the ``columns`` option. The points keep their scan order (kind "spiral"),
so the scan's turn structure gives its own triangulation (``--normals scan-triangulation``
in ``tpkern toolpath``). With ``resample=h`` the scan is instead interpolated onto a
Cartesian grid of spacing h by local quadratic fits (then use ``--neighbours 13``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from tpkern import hookimpl
from tpkern.errors import CloudFormatError
from tpkern.io import read_ascii_rows, read_npy_rows
from tpkern.io.resample import resample_to_grid
from tpkern.plugin.sources import GridSource
from tpkern.types import Cloud

COLUMNS = ("auto", "xyz", "rtz")


def _header(path: Path) -> list[str]:
    with open(path, errors="replace") as f:
        for line in f:
            stripped = line.strip()
            if stripped and not stripped.startswith("#"):
                return [c.strip().lower() for c in stripped.replace(";", ",").split(",")]
    return []


class SpiralProbeSource(GridSource):
    name = "spiral-probe"
    description = "spiral probe scan, rows rho,theta(deg),z or x,y,z in scan order"
    suffixes = (".csv", ".npy")

    def guess_can_open(self, path: Path) -> bool:
        path = Path(path)
        return (path.suffix.lower() == ".csv" and path.is_file()
                and _header(path)[:2] == ["rho", "theta"])

    def open(self, path: Path, *, columns: str = "auto",
             resample: Optional[float] = None) -> Cloud:
        path = Path(path)
        if columns not in COLUMNS:
            raise CloudFormatError(f"{path}: columns must be one of {COLUMNS}, got {columns!r}")
        if path.suffix.lower() == ".npy":
            rows = read_npy_rows(path)
            polar = columns == "rtz"
        else:
            header = _header(path)
            polar = columns == "rtz" or (columns == "auto" and header[:2] == ["rho", "theta"])
            rows = read_ascii_rows(path)
        if polar:
            theta = np.deg2rad(rows[:, 1])
            rows = np.column_stack([rows[:, 0] * np.cos(theta), rows[:, 0] * np.sin(theta),
                                    rows[:, 2]])
        finite = np.isfinite(rows).all(axis=1)
        cloud = Cloud(rows, kind="spiral", attrs={"source": str(path), "format": "spiral-probe"})
        if resample is not None:
            if not resample > 0:
                raise CloudFormatError(f"{path}: resample spacing must be > 0 mm, got {resample}")
            cloud = resample_to_grid(rows[finite], resample)
            cloud.attrs["source"] = str(path)
        return cloud


@hookimpl
def register_grid_sources():
    return [SpiralProbeSource]
