"""Deprecated since 0.2.0, removed in 0.3.0: the grid-source contract moved to
:mod:`tpkern.plugin` (``from tpkern.plugin import GridSource``)."""
import warnings

from .plugin.sources import GridSource  # noqa: F401 (re-exported for 0.1.0's plugins)
from .types import Cloud  # noqa: F401

warnings.warn("tpkern.sources is deprecated since tpkern 0.2.0 and is removed in 0.3.0: "
              "import GridSource from tpkern.plugin", DeprecationWarning, stacklevel=2)
