"""The grid-source contract: how a plugin turns a measurement or CAD file into a Cloud.

Modelled on xarray's ``BackendEntrypoint``: a class with a name, a description, the suffixes
it reads, a cheap ``guess_can_open`` (magic bytes first, then the suffix) and ``open``.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path
from typing import ClassVar

from ..types import Cloud


class GridSource(ABC):
    """Reads one family of files into a :class:`tpkern.Cloud` (mm, workpiece frame)."""

    name: ClassVar[str]                 # registry key, e.g. "x3p"; lower case, no spaces
    description: ClassVar[str] = ""     # one line for `tpkern plugins`
    suffixes: ClassVar[tuple[str, ...]] = ()  # lower-case suffixes with the dot, e.g. (".x3p",)
    magic: ClassVar[bytes] = b""        # leading bytes that identify the format, if any
    url: ClassVar[str] = ""             # where the format is documented
    can_write: ClassVar[bool] = False   # whether ``write`` is implemented

    def guess_can_open(self, path: Path) -> bool:
        """Whether this source probably reads ``path``: magic bytes if it has them, else suffix.

        Must be cheap: it reads at most the first bytes of the file.
        """
        path = Path(path)
        if self.magic and path.is_file():
            with open(path, "rb") as f:
                return f.read(len(self.magic)) == self.magic and (
                    not self.suffixes or path.suffix.lower() in self.suffixes)
        return path.suffix.lower() in self.suffixes

    @abstractmethod
    def open(self, path: Path) -> Cloud:
        """Read ``path``; raise :class:`tpkern.CloudFormatError` naming the file and field."""

    def open_rows(self, path: Path, **options):
        """Stream a gridded file without reading it whole: ``(grid, blocks, attrs)``.

        ``grid`` is a :class:`tpkern.GridInfo`, ``blocks`` an iterator of consecutive rows of
        heights (r, nx) in mm (NaN: no point), ``attrs`` free metadata. Return None where
        the file cannot be streamed; ``tpkern ingest --chunked`` then reads it with
        :meth:`open`. Optional: the default returns None.
        """
        return None

    def write(self, cloud: Cloud, path: Path) -> None:
        """Write ``cloud`` to ``path`` atomically (only where ``can_write``)."""
        raise NotImplementedError(f"grid source {self.name!r} cannot write")
