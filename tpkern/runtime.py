"""The one place that initialises Taichi.

tpkern never initialises Taichi at import. The first kernel launch calls
:func:`ensure_initialized`, which starts Taichi on the architecture chosen by, in order, the
``arch`` argument of :func:`init`, the environment variable ``TPKERN_ARCH``, or ``cpu``.
Float64 is the default float type, and Taichi's offline kernel cache is on, so a second run of
the same kernels skips compilation.
"""
from __future__ import annotations

import contextlib
import io
import os
import sys

os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")  # keep stdout clean for tables and JSON

import taichi as ti  # noqa: E402

from .errors import BackendError  # noqa: E402

ARCHS = ("cpu", "cuda", "auto")
ENV_ARCH = "TPKERN_ARCH"
ENV_CACHE = "TPKERN_KERNEL_CACHE"

_current_arch: str | None = None


def _resolve(arch: str | None) -> str:
    arch = (arch or os.environ.get(ENV_ARCH) or "cpu").lower()
    if arch not in ARCHS:
        raise BackendError(f"arch must be one of {ARCHS}, got {arch!r} (from {ENV_ARCH} or the "
                           "arch option)")
    return arch


def _plain_source_positions() -> None:
    """Taichi's front end formats, for every AST node of every kernel it loads, a wrapped
    source excerpt with a line of carets (textwrap), kept for its error messages. In a fresh
    process that was 0.6 s of the ~1 s spent before the first tool path (cProfile of a 1E6
    run): the offline cache skips the code generation, not this. Here a position is the file,
    the line and its source, unwrapped; the kernels compile to the same code. With a Taichi
    whose front end differs, nothing is changed."""
    try:
        from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext
    except ImportError:  # pragma: no cover
        return
    if not hasattr(ASTTransformerContext, "get_pos_info"):  # pragma: no cover
        return

    def get_pos_info(self, node):
        return (f'File "{self.file}", line {node.lineno + self.lineno_offset}, in '
                f"{self.func.func.__name__}:\n{self.src[node.lineno - 1]}\n")

    ASTTransformerContext.get_pos_info = get_pos_info


def front_end_shortcuts() -> None:
    """Taichi's front end looks up a function's source file and lines (``inspect``) every
    time a kernel calls it: a walk over ``sys.modules`` and a tokenize of the file each, 81
    of them before the first tool path (cProfile). The source cannot change while the
    process runs, so each function's is looked up once. And ``@ti.kernel`` reads the line
    it decorates (is it in a class?) from the file's cached lines, not through that walk.
    With a Taichi whose front end differs, nothing is changed. :mod:`tpkern.kernels` applies
    them when it is imported, before its first ``@ti.kernel``."""
    import functools
    import linecache

    try:
        from taichi.lang import kernel_impl
    except ImportError:  # pragma: no cover
        return
    for name in ("getsourcefile", "getsourcelines"):
        found = getattr(kernel_impl, name, None)
        if found is None or hasattr(found, "cache_info"):  # absent, or cached already
            continue
        setattr(kernel_impl, name, functools.lru_cache(maxsize=None)(found))
    patterns = getattr(kernel_impl, "_KERNEL_CLASS_STACKFRAME_STMT_RES", None)
    if patterns is None or not hasattr(kernel_impl, "_inside_class"):  # pragma: no cover
        return

    def _inside_class(level_of_class_stackframe):
        # the line a kernel's decorator sits under, read as inspect.getframeinfo reads it
        # (whose module lookup walked sys.modules for every @ti.kernel)
        try:
            frame = sys._getframe(level_of_class_stackframe)
            line = linecache.getline(frame.f_code.co_filename, frame.f_lineno).strip()
        except ValueError:
            return False
        return any(pattern.match(line) for pattern in patterns)

    kernel_impl._inside_class = _inside_class


M_TRIM_THRESHOLD, M_MMAP_MAX = -1, -4  # glibc's mallopt parameters (malloc.h)


def keep_freed_memory() -> bool:
    """Ask the C allocator (glibc) to keep freed memory for the next array instead of handing
    it back to the system: large arrays then reuse pages already mapped. Each tile of a
    tiled run allocates its windows and temporaries afresh, and mapping fresh pages had cost
    more than the arithmetic (the 1E8-point tiled run: 127-141 s, 88 s of it system time,
    before; 80 s after, peak RSS 1.3-1.4 -> 1.6 GB). Process-wide, so the command line calls
    it, not the library; True where it took effect."""
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc: nothing to tune
        return False
    return bool(mallopt(M_MMAP_MAX, 0)) and bool(mallopt(M_TRIM_THRESHOLD, 2 ** 31 - 1))


def init(arch: str | None = None) -> str:
    """Start Taichi on ``arch`` ("cpu", "cuda" or "auto"); restart it if another arch runs.

    Returns the architecture name Taichi actually runs on.
    """
    global _current_arch
    _plain_source_positions()
    wanted = _resolve(arch)
    if _current_arch == wanted:
        return wanted
    if _current_arch is not None:
        ti.reset()
    target = {"cpu": ti.cpu, "cuda": ti.cuda, "auto": ti.gpu}[wanted]
    options = dict(arch=target, default_fp=ti.f64, default_ip=ti.i32, offline_cache=True,
                   log_level=ti.WARN, enable_fallback=(wanted == "auto"))
    cache = os.environ.get(ENV_CACHE)
    if cache:
        options["offline_cache_file_path"] = cache
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # Taichi prints its arch banner
            ti.init(**options)
    except RuntimeError as exc:  # e.g. "Arch=[cuda] is not supported": no driver here
        raise BackendError(f"Taichi cannot start on arch {wanted!r} here ({exc}); "
                           "use arch cpu (TPKERN_ARCH=cpu)") from None
    _current_arch = wanted
    return wanted


def ensure_initialized() -> None:
    """Initialise Taichi with the default choice if nothing has yet."""
    if _current_arch is None:
        init()


def current_arch() -> str | None:
    """The arch tpkern started Taichi on, or None before the first kernel."""
    return _current_arch


def reset() -> None:
    """Shut Taichi down (tests use this to switch arch)."""
    global _current_arch
    if _current_arch is not None:
        ti.reset()
    _current_arch = None
