"""Deprecated since 0.2.0, removed in 0.3.0: the program writers moved to
:mod:`tpkern.io.nc`; a dialect needs only :mod:`tpkern.plugin` (``program_for``)."""
import warnings

from .io.atomic import atomic_path  # noqa: F401
from .io.nc import (  # noqa: F401 (re-exported for 0.1.0's plugins)
    angle_step,
    header_facts,
    program_for,
    segment_time_ms,
    write_program,
    write_program_blocks,
)
from .plugin.dialects import NCDialect, NCOptions  # noqa: F401
from .types import PathSummary, ToolPath  # noqa: F401

warnings.warn("tpkern.nc is deprecated since tpkern 0.2.0 and is removed in 0.3.0: "
              "a dialect imports program_for from tpkern.plugin; write_program and "
              "header_facts are in tpkern.io.nc", DeprecationWarning, stacklevel=2)
