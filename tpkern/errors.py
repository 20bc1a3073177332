"""Errors raised by tpkern.

The library raises these and never exits or prints; the command line turns them into a one-line
message and a non-zero exit code.
"""
import contextlib


class TpkernError(Exception):
    """Base class of every error tpkern raises on purpose."""


class TpkernWarning(UserWarning):
    """Base class of the warnings tpkern gives: the data are read, something is off."""


class ChecksumWarning(TpkernWarning):
    """A file's own checksum disagrees where the data it guards still verify."""


class CloudFormatError(TpkernError, ValueError):
    """A cloud or tool-path file cannot be read: wrong suffix, shape, field or a corrupt file."""


class CloudGeometryError(TpkernError, ValueError):
    """The points cannot carry the method: too few, duplicated, collinear, a vertical normal."""


class ToolpathParameterError(TpkernError, ValueError):
    """A tool or spiral parameter is out of range (tool radius <= 0, feed <= 0, ...)."""


class BeyondCloudError(TpkernError, ValueError):
    """The spiral reaches where the tool-center cloud has no points."""


class BackendError(TpkernError, RuntimeError):
    """Taichi cannot start on the requested architecture."""


class CutCheckError(TpkernError, ValueError):
    """The tool cannot cut the surface as asked (gouging, clearance) and --strict was given."""


class HaloError(CloudGeometryError):
    """A tile's halo is too small for the data: a result would depend on points outside it."""


class OutputError(TpkernError, OSError):
    """An output cannot be written where asked (no permission, no space, not a folder)."""


@contextlib.contextmanager
def naming(path):
    """Geometry errors raised inside name the file whose points they are about: the kernels
    see arrays, the user a file ("part.npy: 2 point(s) with duplicate XY ...")."""
    try:
        yield
    except CloudGeometryError as exc:
        text = str(exc)
        if path is None or text.startswith(f"{path}"):
            raise
        raise type(exc)(f"{path}: {text}") from exc
