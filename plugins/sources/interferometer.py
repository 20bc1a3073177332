"""Interferometer height maps: ISO 5436-2 X3P (read and write), plain gridded .npy, and the
vendor formats surfalize reads (an optional extra).

X3P is a zip holding ``main.xml`` (axes, increments in metres, matrix size, the data link and
its MD5) and the binary point data, x running fastest; invalid points are NaN. tpkern reads
float (``F``/``D``) and integer (``I``/``L``, scaled by CZ's increment) data, converts metres
to mm, and checks both checksums. A gridded ``.npy`` is a 2-D array z[ny, nx] in mm whose
spacing (and origin) are given as options; NaN marks a dropout.
"""
from __future__ import annotations

import contextlib
import hashlib
import struct
import warnings
import xml.etree.ElementTree as ET
import zipfile
import zlib
from pathlib import Path
from typing import Optional

import numpy as np

from tpkern import hookimpl
from tpkern.errors import ChecksumWarning, CloudFormatError
from tpkern.io import iter_npy_rows, npy_header
from tpkern.io.atomic import atomic_path
from tpkern.plugin.sources import GridSource
from tpkern.types import Cloud, GridInfo

M_TO_MM = 1000.0
X3P_NAMESPACE = "http://www.opengps.eu/2008/ISO5436_2"
X3P_DTYPES = {"I": "<i2", "L": "<i4", "F": "<f4", "D": "<f8"}


def grid_cloud(z_mm: np.ndarray, origin, spacing, attrs) -> Cloud:
    """A gridded cloud from heights z[ny, nx] (mm), row-major, NaN kept as dropouts."""
    ny, nx = z_mm.shape
    x = origin[0] + spacing[0] * np.arange(nx)
    y = origin[1] + spacing[1] * np.arange(ny)
    gx, gy = np.meshgrid(x, y)
    points = np.column_stack([gx.ravel(), gy.ravel(), z_mm.ravel()])
    grid = GridInfo((float(origin[0]), float(origin[1])),
                    (float(spacing[0]), float(spacing[1])), (ny, nx))
    return Cloud(points, kind="grid", grid=grid, attrs=attrs)


def _child(node, tag: str, path: Path, where: str):
    for element in node.iter():
        if element.tag.rsplit("}", 1)[-1] == tag:
            return element
    raise CloudFormatError(f"{path}: main.xml lacks {where}/{tag}")


def _text(node, tag, path, where, cast=str):
    element = _child(node, tag, path, where)
    try:
        return cast((element.text or "").strip())
    except ValueError:
        raise CloudFormatError(f"{path}: main.xml {where}/{tag} = {element.text!r} is not a "
                               f"valid {cast.__name__}") from None


# what a damaged zip or member raises inside zipfile, zlib and numpy, beyond our own checks
DAMAGE = (zipfile.BadZipFile, zlib.error, EOFError, struct.error, NotImplementedError,
          RuntimeError, KeyError, UnicodeDecodeError, OverflowError, ValueError, TypeError)


@contextlib.contextmanager
def damaged(path: Path):
    """Any damage to the archive as one error that names the file."""
    try:
        yield
    except CloudFormatError:
        raise
    except DAMAGE as exc:
        raise CloudFormatError(f"{path}: a damaged X3P file ({type(exc).__name__}: {exc})"
                               ) from None


