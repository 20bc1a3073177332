"""From a surface cloud to a steady-X tool path in memory: the whole chain of the method."""
from __future__ import annotations

import warnings
from typing import Optional, Union

import numpy as np

from ..errors import CloudGeometryError
from ..method import Method, resolve_method
from ..method.axis_zone import axis_zone_radius, solve_axis_zone
from ..method.checks import check_cut, corner_notes
from ..method.envelope import (
    KINDS,
    FlankFits,
    envelope_heights,
    kinked_rows,
    row_reach,
    rows_near,
)
from ..method.folds import FOLD_NEIGHBOURS, find_folds
from ..method.linear import check_r_out, covered_radius, sector_count
from ..method.neighbours import build_cell_index, check_k, typical_spacing
from ..method.smoothing import smooth_heights
from ..method.spiral import spiral_points, with_r_out
from ..method.strategy import NormalFit
from ..progress import ProgressCallback, StepTimer
from ..types import Cloud, RunStats, Spiral, Tool, ToolPath
from .assembly import assemble_path


def clean_points(points: np.ndarray) -> tuple[np.ndarray, int]:
    """Drop rows with NaN or inf (measurement dropouts); return the rest and how many went."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise CloudGeometryError(f"points must have shape (N, 3), got {points.shape}")
    finite = np.isfinite(points).all(axis=1)
    dropped = int(points.shape[0] - finite.sum())
    kept = points if dropped == 0 else points[finite]
    return np.ascontiguousarray(kept), dropped


def generate_toolpath(cloud: Union[Cloud, np.ndarray], tool: Tool = Tool(),
                      spiral: Spiral = Spiral(), interp: str = "high-order",
                      neighbours: Optional[int] = None, normals: Optional[str] = None,
                      check: bool = False, clearance_angle: Optional[float] = None,
                      smooth_radius: Optional[float] = None,
                      progress: Optional[ProgressCallback] = None, *,
                      method: Optional[Method] = None, tool_edge=None, at=None,
                      neighbors: Optional[int] = None) -> ToolPath:
    """Compute the steady-X tool path that cuts the surface a cloud samples: drop non-finite
    points, normals, tool-center cloud, spiral, the tool-center height at every spiral point.

    Parameters
    ----------
    cloud : Cloud or ndarray (N, 3)
        Surface points, mm. Rows with NaN or inf are dropped and counted.
    tool, spiral : Tool, Spiral
        The nose (mm, degrees) and the spiral; ``r_out=None`` takes the largest radius the
        tool-center cloud covers.
    interp, normals, neighbours
        The method (:func:`tpkern.method.resolve_method`): ``interp`` is "high-order" (the
        default, sub-0.01 nm on smooth surfaces at 1E6 points), "cubic" or "linear" (the
        seed's); ``normals`` "plane-fit", "quadratic-fit" (the default but for linear) or
        "scan-triangulation"; ``neighbours`` k_n, 3...32. Or give ``method`` itself.
    check, clearance_angle
        Look for gouging (concave radius below the nose radius) and, with the tool's
        clearance angle (degrees), for slopes beyond it; findings in ``stats.check``.
    smooth_radius : float, optional
        Smooth measured height noise first over this radius, mm (:mod:`tpkern.method.smoothing`).
    progress : callable, optional
        ``progress(step, done, total)``. (``neighbors``: the old spelling of ``neighbours``.)
    tool_edge, at
        A measured edge (its radius the tool's) the centers lift to touch with; tool-center
        positions (M, 2) instead of the spiral's (C = -theta, X their radius).

    Returns
    -------
    ToolPath
        With ``stats`` (:class:`~tpkern.types.RunStats`): points, seconds per step, r_out.
    Examples
    --------
    >>> import numpy as np, tpkern
    >>> g = np.linspace(-1.2, 1.2, 61)
    >>> x, y = [a.ravel() for a in np.meshgrid(g, g)]
    >>> flat = np.column_stack([x, y, np.zeros_like(x)])
    >>> path = tpkern.generate_toolpath(flat, tool=tpkern.Tool(radius=0.5),
    ...                                 spiral=tpkern.Spiral(r_out=1.0, feed=0.1))
    >>> float(abs(path.Z).max()) < 1e-12, round(float(path.z[0]), 12)
    (True, 0.5)
    """
    method = method or resolve_method(interp, normals, renamed(neighbours, neighbors))
    raw = cloud.points if isinstance(cloud, Cloud) else cloud
    timer = StepTimer(progress)
    points, dropped, normal, findings, index, fits = _surface(
        method, raw, tool, smooth_radius, check or clearance_angle is not None, clearance_angle,
        timer, progress)
    centers, center_points, folds = _centers(method, points, normal, tool, timer, index, *fits)
    with timer("spiral"):
        spiral, covered, c, xy = _spiral(spiral, centers, points.shape[0], at)
    envelope = None
    if method.solves_axis_zone and folds.any.any():
        with timer("envelope"):
            envelope = Envelopes(points, folds, xy, tool, index, known=fits[1])
    with timer("interpolation"):
        values, non_delaunay = _interpolated(method, centers, center_points, xy, tool, covered,
                                             envelope, progress)
        zone_points, zone_radius = _axis_zone(method, points, normal, centers, center_points,
                                              xy, values, tool, spiral, index, envelope)
    folds.envelope = None if envelope is None else envelope.as_stats()
    stats = RunStats(
        points_read=int(raw.shape[0]), points_dropped=dropped,
        points_used=int(points.shape[0]), interp=method.interpolation.value,
        normals=method.normals.value, neighbours=method.neighbours,
        smooth_radius=smooth_radius, covered_radius=covered, spiral_points=int(c.shape[0]),
        non_delaunay_points=non_delaunay, axis_contact_points=zone_points,
        axis_zone_radius=zone_radius, seconds=timer.seconds,
        check=None if findings is None else findings.as_stats(tool.radius, clearance_angle),
        folds=folds.as_stats(points), seconds_total=timer.total())
    path = assemble_path(c, xy, values, tool, spiral, stats, given_xy=at is not None)
    return _finished(path, findings, envelope, points, normal, index, clearance_angle,
                     tool_edge)


def _finished(path: ToolPath, findings, envelope, points, normal, index, clearance_angle,
              tool_edge) -> ToolPath:
    """The check's notes where the envelope bridges corners; the measured edge's lift."""
    if findings is not None and envelope is not None and len(findings.gouge):
        _bridged_corners(path, findings, points, clearance_angle)
    if tool_edge is not None:
        path = _with_edge(path, tool_edge, points, normal, index)
    return path


def _with_edge(path: ToolPath, edge, points, normal, index) -> ToolPath:
    """The path lifted for the measured edge, with the normal of the cloud point nearest
    each contact (a spacing's turn of the normal changes the lift by ~1e-5 of itself)."""
    from ..method.neighbours import nearest_neighbours
    from ..method.tool_edge import with_edge

    contacts = np.nan_to_num(np.column_stack([path.cx, path.cy]))
    nearest, _ = nearest_neighbours(points, 3, query=contacts, index=index)
    return with_edge(path, edge, normal[nearest[:, 0]])


def _bridged_corners(path: ToolPath, findings, points, clearance_angle) -> None:
    """The concave corners the nose cannot reach are no gouge where the envelope bridges
    them: the check says what stays there instead."""
    findings.bridged = True
    findings.notes = tuple(corner_notes(path, findings, points))
    path.stats.check = findings.as_stats(path.tool.radius, clearance_angle)


def _spiral(spiral: Spiral, centers, n_points: int, at=None):
    """The spiral (r_out resolved), the radius the tool centers cover, its C and XY (or
    the positions ``at``)."""
    covered = covered_radius(centers, n_points)
    check_r_out(spiral.r_out, covered, sector_count(n_points))
    spiral = with_r_out(spiral, covered)
    if at is None:
        return (spiral, covered, *spiral_points(spiral))
    at = np.ascontiguousarray(at, dtype=np.float64)
    check_r_out(float(np.hypot(at[:, 0], at[:, 1]).max(initial=0.0)), covered,
                sector_count(n_points))
    return spiral, covered, -np.degrees(np.arctan2(at[:, 1], at[:, 0])), at


def _surface(method: Method, raw, tool: Tool, smooth_radius, check: bool, clearance_angle,
             timer: StepTimer, progress):
    """The finite points (smoothed where asked), how many were dropped, their normals, with
    ``check`` the cut check's findings, the cell index and, of quadratic-fit normals, each
    fit's residual (in the default mode) and each point's nearest (the folds' neighbours)."""
    points, dropped = clean_points(raw)
    check_k(method.neighbours, points.shape[0])
    if smooth_radius:
        with timer("smoothing"):
            points = smooth_heights(points, smooth_radius)
    with timer("normals"):
        index = build_cell_index(points)  # one cell index for normals, folds and axis zone
        quadratic = method.normals is NormalFit.quadratic_fit
        roughness = np.empty(len(points)) if method.solves_axis_zone and quadratic else None
        near = (np.empty((len(points), FOLD_NEIGHBOURS), dtype=np.int32)
                if quadratic and method.neighbours >= FOLD_NEIGHBOURS else None)
        stencil = np.full(len(points), -1, dtype=np.int8)  # 0 or 1 where a lattice's
        normal = method.surface_normals(points, dropped=dropped, index=index,
                                        residual=roughness, progress=progress,
                                        neighbour_index=near, on_stencil=stencil)
    findings = None
    if check:
        with timer("checks"):
            findings = check_cut(points, normal, tool.radius, clearance_angle)
    gridded = bool(stencil.size and stencil[0] >= 0)  # as a gridded store's tiles
    return points, dropped, normal, findings, index, (roughness, near, gridded)


def _centers(method: Method, points, normal, tool: Tool, timer: StepTimer, index,
             roughness=None, near=None, gridded: bool = False):
    """The tool centers, the points that have one (a rake angle's hole has none) and where
    the tool-center cloud folds or tears (or the normals' fits leave a kink's residual);
    ``gridded``: the points are a lattice (its normals took the stencil)."""
    with timer("tool_center"):
        centers, kept = method.tool_centers(points, normal, tool, gridded=gridded)
    with timer("folds"):
        folds = find_folds(points, normal, centers if kept is None
                           else np.where(kept[:, None], centers, np.nan), tool, index=index,
                           roughness=roughness, neighbour_index=near)
    if kept is not None and not kept.all():
        folds.kept = kept
        return centers[kept], points[kept], folds
    return centers, points, folds


def _axis_zone(method: Method, points, normal, centers, center_points, xy, values, tool,
               spiral, index, envelope=None) -> tuple[int, float]:
    """The exact contact solve near the axis, in place in ``values``, but for the spiral
    points near a kink, which the envelope gives; its points and radius."""
    if not method.solves_axis_zone:
        return 0, 0.0
    zone = _exact_zone(points, normal, centers, center_points, xy, values, tool, spiral,
                       index, None if envelope is None else envelope.near)
    if envelope is not None:
        envelope.within(values, xy, zone[1])
    return zone


def _exact_zone(points, normal, centers, center_points, xy, values, tool, spiral, index,
                enveloped) -> tuple[int, float]:
    start = axis_zone_radius(points, centers, tool, center_points)
    zone = solve_axis_zone(points, normal, xy, values[:, 0], tool, start,
                           typical_spacing(points), spiral.r_out, index=index, skip=enveloped)
    values[zone.rows] = zone.values
    return int(zone.rows.size), zone.radius


def _interpolated(method: Method, centers, center_points, xy, tool: Tool, covered: float,
                  envelope: Optional["Envelopes"], progress):
    """Rows (z, cx, cy, cz) of every spiral point: the envelope's where it answers, the
    method's interpolation of the tool centers elsewhere; and the linear mode's count of
    points outside a proven Delaunay triangle."""
    if envelope is None:
        weights = method.weights(centers, xy, covered=covered, progress=progress)
        return method.heights(weights, centers, center_points, xy, tool)
    values = np.empty((len(xy), 4))
    rest = np.flatnonzero(~envelope.given)
    weights = method.weights(centers, xy[rest], covered=covered, progress=progress)
    values[rest], non_delaunay = method.heights(weights, centers, center_points, xy[rest],
                                                tool)
    envelope.fill(values, rest, method.sources(weights))
    return values, non_delaunay


class Envelopes:
    """Where the surface is not smooth at the nose's scale: the no-gouge envelope over the
    one-sided fits (:mod:`tpkern.method.envelope`) at the spiral points near a fold, a tear,
    a sharp turn of the normal or a point whose fit straddles a kink. It answers for every
    such point whose nose arc lies over more than one flank (``given``), for those whose
    interpolated height leans on tool centers that cross or tear (:meth:`fill`) and for those
    inside the axis zone (:meth:`within`)."""

    def __init__(self, points, folds, xy, tool: Tool, index, known=None):
        self.fits, self.xy, self.tool = FlankFits.of(points, index, known=known), xy, tool
        reach = row_reach(tool, self.fits.spacing)  # the cloud's typical_spacing
        # the marks: points that fold, tear, are sharp or rough, or whose flank fit straddles
        # a kink (a step two samples wide, which no normal's fit shows); the rows near them
        # take the envelope where the arc sees two flanks or the interpolation leans on one
        marked = folds.any | ~self.fits.smooth
        self.rows = rows_near(xy, points[marked], reach)
        self.folded = marked if folds.kept is None else marked[folds.kept]
        # the envelope is solved where it is taken: the arcs that see two flanks (told
        # cheaply first), then those the interpolation or the axis zone hands over
        self.z, self.contact = np.full(self.rows.size, np.nan), np.full((self.rows.size, 3),
                                                                           np.nan)
        self.kind = np.zeros(self.rows.size, dtype=np.int32)
        self.solved = np.zeros(self.rows.size, dtype=bool)
        self.taken = kinked_rows(self.fits, xy[self.rows], tool)
        self._solve(self.taken)
        self.given = np.zeros(len(xy), dtype=bool)
        self.given[self.rows[self.taken]] = True
        # distinct labels (>= 0) counted without sorting a label a smooth point
        self.flanks = int(np.count_nonzero(np.bincount(self.fits.labels)))
        self.near = np.zeros(len(xy), dtype=bool)  # the axis zone leaves these to it
        self.near[self.rows] = True

    def _solve(self, wanted: np.ndarray) -> None:
        """The envelope at the rows ``wanted`` (a mask over ``rows``) not solved yet."""
        todo = np.flatnonzero(wanted & ~self.solved)
        if todo.size:
            env = envelope_heights(self.fits, self.xy[self.rows[todo]], self.tool)
            self.z[todo], self.contact[todo], self.kind[todo] = env.z, env.contact, env.kind
            self.solved[todo] = True

    def _take(self, values: np.ndarray, wanted: np.ndarray) -> None:
        self._solve(wanted)
        values[self.rows[wanted], 0] = self.z[wanted]
        values[self.rows[wanted], 1:] = self.contact[wanted]
        self.taken |= wanted

    def within(self, values: np.ndarray, xy: np.ndarray, radius: float) -> None:
        """Its heights, in place, at its spiral points inside the axis zone: there the
        interpolation is not to be trusted, and the zone's exact solve, whose fits may
        straddle the kink, left them to the envelope."""
        self._take(values, (np.hypot(xy[self.rows, 0], xy[self.rows, 1]) < radius)
                   & ~self.taken)

    def fill(self, values: np.ndarray, rest: np.ndarray, sources: np.ndarray) -> None:
        """The envelope's heights, in place, at the spiral points it answers for: those
        ``given`` and those of ``rest`` whose interpolation leaned on crossed or torn tool
        centers (``sources``: theirs)."""
        self._take(values, self.taken.copy())
        leaned = np.zeros(len(values), dtype=bool)
        leaned[rest[self.folded[sources].any(axis=1)]] = True
        self._take(values, leaned[self.rows] & ~self.taken)

    def as_stats(self) -> dict:
        kinds = np.bincount(self.kind[self.taken], minlength=len(KINDS))
        return {"envelope_points": int(self.taken.sum()), "flanks": self.flanks,
                **{f"{kind}_contacts": int(n) for kind, n in zip(KINDS, kinds)}}


def renamed(neighbours: Optional[int], neighbors: Optional[int]) -> Optional[int]:
    """``neighbors``, the old spelling, still works for a while."""
    if neighbors is not None:
        warnings.warn("neighbors= is deprecated; spell it neighbours=", DeprecationWarning,
                      stacklevel=3)
        return neighbours if neighbours is not None else neighbors
    return neighbours


