"""Plain data types shared by every step: clouds, the tool, the spiral, the tool path.

Lengths are in mm and angles in degrees, as in the project conventions.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal, Optional

import numpy as np

from .errors import ToolpathParameterError

CloudKind = Literal["grid", "spiral", "scattered"]
CLOUD_KINDS = ("grid", "spiral", "scattered")


@dataclass(frozen=True)
class GridInfo:
    """The Cartesian lattice a gridded cloud's points lie on.

    Attributes
    ----------
    origin : (float, float)
        x and y of the node (0, 0), mm.
    spacing : (float, float)
        Node spacing dx, dy, mm.
    shape : (int, int)
        Number of nodes (ny, nx) of the lattice's bounding box; not every node needs a point.
    """

    origin: tuple[float, float]
    spacing: tuple[float, float]
    shape: tuple[int, int]


@dataclass
class Cloud:
    """Points of an optical surface z = f(x, y).

    Attributes
    ----------
    points : ndarray, shape (N, 3), float64
        x, y, z in mm, workpiece frame W. Rows with NaN are dropouts; the pipeline drops them.
    kind : {"grid", "spiral", "scattered"}
        How the points were taken: an interferometer grid, a spiral probe scan (points in scan
        order), or scattered points (CAD export, quasi-random sets).
    grid : GridInfo or None
        The lattice of a gridded cloud.
    attrs : dict
        Free metadata carried to and from files (source, surface description, ...).
    """

    points: np.ndarray
    kind: CloudKind = "scattered"
    grid: Optional[GridInfo] = None
    attrs: dict = field(default_factory=dict)

    def __post_init__(self):
        self.points = np.ascontiguousarray(self.points, dtype=np.float64)
        if self.points.ndim != 2 or self.points.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3), got {self.points.shape}")
        if self.kind not in CLOUD_KINDS:
            raise ValueError(f"kind must be one of {CLOUD_KINDS}, got {self.kind!r}")

    def __len__(self) -> int:
        return self.points.shape[0]


@dataclass(frozen=True)
class Tool:
    """Round-nose diamond tool.

    Attributes
    ----------
    radius : float
        Nose radius r_T, mm, > 0.
    rake_angle : float
        Rake angle beta, degrees.
    """

    radius: float = 1.0
    rake_angle: float = 0.0

    def __post_init__(self):
        if not np.isfinite(self.radius) or self.radius <= 0:
            raise ToolpathParameterError(f"tool radius must be > 0 mm, got {self.radius}")
        if not np.isfinite(self.rake_angle) or abs(self.rake_angle) >= 90:
            raise ToolpathParameterError(
                f"rake angle must lie in (-90, 90) degrees, got {self.rake_angle}")


@dataclass(frozen=True)
class Spiral:
    """Steady-X spiral: constant radial feed per spindle revolution.

    The tool-center radius is rho(phi) = r_out - feed * phi / 360, phi the spindle angle swept
    since the start in degrees; C = start_angle + direction * phi and the tool center sits at
    polar angle theta = -C.

    Attributes
    ----------
    r_out : float or None
        Start radius, mm. None: the largest radius the tool-center cloud covers.
    r_in : float
        End radius, mm (0: the path ends on the spindle axis).
    feed : float
        Radial feed per revolution, mm/rev, > 0.
    angle_step : float
        Spindle angle between points, degrees, > 0.
    max_arc_length : float or None
        Optional cap on the arc length between points, mm; it shortens the angle step where
        rho * angle_step would exceed it.
    start_angle : float
        C at the first point, degrees.
    direction : {1, -1}
        Sense of the spindle: C grows (+1) or falls (-1) along the path.
    """

    r_out: Optional[float] = None
    r_in: float = 0.0
    feed: float = 0.01
    angle_step: float = 1.0
    max_arc_length: Optional[float] = None
    start_angle: float = 0.0
    direction: int = 1

    def __post_init__(self):
        if not np.isfinite(self.feed) or self.feed <= 0:
            raise ToolpathParameterError(f"feed must be > 0 mm/rev, got {self.feed}")
        if not np.isfinite(self.angle_step) or self.angle_step <= 0:
            raise ToolpathParameterError(f"angle step must be > 0 degrees, got {self.angle_step}")
        if self.max_arc_length is not None and not self.max_arc_length > 0:
            raise ToolpathParameterError(
                f"maximum arc length must be > 0 mm, got {self.max_arc_length}")
        if self.r_in < 0:
            raise ToolpathParameterError(f"r_in must be >= 0 mm, got {self.r_in}")
        if self.r_out is not None and not self.r_out > self.r_in:
            raise ToolpathParameterError(
                f"r_out ({self.r_out} mm) must be larger than r_in ({self.r_in} mm)")
        if self.direction not in (1, -1):
            raise ToolpathParameterError(f"direction must be +1 or -1, got {self.direction}")

    @property
    def outer(self) -> float:
        """r_out, which a path's spiral always has (None only until the cloud resolves it)."""
        if self.r_out is None:
            raise ToolpathParameterError("spiral.r_out must be set (mm)")
        return self.r_out