class X3PSource(GridSource):
    name = "x3p"
    description = "ISO 5436-2 X3P areal surface data (zip: main.xml + binary points)"
    suffixes = (".x3p",)
    magic = b"PK\x03\x04"
    url = "https://www.iso.org/standard/61261.html"
    can_write = True

    def open(self, path: Path, *, strict: bool = False) -> Cloud:
        """The height map. main.xml's own checksum (md5checksum.hex) may disagree where the
        point data verify against the MD5 main.xml states for them: a warning naming both
        sums, or with ``strict`` an error. Point data that do not verify are refused."""
        path = Path(path)
        with damaged(path), self._archive(path) as archive:
            h = self._header(archive, path, strict)
            raw = archive.read(h["link"])
            md5 = h["md5"]
            if md5 and hashlib.md5(raw).hexdigest().lower() != md5.lower():
                raise CloudFormatError(f"{path}: checksum mismatch: {h['link']} has MD5 "
                                       f"{hashlib.md5(raw).hexdigest()}, main.xml says {md5}")
            dtype, nx, ny = h["dtype"], h["nx"], h["ny"]
            if len(raw) != nx * ny * dtype.itemsize:
                raise CloudFormatError(f"{path}: {h['link']} holds {len(raw)} bytes, but "
                                       f"{nx} x {ny} {h['code']} values need "
                                       f"{nx * ny * dtype.itemsize}")
            z = np.frombuffer(raw, dtype=dtype).astype(np.float64).reshape(ny, nx)
            if h["code"] in "IL":
                z = z * (self._optional_float(h["axes"]["CZ"], "Increment") or 1.0)
                valid = self._optional_text(h["root"], "ValidPointsLink")
                valid = valid and self._member(valid, h["folder"], h["names"])
                if valid and valid in h["names"]:
                    bits = np.unpackbits(np.frombuffer(archive.read(valid), np.uint8),
                                         bitorder="little")[: nx * ny]
                    z = np.where(bits.reshape(ny, nx).astype(bool), z, np.nan)
        return grid_cloud(z * M_TO_MM, h["origin"], h["spacing"],
                          {"source": str(path), "format": "x3p"})

    # a source takes the options it names; the registry passes each only those (accepted())
    def open_rows(self, path: Path, *, rows: int = 256,  # type: ignore[override]
                  strict: bool = False):
        """Stream the height map in blocks of rows (float data; integer data reads whole)."""
        path = Path(path)
        with damaged(path), self._archive(path) as archive:
            h = self._header(archive, path, strict)
        if h["code"] in "IL":
            return None
        grid = GridInfo(h["origin"], h["spacing"], (h["ny"], h["nx"]))

        def blocks():
            digest = hashlib.md5()
            dtype, nx = h["dtype"], h["nx"]
            with damaged(path), self._archive(path) as archive, archive.open(h["link"]) as data:
                for start in range(0, h["ny"], rows):
                    count = min(rows, h["ny"] - start)
                    raw = data.read(count * nx * dtype.itemsize)
                    digest.update(raw)
                    if len(raw) != count * nx * dtype.itemsize:
                        raise CloudFormatError(f"{path}: {h['link']} ends at row {start}; "
                                               f"main.xml announces {h['ny']} rows")
                    yield np.frombuffer(raw, dtype=dtype).astype(np.float64).reshape(
                        count, nx) * M_TO_MM
            if h["md5"] and digest.hexdigest().lower() != h["md5"].lower():
                raise CloudFormatError(f"{path}: checksum mismatch: {h['link']} has MD5 "
                                       f"{digest.hexdigest()}, main.xml says {h['md5']}")

        return grid, blocks(), {"source": str(path), "format": "x3p"}

    @staticmethod
    def _archive(path: Path) -> zipfile.ZipFile:
        try:
            return zipfile.ZipFile(path)
        except (zipfile.BadZipFile, OSError) as exc:
            raise CloudFormatError(f"{path}: not an X3P file (bad zip: {exc})") from None

    def _header(self, archive, path: Path, strict: bool = False) -> dict:
        """main.xml checked and read: the grid, the data type and where the data lie."""
        names = archive.namelist()
        main_name = self._main_xml(names, path)
        folder = main_name[:-len("main.xml")]  # "" in the standard's layout
        xml_bytes = archive.read(main_name)
        mismatch = self._main_checksum_mismatch(archive, names, xml_bytes, folder)
        try:
            root = ET.fromstring(xml_bytes)
        except ET.ParseError as exc:
            raise CloudFormatError(f"{path}: main.xml is not valid XML ({exc})") from None
        if mismatch:
            self._judge_main_checksum(path, mismatch, self._optional_text(
                root, "MD5ChecksumPointData"), strict)
        feature = _text(root, "FeatureType", path, "Record1")
        if feature != "SUR":
            raise CloudFormatError(f"{path}: Record1/FeatureType is {feature!r}; tpkern "
                                   "reads areal surfaces (SUR)")
        axes = {a: _child(root, a, path, "Record1/Axes") for a in ("CX", "CY", "CZ")}
        for a in ("CX", "CY"):
            if _text(axes[a], "AxisType", path, f"Axes/{a}") != "I":
                raise CloudFormatError(f"{path}: Axes/{a}/AxisType is not 'I' (incremental):"
                                       " only regular grids are read")
        dx = _text(axes["CX"], "Increment", path, "Axes/CX", float)
        dy = _text(axes["CY"], "Increment", path, "Axes/CY", float)
        x0 = self._optional_float(axes["CX"], "Offset")
        y0 = self._optional_float(axes["CY"], "Offset")
        dtype_code = _text(axes["CZ"], "DataType", path, "Axes/CZ")
        if dtype_code not in X3P_DTYPES:
            raise CloudFormatError(f"{path}: Axes/CZ/DataType {dtype_code!r} unknown; "
                                   f"expected one of {', '.join(X3P_DTYPES)}")
        nx = _text(root, "SizeX", path, "Record3/MatrixDimension", int)
        ny = _text(root, "SizeY", path, "Record3/MatrixDimension", int)
        nz = _text(root, "SizeZ", path, "Record3/MatrixDimension", int)
        if nx < 1 or ny < 1 or nz != 1:
            raise CloudFormatError(f"{path}: MatrixDimension {nx} x {ny} x {nz} is not a "
                                   "single height map")
        link = self._member(_text(root, "PointDataLink", path, "Record3/DataLink"), folder,
                            names)
        if link not in names:
            raise CloudFormatError(f"{path}: point data {link!r} named in main.xml is "
                                   "missing from the archive")
        return {"names": names, "root": root, "axes": axes, "code": dtype_code, "folder": folder,
                "dtype": np.dtype(X3P_DTYPES[dtype_code]), "nx": nx, "ny": ny, "link": link,
                "md5": self._optional_text(root, "MD5ChecksumPointData"),
                "origin": (x0 * M_TO_MM, y0 * M_TO_MM), "spacing": (dx * M_TO_MM, dy * M_TO_MM)}

    @staticmethod
    def _main_xml(names, path: Path) -> str:
        """main.xml at the archive's root (the standard's layout) or inside one folder (what
        zipping a folder gives); macOS's resource forks (__MACOSX/, ._*) are not it."""
        found = [n for n in names if n.rsplit("/", 1)[-1] == "main.xml"
                 and not n.startswith("__MACOSX/") and "/._" not in "/" + n]
        if "main.xml" in found:
            return "main.xml"
        if len(found) == 1:
            return found[0]
        if not found:
            raise CloudFormatError(f"{path}: main.xml is missing from the X3P archive")
        raise CloudFormatError(f"{path}: the X3P archive holds {len(found)} main.xml files "
                               f"({', '.join(found)}); expected one")

    @staticmethod
    def _member(link: str, folder: str, names) -> str:
        """An archive member main.xml names: beside main.xml's folder first, as written."""
        link = link.lstrip("/").replace("\\", "/")
        return folder + link if folder + link in names else link

    @classmethod
    def _main_checksum_mismatch(cls, archive, names, xml_bytes, folder=""):
        """(main.xml's MD5, md5checksum.hex's) where they differ, else None."""
        name = cls._member("md5checksum.hex", folder, names)
        if name not in names:
            return None
        stated = archive.read(name).decode("ascii", "replace").split()[:1]
        actual = hashlib.md5(xml_bytes).hexdigest()
        if stated and stated[0].lower() != actual:
            return actual, stated[0]
        return None

    @staticmethod
    def _judge_main_checksum(path, mismatch, data_md5, strict: bool) -> None:
        """main.xml edited after its checksum was written: read with a warning when the point
        data carry their own MD5 (checked when they are read), refuse otherwise or if strict."""
        actual, stated = mismatch
        text = (f"{path}: checksum mismatch: main.xml has MD5 {actual}, md5checksum.hex says "
                f"{stated}")
        if strict:
            raise CloudFormatError(text + " (strict: refused)")
        if not data_md5:
            raise CloudFormatError(text + "; the point data state no MD5 of their own to "
                                   "verify them by")
        warnings.warn(ChecksumWarning(text + "; main.xml was changed after its checksum was "
                                      "written, the point data are checked against the MD5 "
                                      "main.xml states for them"), stacklevel=3)

    @staticmethod
    def _optional_text(node, tag) -> Optional[str]:
        for element in node.iter():
            if element.tag.rsplit("}", 1)[-1] == tag:
                return (element.text or "").strip()
        return None

    @classmethod
    def _optional_float(cls, node, tag) -> float:
        text = cls._optional_text(node, tag)
        return float(text) if text else 0.0

    def write(self, cloud: Cloud, path: Path) -> None:
        if cloud.kind != "grid" or cloud.grid is None:
            raise CloudFormatError(f"{path}: X3P holds gridded height maps; this cloud is "
                                   f"{cloud.kind}")
        ny, nx = cloud.grid.shape
        if len(cloud) != nx * ny:
            raise CloudFormatError(f"{path}: the grid is {ny} x {nx} but the cloud has "
                                   f"{len(cloud)} points")
        z_m = (cloud.points[:, 2] / M_TO_MM).astype("<f8")
        raw = z_m.tobytes()
        (x0, y0), (dx, dy) = cloud.grid.origin, cloud.grid.spacing
        main = _MAIN_XML.format(
            ns=X3P_NAMESPACE, dx=repr(float(dx / M_TO_MM)), dy=repr(float(dy / M_TO_MM)),
            x0=repr(float(x0 / M_TO_MM)), y0=repr(float(y0 / M_TO_MM)), nx=nx, ny=ny,
            md5=hashlib.md5(raw).hexdigest(), comment=str(cloud.attrs.get("source", "")),
        ).encode("utf-8")
        with atomic_path(path) as tmp:
            with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as archive:
                archive.writestr("main.xml", main)
                archive.writestr("bindata/data.bin", raw)
                archive.writestr("md5checksum.hex", f"{hashlib.md5(main).hexdigest()} *main.xml\n")


