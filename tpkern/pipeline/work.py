"""The work store of a tiled run: what each finished tile found, and the path rows so far.

It sits beside the output (``.<name>.tpkern-work.zarr``) and carries a fingerprint of the job
(store, its modification time, tool, spiral, method, halos, tiling): a run started again with
the same options reopens it and skips the finished tiles; any other run starts it afresh.
"""
from __future__ import annotations

import functools
import hashlib
import json
import shutil
from pathlib import Path

import numpy as np

from ..errors import CloudFormatError, HaloError

WORK_FORMAT = "tpkern.work.6"  # .2: the rough points of pass 1; .3: its seconds per step;
                               # .4: every point's fold flags, the envelope's passes; .5: the
                               # envelope where the interpolation leans on a straddling fit;
                               # .6: the normals' reach, no centers for a height map's fits
FOLD_BITS = ("crossed", "torn", "sharp", "rough")  # bit k of a point's fold flags
TILE_RECORDS = {"shift": ((), "float64", 0.0), "owned": ((), "int64", 0),
                "fold": ((), "float64", 0.0), "box": ((4,), "float64", np.nan),
                "fold_counts": ((len(FOLD_BITS),), "int64", 0),
                "fold_at": ((2,), "float64", np.nan),
                "normal_reach": ((), "float64", 0.0),
                "seconds": ((4,), "float64", 0.0)}
PASS1_STEPS = ("read", "normals", "centers", "write")  # a tile's "seconds", in this order
PASS2_STEPS = ("read", "centers", "search", "heights")  # ... and its "heights_seconds"


def work_path_for(out: Path) -> Path:
    return out.with_name(f".{out.name}.tpkern-work.zarr")


def fingerprint(identity: dict) -> str:
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()