TOOLPATH_COLUMNS = ("c", "x", "y", "z", "X", "Z", "cx", "cy", "cz")


@dataclass
class RunStats:
    """What a tool-path run did, the same for in-memory and tiled runs.

    Counts of points (read, dropped as NaN/inf, used), the method (``interp``, ``normals``,
    ``neighbours``), the spiral (its points, the radius the cloud covers), how the heights were
    found (``non_delaunay_points``: linear queries settled by a local Delaunay patch;
    ``axis_contact_points`` within ``axis_zone_radius`` mm of the axis: exact contact solves),
    seconds per step and in all; ``check``: the cut check's findings, when asked; ``folds``:
    where the tool-center cloud crosses or tears (:mod:`tpkern.method.folds`); ``tiles``:
    a tiled run's tiles, halos, scheduler and resumed work; ``edge``: the measured tool
    edge's lift (:mod:`tpkern.method.tool_edge`).
    """

    points_read: int = 0
    points_dropped: int = 0
    points_used: int = 0
    interp: str = ""
    normals: str = ""
    neighbours: int = 0
    smooth_radius: Optional[float] = None
    covered_radius: float = 0.0
    spiral_points: int = 0
    non_delaunay_points: int = 0
    axis_contact_points: int = 0
    axis_zone_radius: float = 0.0
    seconds: dict = field(default_factory=dict)
    seconds_total: float = 0.0
    check: Optional[dict] = None
    folds: Optional[dict] = None
    tiles: Optional[dict] = None
    edge: Optional[dict] = None

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Optional[dict]) -> "RunStats":
        """From a store's record (older files spell ``neighbors``; unknown keys are dropped)."""
        values = dict(values or {})
        if "neighbors" in values:
            values.setdefault("neighbours", values.pop("neighbors"))
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in known})


@dataclass
class ToolPath:
    """A steady-X tool path and its cutter contact points.

    Attributes
    ----------
    c : ndarray (M,)
        Spindle angle C, degrees, continuous (not wrapped).
    x, y, z : ndarray (M,)
        Tool center in the workpiece frame W, mm.
    X, Z : ndarray (M,)
        Machine values: X the tool-center radius (radial slide), Z the tool tip
        (z - tool radius), mm.
    cx, cy, cz : ndarray (M,)
        Cutter contact points on the surface, mm.
    tool : Tool
    spiral : Spiral
        The spiral with r_out resolved.
    stats : RunStats
        Points read and dropped, time per step (s), and the like.
    """

    c: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    X: np.ndarray
    Z: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    cz: np.ndarray
    tool: Tool = field(default_factory=Tool)
    spiral: Spiral = field(default_factory=Spiral)
    stats: RunStats = field(default_factory=RunStats)

    def __len__(self) -> int:
        return self.c.shape[0]

    def columns(self) -> dict[str, np.ndarray]:
        """The arrays by their column name, in file order."""
        return {name: getattr(self, name) for name in TOOLPATH_COLUMNS}

    def rows(self, start: int, stop: Optional[int]) -> "ToolPath":
        """The points start:stop as a tool path (same tool, spiral and stats)."""
        return ToolPath(**{name: values[start:stop] for name, values in self.columns().items()},
                        tool=self.tool, spiral=self.spiral, stats=self.stats)

    def summary(self) -> "PathSummary":
        """What a program header needs, without the points in between."""
        return PathSummary(tool=self.tool, spiral=self.spiral, points=len(self),
                           angle_step=typical_angle_step(self.c, self.spiral.angle_step),
                           first=self.rows(0, 1), last=self.rows(len(self) - 1, None),
                           stats=self.stats)


def typical_angle_step(c: np.ndarray, default: float) -> float:
    """The median spindle-angle step of a path, degrees (an arc cap makes the steps vary)."""
    steps = np.abs(np.diff(c))
    return float(np.median(steps)) if steps.size else float(default)


@dataclass(frozen=True)
class PathSummary:
    """A tool path as a program header and footer see it: its size, ends and step.

    Streaming writers get this instead of the whole path (paths of 10^7+ points are written
    block by block). ``first`` and ``last`` are one-point tool paths.
    """

    tool: Tool
    spiral: Spiral
    points: int
    angle_step: float
    first: "ToolPath"
    last: "ToolPath"
    stats: RunStats = field(default_factory=RunStats)