_MAIN_XML = """<?xml version="1.0" encoding="UTF-8" standalone="no" ?>
<p:ISO5436_2 xmlns:p="{ns}">
  <Record1>
    <Revision>ISO5436 - 2000</Revision>
    <FeatureType>SUR</FeatureType>
    <Axes>
      <CX><AxisType>I</AxisType><DataType>D</DataType><Increment>{dx}</Increment><Offset>{x0}</Offset></CX>
      <CY><AxisType>I</AxisType><DataType>D</DataType><Increment>{dy}</Increment><Offset>{y0}</Offset></CY>
      <CZ><AxisType>A</AxisType><DataType>D</DataType></CZ>
    </Axes>
  </Record1>
  <Record2>
    <Instrument><Manufacturer>tpkern</Manufacturer><Model>tpkern</Model><Serial>0</Serial><Version>1</Version></Instrument>
    <Comment>{comment}</Comment>
  </Record2>
  <Record3>
    <MatrixDimension><SizeX>{nx}</SizeX><SizeY>{ny}</SizeY><SizeZ>1</SizeZ></MatrixDimension>
    <DataLink><PointDataLink>bindata/data.bin</PointDataLink><MD5ChecksumPointData>{md5}</MD5ChecksumPointData></DataLink>
  </Record3>
  <Record4><ChecksumFile>md5checksum.hex</ChecksumFile></Record4>
</p:ISO5436_2>
"""


