"""Taichi scope only: ``@ti.func`` and ``@ti.kernel`` over ndarray arguments.

Nothing here allocates, initialises Taichi or compiles at import; host code in ``tpkern`` owns
the arrays and calls these kernels after :func:`tpkern.runtime.ensure_initialized`.
"""
from .. import runtime as _runtime  # noqa: E402  its front-end shortcuts, before any @ti.kernel

_runtime.front_end_shortcuts()
