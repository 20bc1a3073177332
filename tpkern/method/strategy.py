"""The method as one frozen object: how normals, tool centers and heights are computed.

Every mode of the method is decided here, once, from the user's choice; the pipelines (in
memory and tiled) call the object's steps and never compare mode names. A new mode is a new
member of :class:`Interpolation` or :class:`NormalFit` and its branch in the steps below.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Optional, Union

import numpy as np

from ..errors import CloudGeometryError, ToolpathParameterError
from ..types import Tool
from .cubic import cubic_weights, fitted_heights
from .linear import linear_weights
from .normals import estimate_normals, quadratic_fit_normals
from .scan import triangulation_normals
from .tool_center import offset_cloud


class Interpolation(str, Enum):
    """How the tool-center height of a spiral point is found."""

    linear = "linear"          # the seed's: Delaunay triangles of the tool-center cloud
    cubic = "cubic"            # local cubic least-squares fits of the tool-center cloud
    high_order = "high-order"  # cubic fits, centers in their own rake plane, exact near axis


class NormalFit(str, Enum):
    """How the normal of a surface point is estimated."""

    plane_fit = "plane-fit"                    # the seed's: plane through k_n nearest points
    quadratic_fit = "quadratic-fit"            # gradient of a quadratic through them
    scan_triangulation = "scan-triangulation"  # a spiral probe scan's own triangulation


DEFAULT_NEIGHBOURS = {NormalFit.plane_fit: 5, NormalFit.quadratic_fit: 9,
                      NormalFit.scan_triangulation: 5}
TILED_NORMALS = (NormalFit.plane_fit, NormalFit.quadratic_fit)


@dataclass(frozen=True)
class Method:
    """The method's choices, resolved: build it with :func:`resolve_method`."""

    interpolation: Interpolation = Interpolation.high_order
    normals: NormalFit = NormalFit.quadratic_fit
    neighbours: int = 9

    # -- what the choices imply ---------------------------------------------------------------
    @property
    def centers_in_own_rake_plane(self) -> bool:
        """Each tool center offset in the rake plane of its own spindle angle."""
        return self.interpolation is Interpolation.high_order

    @property
    def solves_axis_zone(self) -> bool:
        """Exact contact solves near the spindle axis replace the interpolation there."""
        return self.interpolation is Interpolation.high_order

    @property
    def fits(self) -> bool:
        """Heights from local fits (a batch holds 20 neighbours per spiral point)."""
        return self.interpolation is not Interpolation.linear

    @property
    def needs_whole_scan(self) -> bool:
        return self.normals is NormalFit.scan_triangulation

    def describe(self) -> str:
        return f"{self.interpolation.value} from {self.normals.value} normals"

    def check_tiled(self) -> None:
        """Refuse what a tiled run cannot do (a scan's triangulation needs the whole scan)."""
        if self.normals not in TILED_NORMALS:
            raise ToolpathParameterError(
                f"normals {self.normals.value!r} need the whole cloud in memory; tiled runs "
                f"take {', '.join(n.value for n in TILED_NORMALS)}")

    # -- the steps ----------------------------------------------------------------------------
    def surface_normals(self, points: np.ndarray, *, dropped: int = 0, index=None,
                        reach: Optional[np.ndarray] = None, flags: Optional[np.ndarray] = None,
                        residual: Optional[np.ndarray] = None, progress=None,
                        neighbour_index: Optional[np.ndarray] = None,
                        on_stencil: Optional[np.ndarray] = None) -> np.ndarray:
        """Unit normals of the surface points (``dropped``: how many NaN rows went);
        ``residual`` receives the quadratic fits' RMS residuals, ``neighbour_index`` (N,
        m) each point's m nearest and ``on_stencil`` (N,) whether its lattice's stencil took
        it, where the points are a lattice (quadratic-fit normals only)."""
        if self.normals is NormalFit.scan_triangulation:
            if dropped:
                raise CloudGeometryError("scan-triangulation normals need the scan complete "
                                         f"and in order; {dropped} point(s) are NaN")
            return triangulation_normals(points)
        if self.normals is NormalFit.quadratic_fit:
            return quadratic_fit_normals(points, self.neighbours, index=index, reach=reach,
                                         residual=residual, neighbour_index=neighbour_index,
                                         on_stencil=on_stencil, flags=flags)
        return estimate_normals(points, self.neighbours, index=index, reach=reach,
                                flags=flags, progress=progress)

    def tool_centers(self, points: np.ndarray, normals: np.ndarray, tool: Tool, *,
                     gridded: bool = False) -> tuple[np.ndarray, Optional[np.ndarray]]:
        """Tool centers and, in the own-rake-plane mode, which points have one (a rake angle
        leaves a hole around the axis where none is in its own plane; else None: all).
        ``gridded``: points on a lattice, whose rake planes come from ratios, not
        trigonometry (:func:`tpkern.method.tool_center.offset_cloud`'s ``by_ratios``)."""
        if self.centers_in_own_rake_plane:
            return offset_cloud(points, normals, tool, center_rake_plane=True,
                                with_own_plane=True, by_ratios=gridded)
        return offset_cloud(points, normals, tool, by_ratios=gridded), None

    def weights(self, centers: np.ndarray, xy: np.ndarray, *, covered: float, index=None,
                tile_spacing: Optional[float] = None, progress=None):
        """How each spiral point's height combines the tool centers. ``tile_spacing``: the
        whole cloud's spacing, given by a tile (queries outside it come out NaN)."""
        if self.fits:
            return cubic_weights(centers, xy, index=index, covered=covered)
        if tile_spacing is None:
            return linear_weights(centers, xy, index=index, progress=progress)
        return linear_weights(centers, xy, index=index, outside="nan",
                              patch_spacing=tile_spacing)

    def sources(self, weights) -> np.ndarray:
        """The tool centers each spiral point's height is made of (M, k): the cubic fit's
        neighbours, or the Delaunay triangle's corners."""
        return weights.index if self.fits else weights.triangle

    def heights(self, weights, centers: np.ndarray, surface: np.ndarray, xy: np.ndarray,
                tool: Tool) -> tuple[np.ndarray, int]:
        """Rows (z, cx, cy, cz) of the spiral points and how many were not settled in a
        proven Delaunay triangle (linear only)."""
        values = np.empty((xy.shape[0], 4))
        if self.fits:
            values[:, 0], values[:, 1:] = fitted_heights(weights, centers, surface, xy, tool)
            return values, 0
        values[:, 0] = weights.apply(centers[:, 2])
        values[:, 1:] = weights.apply(surface)  # the seed's: the same triangle on the surface
        return values, int((weights.status != 0).sum())


def resolve_method(interpolation: Union[str, Interpolation] = Interpolation.high_order,
                   normals: Union[str, NormalFit, None] = None,
                   neighbours: Optional[int] = None) -> Method:
    """The method from the user's choices, defaults filled in: plane fits for linear,
    quadratic fits for the others, and their k_n."""
    try:
        interpolation = Interpolation(interpolation)
    except ValueError:
        raise ToolpathParameterError(
            f"interpolation {interpolation!r} is not available; choose one of "
            f"{tuple(i.value for i in Interpolation)}") from None
    if normals is None:
        normals = (NormalFit.plane_fit if interpolation is Interpolation.linear
                   else NormalFit.quadratic_fit)
    try:
        normals = NormalFit(normals)
    except ValueError:
        raise ToolpathParameterError(
            f"normal method {normals!r} is not available; choose one of "
            f"{tuple(n.value for n in NormalFit)}") from None
    return Method(interpolation, normals, neighbours or DEFAULT_NEIGHBOURS[normals])