class GriddedNpySource(GridSource):
    """A 2-D .npy height map z[ny, nx] in mm; the spacing must be given."""

    name = "npy-grid"
    description = "2-D .npy height map z[ny, nx] in mm (give --spacing; NaN = dropout)"
    suffixes = (".npy",)

    def guess_can_open(self, path: Path) -> bool:
        path = Path(path)
        if path.suffix.lower() != ".npy" or not path.is_file():
            return False
        try:
            with open(path, "rb") as f:
                version = np.lib.format.read_magic(f)
                shape = (np.lib.format.read_array_header_1_0(f) if version == (1, 0)
                         else np.lib.format.read_array_header_2_0(f))[0]
        except (ValueError, OSError, EOFError):
            return False
        return len(shape) == 2 and shape[1] != 3

    def open(self, path: Path, *, spacing: Optional[float] = None,
             origin: Optional[tuple[float, float]] = None) -> Cloud:
        path = Path(path)
        if spacing is None or not spacing > 0:
            raise CloudFormatError(f"{path}: a gridded .npy needs its spacing in mm (--spacing)")
        try:
            z = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise CloudFormatError(f"{path}: not a readable .npy file ({exc})") from None
        if z.ndim != 2:
            raise CloudFormatError(f"{path}: array has shape {z.shape}, expected z[ny, nx]")
        ny, nx = z.shape
        if origin is None:  # centred on the spindle axis
            origin = (-(nx - 1) / 2 * spacing, -(ny - 1) / 2 * spacing)
        return grid_cloud(np.asarray(z, float), origin, (spacing, spacing),
                          {"source": str(path), "format": "npy-grid"})

    def open_rows(self, path: Path, *,  # type: ignore[override]  # (see X3PSource's)
                  spacing: Optional[float] = None,
                  origin: Optional[tuple[float, float]] = None, rows: int = 256):
        """Stream the height map a block of rows at a time (plain reads, no memory map)."""
        path = Path(path)
        if spacing is None or not spacing > 0:
            raise CloudFormatError(f"{path}: a gridded .npy needs its spacing in mm (--spacing)")
        shape = npy_header(path)[0]
        if len(shape) != 2:
            raise CloudFormatError(f"{path}: array has shape {shape}, expected z[ny, nx]")
        ny, nx = shape
        if origin is None:
            origin = (-(nx - 1) / 2 * spacing, -(ny - 1) / 2 * spacing)
        grid = GridInfo((float(origin[0]), float(origin[1])), (float(spacing), float(spacing)),
                        (ny, nx))
        return grid, iter_npy_rows(path, rows), {"source": str(path), "format": "npy-grid"}




