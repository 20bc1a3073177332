"""tpkern: nanometre-accurate diamond-turning tool paths straight from point clouds.

The chain (see the project conventions for frames and signs): normals by plane fitting to the
k_n nearest neighbours, the tool-center cloud offset in the rake plane, a steady-X spiral, and
the tool-center height interpolated at every spiral point. Every step runs in Taichi kernels
(CPU by default; ``TPKERN_ARCH=cuda``), float64 throughout. Nothing initialises at import.
"""
from . import surfaces
from .errors import (
    BeyondCloudError,
    CloudFormatError,
    CloudGeometryError,
    ToolpathParameterError,
    TpkernError,
)
from .method.neighbours import build_cell_index, nearest_neighbours
from .method.normals import estimate_normals
from .method.spiral import spiral_points
from .method.tool_center import tool_center_cloud
from .pipeline.memory import clean_points, generate_toolpath
from .plugin.hookspecs import hookimpl, hookspec
from .runtime import init
from .types import Cloud, GridInfo, Spiral, Tool, ToolPath

__version__ = "0.2.0"

__all__ = [
    "BeyondCloudError", "Cloud", "CloudFormatError", "CloudGeometryError", "GridInfo", "Spiral",
    "Tool", "ToolPath", "ToolpathParameterError", "TpkernError", "__version__", "hookimpl",
    "hookspec", "surfaces",
    "build_cell_index", "clean_points", "estimate_normals", "generate_toolpath", "init",
    "nearest_neighbours", "spiral_points", "tool_center_cloud",
]
