"""The FTS table on disk: the base program, the offsets as CSV and zarr, their metadata.

A folder, written under a temporary name and renamed when complete:

- ``base<suffix>``: the rotationally symmetric base as an X-Z program of the dialect (the
  spiral's C and X, Z a function of X alone);
- ``fts_table.csv``: ``#`` lines of metadata (``# key: value``, the JSON's), a header
  ``r_mm,base_mm,<theta_0>,<theta_1>,...`` (theta in degrees), then one row per ring: its
  radius, its base and its offsets dz (mm);
- ``fts_table.zarr``: arrays ``r_mm`` (n_r), ``theta_deg`` (N_theta), ``base_mm`` (n_r),
  ``dz_mm`` (n_r, N_theta), the metadata in the group's attributes under ``tpkern``;
- ``fts.json``: the metadata, the servo report and the reconstruction check;
- ``fts_table.png``: the table as an image.

:func:`read_fts_table` reads the table back from either file (a shop's servo software may
take the CSV), refusing a format version newer than it reads.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import CloudFormatError
from ..io.atomic import atomic_path
from ..io.files import write_fixed
from .table import FtsTable

FTS_FORMAT = "tpkern.fts-table"
# written by mistake from the package reshape (2026-12-22) to 0.2.0 for FTS_FORMAT; read as it
LEGACY_FORMATS = ("tpkern.fts.table-table",)
FTS_VERSION = 1
INTERPOLATION = ("4-point Lagrange cubic in r and in theta (tensor product); periodic in "
                 "theta; ring -i is ring i turned by 180 deg; one-sided at the outermost ring")


def table_metadata(table: FtsTable, base_program: str, dialect: str, options) -> dict:
    """What a reader needs to play the table: grid, units, angle convention, base."""
    return {
        "format": FTS_FORMAT, "version": FTS_VERSION, "written_by": f"tpkern {__version__}",
        "units": {"r": "mm", "theta": "deg", "dz": "mm", "base": "mm"},
        "rings": len(table.base), "radial_step_mm": table.radial_step,
        "n_theta": table.n_theta, "theta_step_deg": 360.0 / table.n_theta,
        "theta_zero": "the workpiece's +x axis",
        "theta_direction": "counter-clockwise seen from +z (from the tool); the point at "
                           "theta is under the tool at spindle angle C = -theta",
        "spindle_direction": "C grows along the base program" if table.spiral.direction > 0
                             else "C falls along the base program",
        "machine_c": f"the program's C is c_sign * C with c_sign = {options.c_sign}",
        "dz": "tool-center height offset, added to the base program's Z (the same for the "
              "tool tip); dz > 0 moves the tool away from the workpiece",
        "interpolation": INTERPOLATION,
        "base": "the mean of the tool-center height over each ring; between rings the same "
                "cubic as the table's in r",
        "base_program": base_program, "dialect": dialect,
        "z_reference": options.z_reference, "tool_radius_mm": table.tool.radius,
        "rake_angle_deg": table.tool.rake_angle, "feed_mm": table.spiral.feed,
        "r_out_mm": table.spiral.r_out,
    }


def write_fts_folder(out: Path, table: FtsTable, base_path, writer, options,
                     report: dict, two_axis=None) -> dict:
    """Write the folder ``out`` (see the module); returns the metadata it wrote. With
    ``two_axis`` (an X-Z profile and its spindle) the base program is X-Z."""
    import zarr

    from ..io.nc import write_program
    from ..plots import plot_fts_table

    base_name = f"base{writer.suffix}"
    meta = table_metadata(table, base_name, writer.name, options)
    with atomic_path(out, directory=True) as tmp:
        tmp.mkdir()
        if two_axis is None:
            write_program(base_path, writer, tmp / base_name, options)
        else:
            profile, spindle = two_axis
            with open(tmp / base_name, "w", newline="\n") as stream:
                writer.write_two_axis(profile, base_path.summary(), spindle, stream,
                                      options=options)
        _write_csv(tmp / "fts_table.csv", table, meta)
        group = zarr.open_group(str(tmp / "fts_table.zarr"), mode="w", zarr_format=3)
        group.attrs["tpkern"] = meta
        for name, values in (("r_mm", table.radii), ("theta_deg", table.theta_deg),
                             ("base_mm", table.base), ("dz_mm", table.dz)):
            group.create_array(name, shape=values.shape, dtype="float64")[...] = values
        (tmp / "fts.json").write_text(json.dumps({**meta, **report}, indent=2) + "\n")
        plot_fts_table(table, tmp / "fts_table.png")
    return meta


def _write_csv(path: Path, table: FtsTable, meta: dict) -> None:
    comments = [f"# {key}: {json.dumps(value)}" for key, value in meta.items()]
    header = ",".join(["r_mm", "base_mm"] + [f"{t:.6f}" for t in table.theta_deg])
    rows = np.column_stack([table.radii, table.base, table.dz])
    with open(path, "w", encoding="utf-8") as stream:
        stream.write("\n".join(comments) + "\n" + header + "\n")
        write_fixed(stream, rows, decimals=10)



def read_fts_table(path: Path) -> dict:
    """The table from ``fts_table.zarr`` or ``fts_table.csv``: ``r_mm``, ``theta_deg``,
    ``base_mm``, ``dz_mm`` (arrays) and ``meta`` (the metadata it was written with)."""
    path = Path(path)
    if not path.exists():
        raise CloudFormatError(f"{path}: no such FTS table")
    if path.is_dir():
        import zarr

        try:
            group = zarr.open_group(str(path), mode="r")
        except Exception as exc:  # zarr raises several kinds for a folder that is not a store
            raise CloudFormatError(f"{path}: not a zarr store ({exc.__class__.__name__})") \
                from None
        meta = _checked(path, dict(group.attrs).get("tpkern"))
        table = {name: np.asarray(group[name], dtype=np.float64)
                 for name in ("r_mm", "theta_deg", "base_mm", "dz_mm")}
        return {**table, "meta": meta}
    return _read_csv(path)


def _checked(path: Path, meta) -> dict:
    found = meta.get("format") if isinstance(meta, dict) else None
    if found != FTS_FORMAT and found not in LEGACY_FORMATS:
        raise CloudFormatError(f"{path}: field 'format' is {found!r}, expected {FTS_FORMAT!r}")
    version = meta.get("version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise CloudFormatError(f"{path}: field 'version' is {version!r}, expected a whole "
                               "number")
    if version > FTS_VERSION:
        raise CloudFormatError(f"{path}: FTS table format version {version} is newer than "
                               f"this tpkern ({__version__}) reads ({FTS_VERSION})")
    return meta


def _read_csv(path: Path) -> dict:
    meta, header, rows = {}, None, []
    with open(path, encoding="utf-8") as stream:
        for number, line in enumerate(stream, 1):
            if line.startswith("# ") and header is None:
                key, _, value = line[2:].partition(": ")
                try:
                    meta[key] = json.loads(value)
                except ValueError:
                    raise CloudFormatError(f"{path}: line {number}: metadata {key!r} is not "
                                           "JSON") from None
            elif header is None:
                header = line.strip().split(",")
            elif line.strip():
                rows.append(line)
    meta = _checked(path, meta)
    if header is None or header[:2] != ["r_mm", "base_mm"]:
        raise CloudFormatError(f"{path}: header must start 'r_mm,base_mm', got {header}")
    try:
        table = np.loadtxt(rows, delimiter=",", ndmin=2)
        theta = np.array([float(t) for t in header[2:]])
    except ValueError as exc:
        raise CloudFormatError(f"{path}: {exc}") from None
    return {"r_mm": table[:, 0], "theta_deg": theta, "base_mm": table[:, 1],
            "dz_mm": table[:, 2:], "meta": meta}
