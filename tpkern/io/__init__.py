"""Files other programs read and write: clouds and tool paths (:mod:`.files`), tpkern's zarr
stores (:mod:`.store`), chunked stores for tiled runs (:mod:`.chunked`), streaming ingest
(:mod:`.ingest`), NC programs (:mod:`.nc`), placement on the spindle axis (:mod:`.placement`),
atomic writes (:mod:`.atomic`). ``tpkern.io`` itself keeps the readers and writers of
:mod:`.files`, as it always did.
"""
from .files import (
    ASCII_SUFFIXES,
    CLOUD_SUFFIXES,
    CSV_DECIMALS,
    CSV_RECORD,
    TOOLPATH_SUFFIXES,
    iter_npy_rows,
    npy_header,
    open_cloud,
    read_ascii_rows,
    read_cloud,
    read_npy_rows,
    read_toolpath,
    save_cloud,
    write_cloud,
    write_toolpath,
    write_toolpath_blocks,
)

__all__ = [
    "CLOUD_SUFFIXES",
    "TOOLPATH_SUFFIXES",
    "ASCII_SUFFIXES",
    "read_cloud",
    "read_npy_rows",
    "npy_header",
    "iter_npy_rows",
    "read_ascii_rows",
    "write_cloud",
    "CSV_RECORD",
    "write_toolpath",
    "write_toolpath_blocks",
    "CSV_DECIMALS",
    "read_toolpath",
    "open_cloud",
    "save_cloud",
]
