"""Deprecated since 0.2.0, removed in 0.3.0: the hooks moved to :mod:`tpkern.plugin`
(``from tpkern.plugin import hookimpl``)."""
import warnings

from .plugin.hookspecs import (  # noqa: F401 (re-exported for 0.1.0's plugins)
    hookimpl,
    hookspec,
    register_commands,
    register_grid_sources,
    register_nc_dialects,
)

warnings.warn("tpkern.hookspecs is deprecated since tpkern 0.2.0 and is removed in 0.3.0: "
              "import hookimpl from tpkern.plugin", DeprecationWarning, stacklevel=2)
