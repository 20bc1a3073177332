"""Points exported from CAD: XYZ ASCII, PLY and STL vertices, and analytic surface files.

PLY (through ``plyfile``) and STL (through ``numpy-stl``) carry no units, so ``units`` says
which they are in (mm by default; um, m and in are converted). STL repeats each vertex in every
facet it belongs to: the vertices are made unique. A surface definition file (TOML) names an
analytic surface and how to sample it -- the seed paper's preprocessing step::

    units = "mm"
    [surface]
    type = "asphere"          # z0, z1, sphere, asphere or xypoly
    radius = -50.0            # per type: see `tpkern surface --help`
    conic = -1.0
    a4 = 1e-6
    [sampling]
    grid = "cartesian"        # cartesian, halton or spiral
    aperture = 12.0           # mm
    spacing = 0.01            # mm; or points = 1e6
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import numpy as np

from tpkern import hookimpl
from tpkern.errors import CloudFormatError, TpkernError
from tpkern.io import read_ascii_rows, read_cloud
from tpkern.plugin.sources import GridSource
from tpkern.surfaces.examples import make_surface, sample_cloud
from tpkern.types import Cloud

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python < 3.11
    import tomli as tomllib

UNITS_TO_MM = {"mm": 1.0, "um": 1e-3, "µm": 1e-3, "m": 1e3, "in": 25.4}


def to_mm(path: Path, units: str) -> float:
    if units not in UNITS_TO_MM:
        raise CloudFormatError(f"{path}: unknown units {units!r}; use one of "
                               f"{', '.join(UNITS_TO_MM)}")
    return UNITS_TO_MM[units]


def optional_package(module: str, distribution: str, what: str):
    """Import a package of the ``cad`` extra, or say how to install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise TpkernError(f"reading {what} needs the {distribution} package: "
                          "pip install 'tpkern[cad]'") from None


class XYZSource(GridSource):
    name = "xyz"
    description = "ASCII x y z rows in mm (CAD point export; # comments, a header allowed)"
    suffixes = (".xyz", ".asc")

    def open(self, path: Path) -> Cloud:
        path = Path(path)
        if path.suffix.lower() == ".asc":  # the core reader knows .xyz/.txt; .asc is the same
            return Cloud(read_ascii_rows(path), attrs={"source": str(path)})
        return read_cloud(path)


class PLYSource(GridSource):
    name = "ply"
    description = "PLY vertices (ASCII or binary), units by option"
    suffixes = (".ply",)
    magic = b"ply"

    def open(self, path: Path, *, units: str = "mm") -> Cloud:
        path = Path(path)
        scale = to_mm(path, units)
        plyfile = optional_package("plyfile", "plyfile", "PLY")
        try:
            # not memory-mapped: a binary element with no properties (zero bytes a row) made
            # numpy's memmap divide by zero and kill the process (found by the fuzzing)
            vertex = plyfile.PlyData.read(str(path), mmap=False)["vertex"]
            points = np.column_stack([vertex[a] for a in ("x", "y", "z")]).astype(np.float64)
        except (KeyError, ValueError) as exc:
            raise CloudFormatError(f"{path}: no vertex element with x, y, z ({exc})") from None
        except Exception as exc:  # plyfile raises its own PlyParseError and friends
            raise CloudFormatError(f"{path}: not a readable PLY file ({exc})") from None
        if len(points) == 0:
            raise CloudFormatError(f"{path}: no vertices (empty file)")
        return Cloud(points * scale, attrs={"source": str(path), "format": "ply"})


class STLSource(GridSource):
    name = "stl"
    description = "STL mesh vertices, made unique (ASCII or binary), units by option"
    suffixes = (".stl",)

    def open(self, path: Path, *, units: str = "mm") -> Cloud:
        path = Path(path)
        scale = to_mm(path, units)
        stl_mesh = optional_package("stl.mesh", "numpy-stl", "STL")
        try:
            vectors = stl_mesh.Mesh.from_file(str(path)).vectors
        except Exception as exc:  # numpy-stl raises assorted errors on bad files
            raise CloudFormatError(f"{path}: not a readable STL file ({exc})") from None
        if vectors.size == 0:
            raise CloudFormatError(f"{path}: no facets (empty file)")
        points = np.unique(vectors.reshape(-1, 3).astype(np.float64), axis=0)
        return Cloud(points * scale, attrs={"source": str(path), "format": "stl"})


class SurfaceDefinitionSource(GridSource):
    name = "surface-toml"
    description = "analytic surface definition (TOML) sampled to a cloud"
    suffixes = (".toml",)

    def open(self, path: Path, *, spacing: Optional[float] = None,
             points: Optional[float] = None) -> Cloud:
        path = Path(path)
        try:
            spec = tomllib.loads(path.read_bytes().decode("utf-8"))
        except UnicodeDecodeError as exc:  # TOML is UTF-8 by its specification
            raise CloudFormatError(f"{path}: not UTF-8 text, as TOML must be (byte "
                                   f"{exc.start})") from None
        except tomllib.TOMLDecodeError as exc:
            raise CloudFormatError(f"{path}: not valid TOML ({exc})") from None
        scale = to_mm(path, str(spec.get("units", "mm")))
        if scale != 1.0:
            raise CloudFormatError(f"{path}: surface definitions are read in mm; got units "
                                   f"{spec['units']!r}")
        surface = dict(spec.get("surface", {}))
        kind = surface.pop("type", None)
        if kind is None:
            raise CloudFormatError(f"{path}: [surface] lacks 'type'")
        sampling = dict(spec.get("sampling", {}))
        try:
            shape = make_surface(str(kind), {k: str(v) for k, v in surface.items()})
            return sample_cloud(shape, grid=sampling.get("grid", "cartesian"),
                                aperture=float(sampling.get("aperture", 12.0)),
                                n_points=points or sampling.get("points"),
                                spacing=spacing or sampling.get("spacing"),
                                dr=float(sampling.get("dr", 0.0087)),
                                ds=float(sampling.get("ds", 0.0087)))
        except TpkernError as exc:
            raise CloudFormatError(f"{path}: {exc}") from None


@hookimpl
def register_grid_sources():
    return [XYZSource, PLYSource, STLSource, SurfaceDefinitionSource]