class WorkStore:
    """The zarr group of one job: per-tile records of pass 1 (with ``centers``, the tool
    centers too), done flags of both passes, the path rows (z, cx, cy, cz) of pass 2.
    ``reopened``: the store of an interrupted run of the same job was found (its finished
    tiles are kept)."""

    def __init__(self, path: Path, cloud, tiles: int, sectors: int, job: str, output: Path,
                 centers: bool = True):
        import zarr

        self.path = Path(path)
        if self.path.exists():
            try:
                group = zarr.open_group(str(self.path), mode="r+")
                meta = dict(group.attrs).get("tpkern")
                meta = meta if isinstance(meta, dict) else {}
                if meta.get("format") == WORK_FORMAT and meta.get("job") == job:
                    self.group, self.reopened = group, True
                    return
            except Exception:  # a damaged or foreign folder: start again
                pass
            shutil.rmtree(self.path)
        group = zarr.open_group(str(self.path), mode="w", zarr_format=3)
        group.create_array("done", shape=(tiles,), dtype="int8", chunks=(1,), fill_value=0)
        for name, (shape, dtype, fill) in TILE_RECORDS.items():
            group.create_array(name, shape=(tiles, *shape), dtype=dtype,
                               chunks=(1, *shape), fill_value=fill)
        group.create_array("sector_reach", shape=(tiles, sectors), dtype="float64",
                           chunks=(1, sectors), fill_value=0.0)
        if centers:  # else pass 2 computes them again from the heights
            cloud.create_center_array(group)
        cloud.create_point_array(group, "fold_bits", 1, "int8", 0)
        group.attrs["tpkern"] = {"format": WORK_FORMAT, "version": 5, "job": job,
                                 "output": str(output)}
        self.group, self.reopened = group, False

    def __getitem__(self, name: str):
        return self.array(name)

    def array(self, name: str):
        """The store's array ``name`` (a zarr group holds groups too: this one holds none)."""
        import zarr

        found = self.group[name]
        if not isinstance(found, zarr.Array):
            raise CloudFormatError(f"{self.path}: {name} is a group, not an array")
        return found

    def whole(self, name: str) -> np.ndarray:
        return np.asarray(self.array(name)[...])

    # -- pass 1 -------------------------------------------------------------------------------
    def record_tile(self, number: int, stats: dict) -> None:
        for name in TILE_RECORDS:
            self.array(name)[number] = stats[name]
        self.array("sector_reach")[number] = stats["reach"]
        self.array("done")[number] = 1

    # -- the envelope's passes (flanks, labels) -----------------------------------------------
    def start_pass(self, name: str, tiles: int, records: dict) -> None:
        """Done flags of pass ``name`` and its per-tile records (name: (dtype, fill))."""
        if f"done_{name}" not in self.group:
            self.group.create_array(f"done_{name}", shape=(tiles,), dtype="int8",
                                    chunks=(1,), fill_value=0)
            for record, (dtype, fill) in records.items():
                self.group.create_array(record, shape=(tiles,), dtype=dtype, chunks=(1,),
                                        fill_value=fill)

    def record_pass(self, name: str, number: int, stats: dict) -> None:
        for record, value in stats.items():
            self.array(record)[number] = value
        self.array(f"done_{name}")[number] = 1

    # -- pass 2 -------------------------------------------------------------------------------
    def start_envelope_rows(self, total: int, chunk: int) -> None:
        """Per spiral point: near a mark / taking the envelope (tiled_envelope.STATE_*), the
        envelope's (z, cx, cy, cz) and its contact's kind (kept when resuming)."""
        for name, columns, dtype, fill in (("env_state", (), "int8", 0),
                                           ("env_kind", (), "int8", 0),
                                           ("env_values", (4,), "float64", np.nan)):
            if name not in self.group:
                self.group.create_array(name, shape=(total, *columns), dtype=dtype,
                                        chunks=(chunk, *columns), fill_value=fill,
                                        compressors=None)

    def start_heights(self, tiles: int, total: int, chunk: int) -> None:
        """The path rows and pass 2's records (kept when resuming the same job)."""
        if "path" not in self.group:
            self.group.create_array("path", shape=(total, 4), dtype="float64",
                                    chunks=(chunk, 4), fill_value=np.nan, compressors=None)
        self.start_pass("heights", tiles, {"non_delaunay": ("int64", 0)})
        if "heights_seconds" not in self.group:
            self.group.create_array("heights_seconds", shape=(tiles, len(PASS2_STEPS)),
                                    dtype="float64", chunks=(1, len(PASS2_STEPS)),
                                    fill_value=0.0)

    def record_heights(self, number: int, index: np.ndarray, values: np.ndarray,
                       non_delaunay: int, envelope=None, seconds=None) -> None:
        self.write_rows(index, values)
        if seconds is not None:
            self.array("heights_seconds")[number] = seconds
        if envelope is not None:  # rows near a mark: their state, values and kind
            rows, state, env_values, kind = envelope
            self.write_rows(rows, state, "env_state")
            self.write_rows(rows, env_values, "env_values")
            self.write_rows(rows, kind, "env_kind")
        self.record_pass("heights", number, {"non_delaunay": non_delaunay})

    def write_rows(self, index: np.ndarray, values: np.ndarray, name: str = "path") -> None:
        """Put path rows (``index`` ascending) into a path-long array, chunk by chunk."""
        path_rows = self.array(name)
        chunk = path_rows.chunks[0]
        cuts = np.flatnonzero(np.diff(index // chunk)) + 1
        for rows, vals in zip(np.split(index, cuts), np.split(values, cuts)):
            if not rows.size:
                continue
            first = int(rows[0]) // chunk * chunk
            last = min(first + chunk, path_rows.shape[0])
            block = np.asarray(path_rows[first:last])
            block[rows - first] = vals
            path_rows[first:last] = block

    def path_rows(self, first: int, last: int) -> np.ndarray:
        values = np.asarray(self.array("path")[first:last])
        missing = np.flatnonzero(np.isnan(values).any(axis=1))
        if missing.size:
            raise HaloError(f"{self.path}: spiral point {first + missing[0]} was never "
                            "computed; the work store is inconsistent (remove it and rerun)")
        return values

    def cloud_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The (x, y) corners of the box of every point pass 1 saw."""
        box = self.whole("box")
        return np.nanmin(box[:, :2], axis=0), np.nanmax(box[:, 2:], axis=0)

    def cloud_spacing(self, used: int) -> float:
        """The cloud's point spacing as in memory (``typical_spacing``: box area over the
        ``used`` points)."""
        lo, hi = self.cloud_box()
        return float(np.sqrt(max(float((hi[0] - lo[0]) * (hi[1] - lo[1])), 1e-300) / used))

    def heights_at(self, rows: np.ndarray) -> np.ndarray:
        return np.asarray(self.array("path").get_orthogonal_selection((rows, slice(0, 1))))[:, 0]

    def rows_of(self, name: str, rows: np.ndarray) -> np.ndarray:
        """The values of a path-long array at ``rows``."""
        return np.asarray(self.array(name).get_orthogonal_selection((rows,)))

    def remove(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)


@functools.lru_cache(maxsize=4)
def _opened_store(store: str, stamp: tuple):
    from ..io.chunked import open_chunked

    return open_chunked(store)


def job_cloud(job):
    """The job's cloud store, opened once a process for all its tiles: opening it reads
    its metadata through zarr's event loop, which the next window's read keeps busy (50 ms
    a tile, measured). Keyed by the store's and its arrays' metadata times, so a store
    rewritten at the same path is opened again."""
    root = Path(job.store)
    stamp = tuple(p.stat().st_mtime_ns for p in sorted(root.glob("*/zarr.json")))
    return _opened_store(str(root), ((root / "zarr.json").stat().st_mtime_ns, *stamp))


def work_group(job):
    """The tile job's work store, open for writing (its tasks' results land there)."""
    import zarr

    return zarr.open_group(job.work, mode="r+")


def start_worker(job) -> None:
    """Taichi on the job's arch in a worker process that has none yet."""
    from .. import runtime

    if runtime.current_arch() is None:
        runtime.init(job.arch)
