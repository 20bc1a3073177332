"""The cutting simulation: the surface a tool path cuts, the round nose's lower envelope.

The method's own checks (tpkern.method.checks) and the corrective loop's predictions
(tpkern.correction.simulate) both use it; it sits here, below both. Kernel:
:mod:`tpkern.kernels.cutting`.
"""
from __future__ import annotations

import numpy as np

from .. import runtime
from ..errors import ToolpathParameterError
from ..kernels import cutting
from ..types import ToolPath


def simulate_cut(path: ToolPath, xy: np.ndarray, edge=None) -> np.ndarray:
    """Height of the surface ``path`` cuts at the positions ``xy`` (M, 2), mm.

    The lower envelope of the round nose over every pass of the path (rake angle 0), feed
    marks included; +inf where the nose never reaches (beyond the path). ``edge``: the
    measured tool edge (:class:`tpkern.tool.edge.ToolEdge`) cuts instead of the nominal arc, over
    its reach.
    """
    if path.tool.rake_angle != 0:
        raise ToolpathParameterError("the cutting simulation models rake angle 0 only")
    runtime.ensure_initialized()
    c = np.asarray(path.c, float)
    order = slice(None) if c[-1] >= c[0] else slice(None, None, -1)  # C must grow
    if np.any(np.diff(c[order]) <= 0):
        raise ToolpathParameterError("the path's C must be strictly monotonic")
    z = np.empty(len(xy))
    first, step, profile = (0.0, 0.0, np.zeros(2)) if edge is None else edge.profile()
    cutting.cut_heights(np.ascontiguousarray(xy, dtype=np.float64),
                        np.ascontiguousarray(c[order]), np.ascontiguousarray(path.X[order]),
                        np.ascontiguousarray(path.z[order]), float(path.tool.radius), z,
                        np.ascontiguousarray(profile), first, step)
    return z
