"""Deprecated since 0.2.0, removed in 0.3.0: the NC-dialect contract moved to
:mod:`tpkern.plugin` (``from tpkern.plugin import NCDialect, machine_axes``)."""
import warnings

from .plugin.dialects import (  # noqa: F401 (re-exported for 0.1.0's plugins)
    Z_REFERENCES,
    NCDialect,
    NCOptions,
    machine_axes,
    machine_profile_axes,
    machine_program,
    program_feeds,
)
from .types import PathSummary, ToolPath  # noqa: F401

warnings.warn("tpkern.dialects is deprecated since tpkern 0.2.0 and is removed in 0.3.0: "
              "import NCDialect, NCOptions, machine_axes, machine_program from tpkern.plugin",
              DeprecationWarning, stacklevel=2)
