"""Surface normals by plane fitting to the k_n nearest neighbours in XY (method step 3)."""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..errors import CloudGeometryError, ToolpathParameterError
from ..kernels import covariance
from ..progress import ProgressCallback, chunks
from .grid_fits import BLOCK_NEIGHBOURS, grid_quadratic_fits
from .neighbours import K_MAX, CellIndex, check_k, lattice_nodes, own_index


def estimate_normals(points: np.ndarray, k: int = 5, *, index: Optional[CellIndex] = None,
                     progress: Optional[ProgressCallback] = None,
                     reach: Optional[np.ndarray] = None,
                     flags: Optional[np.ndarray] = None) -> np.ndarray:
    """Unit normals of a surface cloud, oriented n_z > 0.

    Each point's normal is the eigenvector of the smallest eigenvalue of the covariance of its k
    nearest neighbours in XY (itself included), computed in Taichi kernels.

    Parameters
    ----------
    points : ndarray (N, 3)
        Surface points x, y, z in mm, all finite.
    k : int
        Neighbours k_n, 3...32. 5 on a Cartesian grid is the point and its four axial
        neighbours; 9 adds the diagonals; 13 the points at two spacings.
    index : CellIndex, optional
        A prebuilt cell index of ``points``.
    progress : callable, optional
        ``progress(step, done, total)`` after each chunk of points.
    reach : ndarray (N,), optional
        Filled with each point's distance to its farthest neighbour, mm (tiled processing
        checks its halo against it).
    flags : ndarray (N,) int32, optional
        Filled with the per-point flags of :mod:`tpkern.kernels.covariance` instead of
        raising (a tile judges only the points it owns).

    Returns
    -------
    ndarray (N, 3)
        Unit normals.

    Raises
    ------
    CloudGeometryError
        Fewer points than k, duplicate XY points, or a neighbourhood collinear in XY.
    ToolpathParameterError
        k outside 3...32.
    ValueError
        ``index`` is not the cell index of ``points`` (it holds another number of points).

    Examples
    --------
    >>> import numpy as np, tpkern
    >>> g = np.arange(-2.0, 3.0)
    >>> x, y = [a.ravel() for a in np.meshgrid(g, g)]
    >>> pts = np.column_stack([x, y, 0.1 * x])
    >>> n = tpkern.estimate_normals(pts, k=5)
    >>> np.allclose(n, np.array([-0.1, 0.0, 1.0]) / np.sqrt(1.01))
    True
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise CloudGeometryError(f"points must have shape (N, 3), got {points.shape}")
    if not np.isfinite(points).all():
        raise CloudGeometryError("points contain NaN or inf; drop them first (tpkern.clean_points)")
    check_k(k, points.shape[0])
    index = own_index(points, index)
    normals = np.empty_like(points)
    raise_on_flags = flags is None
    flags = np.zeros(points.shape[0], dtype=np.int32) if flags is None else flags
    if reach is None:
        reach = np.empty(points.shape[0], dtype=np.float64)
    for first, last in chunks(points.shape[0], progress, "normals"):
        covariance.estimate_normals_knn(points, k, index.cell_xy, index.cell_start,
                                        index.cell_point, index.origin_x, index.origin_y,
                                        index.cell_size,
                                        index.nx, index.ny, first, last, normals, flags, reach)
    if raise_on_flags:
        raise_for_flags(points, flags)
    return normals


def raise_for_flags(points: np.ndarray, flags: np.ndarray) -> None:
    """Turn per-point kernel flags into one clear error."""
    if not flags.any():  # one pass over the flags, not one a kind (the common case)
        return
    for flag, what in ((covariance.FLAG_DUPLICATE, "duplicate XY points (same x, y twice)"),
                       (covariance.FLAG_COLLINEAR,
                        "neighbourhoods collinear in XY, so no plane can be fitted "
                        "(collinear points; try more neighbours)"),
                       (covariance.FLAG_VERTICAL, "normals lying in the XY plane (vertical)")):
        bad = np.flatnonzero(flags & flag)
        if bad.size:
            x, y, _ = points[bad[0]]
            raise CloudGeometryError(
                f"{bad.size} point(s) with {what}; first at x = {x:.6f} mm, y = {y:.6f} mm")


QUADRATIC_NEIGHBOURS = BLOCK_NEIGHBOURS  # a 6-coefficient fit; 9 on a grid: a node and its 8


def quadratic_fit_normals(points: np.ndarray, k: int = QUADRATIC_NEIGHBOURS, *,
                          index: Optional[CellIndex] = None,
                          reach: Optional[np.ndarray] = None,
                          residual: Optional[np.ndarray] = None,
                          neighbour_index: Optional[np.ndarray] = None,
                          on_stencil: Optional[np.ndarray] = None,
                          flags: Optional[np.ndarray] = None) -> np.ndarray:
    """Unit normals from a local quadratic least-squares fit of the k nearest points.

    n = (-f_x, -f_y, 1) / |.| with the gradient of the quadratic fitted around each point
    (Taichi kernel :func:`tpkern.kernels.quadratic.quadratic_slopes`). A plane fit's normal is off
    by O(h * curvature), worst at the cloud's edge where the neighbourhood is one-sided; the
    quadratic's by O(h^2) everywhere, edge included. Since a normal error d enters the tool
    center's height as r_T d^2 / 2, this takes the edge of a cubic path from 10.5 nm to
    0.007 nm on z1 b = 3 at 1E6 points. ``reach`` (N,), if given, receives each point's
    k-th neighbour distance (a tiled run checks it against its halo), ``residual`` (N,) each
    fit's RMS residual (a kink or a step the fit straddles leaves one: the folds' finding),
    ``neighbour_index`` (N, m), m <= k, each point's m nearest (the folds' neighbours).

    On a square lattice (k = 9, :func:`tpkern.method.neighbours.lattice_nodes`) a point whose
    3 x 3 block is full takes the fit's fixed weights (a Savitzky-Golay stencil: no search, no
    solve; the same fit to rounding); ``on_stencil`` (N,), if given, says which (1) did (and
    stays as it was where the points are no lattice). A
    point beside a dropout or at the edge, and every point of a scattered cloud, takes the
    general fit, bit for bit as before. ``flags`` (N,) int32, if given, receives the
    covariance kernel's flags (duplicate, collinear) instead of raising: a tile judges only
    the points it owns (a point at its window's edge may see two rows only).
    """
    from ..kernels import quadratic

    points = np.ascontiguousarray(points, dtype=np.float64)
    if not 6 <= k <= K_MAX:
        raise ToolpathParameterError(f"a quadratic fit needs 6...{K_MAX} neighbours, got {k}")
    check_k(k, points.shape[0])
    n = points.shape[0]
    twins = np.empty(n, dtype=np.int32)
    reach = np.empty(n) if reach is None else reach
    residual = np.empty(n) if residual is None else residual
    kept = np.empty((1, 0), dtype=np.int32) if neighbour_index is None else neighbour_index
    nodes = lattice_nodes(points) if k == QUADRATIC_NEIGHBOURS else None
    if nodes is None:
        index = own_index(points, index)
        slope = np.empty((2, n))
        quadratic.quadratic_slopes(points, k, *index.kernel_args(), slope, reach, residual,
                                   twins, kept)
        # column by column, the same arithmetic as normalising the rows (-f_x, -f_y, 1)
        # with numpy.linalg.norm, to the bit, without its strided passes (0.6-1.8 s at 4E6)
        fx, fy = slope
        length = np.sqrt(fx * fx + fy * fy + 1.0)
        normal = np.empty_like(points)
        np.divide(-fx, length, out=normal[:, 0])
        np.divide(-fy, length, out=normal[:, 1])
        np.divide(1.0, length, out=normal[:, 2])
        found = np.where(twins > 0, covariance.FLAG_DUPLICATE, 0).astype(np.int32)
        found |= np.where(np.isfinite(length), 0, covariance.FLAG_COLLINEAR).astype(np.int32)
    else:  # a square lattice: the node image's fits (the same as a gridded store's tiles)
        image, i, j, h = nodes
        fits = grid_quadratic_fits(points, image, j.astype(np.int64) * image.shape[1] + i, h,
                                   neighbour_index=kept if kept.shape[1] else None)
        normal, found = fits.normals, fits.flags
        reach[:], residual[:] = fits.reach, fits.residual
        if on_stencil is not None:
            on_stencil[:] = fits.listed_row < 0
    if flags is not None:  # the tile raises for its own points (raise_for_flags)
        flags |= found
        return normal
    # a repeated XY is a merged or corrupt file: the same error as the plane fit's
    for flag, what in ((covariance.FLAG_DUPLICATE, "with duplicate XY points (same x, y "
                        "twice)"),
                       (covariance.FLAG_COLLINEAR, "whose neighbours admit no quadratic fit "
                        "(collinear or duplicate XY)")):
        bad = np.flatnonzero(found & flag)
        if bad.size:
            x, y, _ = points[bad[0]]
            raise CloudGeometryError(f"{bad.size} point(s) {what}; first at x = {x:.6f} mm, "
                                     f"y = {y:.6f} mm")
    return normal
