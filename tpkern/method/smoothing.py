"""Smoothing a measured cloud's height noise before the tool path (local polynomial regression).

A measurement's height noise (interferometers: sigma of 1-5 nm) goes into the tool path about
1:1, while a normal's error only slides the tool center along the tool-center surface and enters
the path at second order (r_T d^2 / 2). Smoothing the heights therefore pays where the normals
need nothing. Every height becomes a blend of biweight local polynomial fits
(:func:`smooth_heights`, kernels :mod:`tpkern.kernels.smooth`):

- the fits sit at the nodes of a lattice of step R / LATTICE_STEPS, not at every point: the
  surface they describe is smooth at the scale of R, so a fit per node, evaluated at the points
  around it, serves them all. At 1E6 points in the 12 mm disc and R = 0.4 mm that is one fit
  per ~38 points (a disc holds ~1,100). Each point's height is the C1 quadratic B-spline
  blend of its 3 x 3 nodes' fits, evaluated at the point (at most R / 2 from each node).
- inside, degree 4 over radius R. It is exact for quartics, and its bias is O(R^6): on z1
  b = 1 at R = 0.4 mm <= 0.025 nm in the path inside rho < 11.5 mm (a fit per point had
  0.012 nm: the blend evaluates each fit up to R / 2 off its center). Its noise falls as
  sigma sqrt(c / n), n the points in the disc (sigma = 2 nm, 1E6 points in the 12 mm disc,
  R = 0.4 mm: 0.19 nm rms in the heights; 0.21 nm with a fit per point, which averaged less).
- where a node's disc is cut by an edge (the rim, a dropout) or holds too few points, the
  points around it take the blend of degree-6 fits over 3 R on a lattice three times coarser:
  a one-sided fit keeps less of the noise only if it reaches further. Its bias is O((3R)^7),
  <= 0.032 nm in the path on z1 b = 1 at R = 0.4 mm.
bench/noise_study.py measures both with sigma = 0 and sigma > 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import runtime
from ..errors import CloudGeometryError, ToolpathParameterError
from ..kernels import smooth
from .neighbours import build_cell_index

INNER_DEGREE = 4
EDGE_DEGREE = 6
EDGE_REACH = 3.0     # edge fits reach this many R
EDGE_OFFSET = 0.02   # weighted centroid this far off (in R): the disc is cut by an edge,
                     # about 2/3 R from the node
LATTICE_STEPS = 3    # lattice nodes per fit radius: a point is at most R / 2 from its nodes
MIN_POINTS_PER_TERM = 2
BATCH = 1 << 16      # fit centers per kernel launch (moments: BATCH x 91 doubles at most)


def smooth_heights(points: np.ndarray, radius: float) -> np.ndarray:
    """The cloud with every height replaced by its local regression over ``radius``.

    Biweight degree-4 fits over R on a lattice of step R / 3, blended at every point; where
    a point's nodes have discs cut by an edge (weighted centroid more than EDGE_OFFSET R
    away), degree-6 fits over 3 R on a lattice of step R instead (see the module
    docstring for both biases and noise gains).

    Parameters
    ----------
    points : ndarray (N, 3)
        Finite surface points, mm.
    radius : float
        Fit radius R, mm: 15-20 point spacings (a disc of 700+ points) takes most of the
        noise out; the bias grows as R^6 inside and (3R)^7 at an edge.

    Returns
    -------
    ndarray (N, 3)
        Same XY, smoothed Z.

    Raises
    ------
    CloudGeometryError
        When the radius is under about 3 point spacings (a lattice node per point or more),
        or more than 1% of the points have too few neighbours for their fits.
    """
    runtime.ensure_initialized()
    if not radius > 0:
        raise ToolpathParameterError(f"the smoothing radius must be > 0 mm, got {radius}")
    points = np.ascontiguousarray(points, dtype=np.float64)
    index = build_cell_index(points)
    z = points[:, 2].copy()
    every = np.arange(points.shape[0], dtype=np.int32)
    inner = Lattice.covering(points, radius / LATTICE_STEPS)
    if inner.nx * inner.ny > points.shape[0]:  # R under ~3 spacings: a disc holds < 30
        raise CloudGeometryError(
            f"smoothing radius {radius:.4g} mm is too small for this cloud's spacing "
            f"({points.shape[0]:,} points over {inner.nx * inner.step:.4g} x "
            f"{inner.ny * inner.step:.4g} mm): its discs hold too few points for a "
            f"degree-{INNER_DEGREE} fit; use 15-20 point spacings")
    fits = lattice_fits(points, index, inner, radius, INNER_DEGREE,
                        inner.around(points, every))
    fits.usable[fits.offset > EDGE_OFFSET] = 0
    blended, ok = blend(points, every, inner, radius, fits)
    z[ok] = blended[ok]
    edge = every[~ok]
    thin = edge
    if edge.size:
        outer = Lattice.covering(points, EDGE_REACH * radius / LATTICE_STEPS)
        fits = lattice_fits(points, index, outer, EDGE_REACH * radius, EDGE_DEGREE,
                            outer.around(points, edge))
        blended, ok = blend(points, edge, outer, EDGE_REACH * radius, fits)
        z[edge[ok]] = blended[ok]
        thin = edge[~ok]
    if thin.size > 0.01 * points.shape[0]:
        x, y, _ = points[thin[0]]
        raise CloudGeometryError(
            f"smoothing radius {radius:.4g} mm holds too few points around {thin.size} "
            f"point(s) (first at x = {x:.6f}, y = {y:.6f} mm); use a larger radius")
    out = points.copy()
    out[:, 2] = z
    return out


@dataclass(frozen=True)
class Lattice:
    """Fit centers at origin + (i, j) step, node j * nx + i, covering a cloud with one node
    to spare on every side (every point's 3 x 3 nodes exist)."""

    origin_x: float
    origin_y: float
    step: float
    nx: int
    ny: int

    @classmethod
    def covering(cls, points: np.ndarray, step: float) -> "Lattice":
        lo_x, lo_y = points[:, 0].min() - step, points[:, 1].min() - step
        nx = int(np.ceil((points[:, 0].max() - lo_x) / step)) + 2
        ny = int(np.ceil((points[:, 1].max() - lo_y) / step)) + 2
        return cls(float(lo_x), float(lo_y), float(step), nx, ny)

    def centers(self, nodes: np.ndarray) -> np.ndarray:
        """XY of these nodes, (n, 2)."""
        return np.column_stack([self.origin_x + (nodes % self.nx) * self.step,
                                self.origin_y + (nodes // self.nx) * self.step])

    def around(self, points: np.ndarray, query: np.ndarray) -> np.ndarray:
        """The nodes the blend at these points takes (each point's nearest and its 8
        neighbours), ascending."""
        taken = np.zeros(self.nx * self.ny, dtype=np.int32)
        smooth.mark_nodes(points, query, self.origin_x, self.origin_y, self.step, self.nx,
                          taken)
        return np.flatnonzero(taken)


@dataclass
class LatticeFits:
    """Every node's fitted polynomial (coefficients over (u, v) = offset from its expansion
    point (x, y): the weighted centroid of its disc, / R; zero where none; the constant term
    holds the height), whether it is usable, and its weighted centroid's offset in R (inf: not
    fitted)."""

    degree: int
    expansion: np.ndarray
    coefficient: np.ndarray
    usable: np.ndarray
    offset: np.ndarray


def lattice_fits(points: np.ndarray, index, lattice: Lattice, radius: float, degree: int,
                 nodes: np.ndarray) -> LatticeFits:
    """Biweight polynomial fits of ``degree`` over ``radius`` at these lattice nodes; a node
    is usable where it has MIN_POINTS_PER_TERM points per coefficient and a regular system."""
    moments_of, solve = smooth.moments_kernel(degree), smooth.solve_kernel(degree)
    n_moments, n_terms = len(smooth.exponents(2 * degree)), len(smooth.exponents(degree))
    n_nodes = lattice.nx * lattice.ny
    fits = LatticeFits(degree, np.zeros((n_nodes, 2)), np.zeros((n_nodes, n_terms)),
                       np.zeros(n_nodes, dtype=np.int32), np.full(n_nodes, np.inf))
    for start in range(0, nodes.size, BATCH):
        part = nodes[start:start + BATCH]
        moments = np.empty((part.size, n_moments))
        rhs = np.empty((part.size, n_terms))
        count = np.empty(part.size, dtype=np.int32)
        expansion = np.empty((part.size, 3))
        offset = np.empty(part.size)
        moments_of(points, lattice.centers(part), float(radius), *index.kernel_args(), moments,
                   rhs, count, offset, expansion)
        coefficient = np.empty((part.size, n_terms))
        regular = np.empty(part.size, dtype=np.int32)
        solve(moments, rhs, coefficient, regular)
        coefficient[:, 0] += expansion[:, 2]  # the fit was of the heights above z0
        usable = (regular == 1) & (count >= MIN_POINTS_PER_TERM * n_terms)
        fits.offset[part], fits.expansion[part] = offset, expansion[:, :2]
        fits.coefficient[part[usable]] = coefficient[usable]
        fits.usable[part[usable]] = 1
    return fits


def blend(points: np.ndarray, query: np.ndarray, lattice: Lattice, radius: float,
          fits: LatticeFits):
    """The blended heights at these points and whether all of each point's nodes were
    usable (where not, the height is meaningless)."""
    query = np.ascontiguousarray(query, dtype=np.int32)
    height = np.empty(query.size)
    blended = np.empty(query.size, dtype=np.int32)
    smooth.blend_kernel(fits.degree)(
        points, query, lattice.origin_x, lattice.origin_y, lattice.step, lattice.nx,
        float(radius), fits.expansion, fits.coefficient, fits.usable, height, blended)
    return height, blended.astype(bool)