# Formats surfalize reads that tpkern does not read itself (it reads .x3p and .xyz already);
# checked with surfalize 0.19.2. Writing is left to surfalize.
VENDOR_SUFFIXES = (".sur", ".plu", ".plux", ".dat", ".datx", ".opd", ".vk3", ".vk4", ".vk6",
                   ".vk7", ".sdf", ".al3d", ".nms", ".zmg", ".zon", ".os3d", ".lext", ".gwy",
                   ".tmd", ".sflz", ".hdat", ".fits", ".oir", ".poir")
UM_TO_MM = 1e-3


class VendorSource(GridSource):
    """Interferometer and microscope vendor files through the optional surfalize package."""

    name = "vendor"
    description = ("vendor height maps via surfalize (Zygo .dat/.datx, .opd, Digital Surf .sur, "
                   "Sensofar .plu/.plux, Keyence .vk4/6/7, .sdf, .al3d, ...); pip install "
                   "'tpkern[vendor]'")
    suffixes = VENDOR_SUFFIXES

    def open(self, path: Path) -> Cloud:
        path = Path(path)
        try:
            from surfalize import Surface
        except ImportError:
            raise CloudFormatError(f"{path}: reading {path.suffix} files needs the surfalize "
                                   "package: pip install 'tpkern[vendor]'") from None
        try:
            surface = Surface.load(str(path))
        except Exception as exc:  # surfalize raises many kinds on a broken file
            raise CloudFormatError(f"{path}: surfalize cannot read it "
                                   f"({exc.__class__.__name__}: {exc})") from None
        z_um = np.asarray(surface.data, dtype=np.float64)
        if getattr(surface, "mask", None) is not None and np.shape(surface.mask) == z_um.shape:
            z_um = np.where(np.asarray(surface.mask, bool), z_um, np.nan)
        dx, dy = float(surface.step_x) * UM_TO_MM, float(surface.step_y) * UM_TO_MM
        return grid_cloud(z_um * UM_TO_MM, (0.0, 0.0), (dx, dy),
                          {"source": str(path), "format": f"vendor {path.suffix}"})


@hookimpl
def register_grid_sources():
    return [X3PSource, GriddedNpySource, VendorSource]
