"""What the controller executes between the programmed points: trajectory models.

A program's interpolated section is a sequence of axis positions S_0 ... S_n, one segment of
time T between consecutive ones (the spindle angle step at the spindle speed). Controllers
move between them in one of three ways; every NC dialect declares which (``NCDialect.
trajectory``):

``linear``  (G01) straight lines in X, Z and C: each axis linear in time within a segment.
``bspline`` (Power PMAC ``spline{T}``) the uniform cubic B-spline whose control points are the
            programmed points: it passes through the way points (S(n-1) + 4 S(n) + S(n+1)) / 6,
            inside the points. The controller adds a zero-distance segment of time T at each
            end, so it starts and stops at rest: the control polygon is the sequence with its
            first and last points repeated twice more (a stop S-curve at each end, and the end
            way points (5 S_0 + S_1) / 6 and (S_{n-1} + 5 S_n) / 6).
``hermite`` (Power PMAC ``pvt{T}``) one cubic per segment from (S_k, V_k) to (S_k+1, V_k+1):
            through every point with the programmed velocities.

The models act on each axis alone and commute with affine changes of an axis (sign, offset),
so they are evaluated in the tool path's own units: X the tool-center radius (mm), Z the tool
tip (mm), C the spindle angle (degrees). Within the cut X is an affine function of C (steady-X)
in every model, so the executed tool center stays on the spiral and only Z can err.

:func:`programmed_axes` builds the sequence a dialect writes: the path, pre-compensated for a
B-spline controller (``exact``: the tridiagonal inverse, so the way points equal the path;
``3pt``: the local filter (-S(n-1) + 8 S(n) - S(n+1)) / 6), with a lead-in and lead-out around
the cut for B-spline and PVT (see :func:`lead_in_out`), and C^2-spline velocities for PVT.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..errors import ToolpathParameterError
from ..types import ToolPath

TRAJECTORIES = ("linear", "bspline", "hermite")
PRECOMPENSATIONS = ("exact", "3pt", "none")
AXES = ("X", "Z", "C")

LEAD_POINTS = 16        # points of the lead-in and of the lead-out (ringing decays 0.27 per point)
LEAD_LIFT_MM = 0.05     # Z rises at least this much over a lead, away from the part


@dataclass
class AxisProgram:
    """The interpolated section of a program: what the controller moves through.

    Attributes
    ----------
    X, Z, C : ndarray (n + 1,)
        Programmed positions S_0 ... S_n in path units (mm, mm tip, degrees). The section
        starts from S_0 (the plunge ends there, at rest) and moves through S_1 ... S_n.
    VX, VZ, VC : ndarray (n + 1,) or None
        Programmed velocities for ``hermite`` (units per second), None otherwise.
    segment_s : float
        Time T of every segment, s.
    trajectory : str
        One of :data:`TRAJECTORIES`.
    cut : (int, int)
        Knots k0, k1 of the cut: the executed motion follows the path from knot k0 to knot k1
        (the path's point i sits at knot k0 + i); knots outside are the lead-in and lead-out.
    precompensate : str
        What was applied for ``bspline`` ("none" for the other models).
    durations : ndarray (knots - 1,) or None
        Seconds of each segment where they differ (a timed ``linear`` or ``hermite``
        program, tpkern.controller.timed); None: every segment takes ``segment_s``.
    timing : dict or None
        A timed program's schedule facts (cycle time, the constant speed's, rpm range).
    """

    X: np.ndarray
    Z: np.ndarray
    C: np.ndarray
    segment_s: float
    trajectory: str
    cut: tuple[int, int]
    precompensate: str = "none"
    VX: Optional[np.ndarray] = None
    VZ: Optional[np.ndarray] = None
    VC: Optional[np.ndarray] = None
    durations: Optional[np.ndarray] = None
    timing: Optional[dict] = None

    def __len__(self) -> int:
        return self.X.shape[0]

    @property
    def amplifies_noise(self) -> bool:
        """Exact pre-compensation inverts the B-spline's smoothing: point-to-point noise of
        the path comes out up to 3x larger in the programmed points."""
        return self.precompensate == "exact"

    @property
    def stepped(self) -> bool:
        """Straight lines between the points: each segment at its own constant velocity (the
        velocity steps at every point; the axes' acceleration limits decide the rest)."""
        return self.trajectory == "linear"

    def positions(self, axis: str) -> np.ndarray:
        return getattr(self, axis)

    def velocities(self, axis: str) -> np.ndarray:
        """An axis's velocities, where the trajectory carries them (hermite)."""
        found = getattr(self, "V" + axis)
        if found is None:
            raise ValueError(f"a {self.trajectory} program carries no velocities")
        return found

    @property
    def knots(self) -> int:
        """Number of knots of the executed motion, lead segments and stop S-curves included."""
        return len(self) + (2 if self.trajectory == "bspline" else 0)

    def segment_times(self) -> np.ndarray:
        """Seconds of every segment between consecutive knots."""
        if self.durations is not None:
            return self.durations
        return np.full(self.knots - 1, self.segment_s)

    def knot_times(self) -> np.ndarray:
        """Time of every knot from the section's start, s."""
        return np.concatenate([[0.0], np.cumsum(self.segment_times())])

    @property
    def cycle_s(self) -> float:
        """Seconds the section takes, leads and the B-spline's end segments included."""
        return float(self.segment_times().sum())

    @property
    def lead_points(self) -> int:
        """Points of the lead-in (and of the lead-out) around the cut."""
        return self.cut[0] - (1 if self.trajectory == "bspline" else 0)


def one_segment_time(trajectory: str) -> bool:
    """A uniform B-spline controller: every move in one segment time (a timed program
    varies the angle step instead, tpkern.controller.timed)."""
    return trajectory == "bspline"


def programs_velocities(trajectory: str) -> bool:
    """PVT: the program states a velocity at every point."""
    return trajectory == "hermite"


def timing_words(trajectory: str) -> str:
    """How a timed program of this model states its times, for its header."""
    return {"bspline": "one spline segment time for every move; the angle step varies with "
                       "the schedule (never above the path's)",
            "hermite": "every move states its own time: pvt{ms} before its X:V Z:V C:V",
            "linear": "every block states its own time: G93 F = 1 / minutes"}[trajectory]


def check_trajectory(name: str) -> str:
    if name not in TRAJECTORIES:
        raise ToolpathParameterError(f"trajectory model must be one of {', '.join(TRAJECTORIES)}, "
                                     f"got {name!r}")
    return name


def check_precompensation(name: str) -> str:
    if name not in PRECOMPENSATIONS:
        raise ToolpathParameterError(
            f"pre-compensation must be one of {', '.join(PRECOMPENSATIONS)}, got {name!r}")
    return name


# --- pre-compensation for B-spline controllers ---------------------------------------------------

def way_points(control: np.ndarray) -> np.ndarray:
    """Way points (S(n-1) + 4 S(n) + S(n+1)) / 6 of a B-spline section, ends duplicated."""
    s = np.asarray(control, dtype=np.float64)
    padded = np.concatenate([s[:1], s, s[-1:]])
    return (padded[:-2] + 4.0 * padded[1:-1] + padded[2:]) / 6.0


def precompensate_exact(target: np.ndarray) -> np.ndarray:
    """Control points whose way points equal ``target``: the tridiagonal (1, 4, 1) / 6 system
    with end rows (5 P_0 + P_1) / 6 and (P_{n-1} + 5 P_n) / 6 that match the duplicated ends."""
    from scipy.linalg import solve_banded

    x = np.asarray(target, dtype=np.float64)
    n = x.shape[0]
    if n < 2:
        return x.copy()
    bands = np.empty((3, n))
    bands[0, :] = 1.0 / 6.0
    bands[1, :] = 4.0 / 6.0
    bands[2, :] = 1.0 / 6.0
    bands[1, 0] = bands[1, -1] = 5.0 / 6.0
    return solve_banded((1, 1), bands, x, check_finite=False)


def precompensate_3pt(target: np.ndarray) -> np.ndarray:
    """The local pre-filter (-S(n-1) + 8 S(n) - S(n+1)) / 6, ends duplicated: way points then
    differ from the target by the fourth difference / 36 (a sampled sine of phase step t keeps
    (8 + 2 cos t - cos^2 t) / 9 of its amplitude instead of (2 + cos t) / 3)."""
    s = np.asarray(target, dtype=np.float64)
    padded = np.concatenate([s[:1], s, s[-1:]])
    return (-padded[:-2] + 8.0 * padded[1:-1] - padded[2:]) / 6.0


def precompensate(target: np.ndarray, method: str) -> np.ndarray:
    check_precompensation(method)
    if method == "exact":
        return precompensate_exact(target)
    if method == "3pt":
        return precompensate_3pt(target)
    return np.asarray(target, dtype=np.float64).copy()


def spline_velocities(positions: np.ndarray, segment_s: float) -> np.ndarray:
    """Velocities at the knots of the C^2 cubic spline through ``positions`` (one every
    ``segment_s`` seconds), at rest at both ends (clamped): what PVT needs to run a C^2 path."""
    from scipy.interpolate import CubicSpline

    s = np.asarray(positions, dtype=np.float64)
    if s.shape[0] < 2:
        return np.zeros_like(s)
    t = np.arange(s.shape[0]) * segment_s
    return CubicSpline(t, s, bc_type="clamped").derivative()(t)


# --- the sequence a dialect writes ---------------------------------------------------------------

def lead_in_out(X: np.ndarray, Z: np.ndarray, C: np.ndarray, feed: float) -> tuple[dict, dict]:
    """Lead-in and lead-out positions around the cut, for controllers that start and stop
    with their own curves (B-spline, PVT).

    Each lead has :data:`LEAD_POINTS` points at the path's angle step. Lead-in: the spiral
    continued outward before the first cut point (radius beyond r_out, C before its start);
    lead-out: C turning on at the same rate with X held at the last radius (beyond it the
    spiral would cross the axis). Z follows the path's own expansion at its end to third
    order (the cubic through its last four points), so Z joins the cut with its slope,
    curvature and third derivative, and rises above it by lift (j / N)^4, lift =
    max(LEAD_LIFT_MM, twice the fourth-order term the expansion leaves out over the lead).
    The controller's start and stop curves run in the air, and the exact pre-compensation,
    which rings where a sequence changes law (it decays by 2 - sqrt(3) per point), sees no
    corner at the cut's ends.
    """
    n = C.shape[0]
    if n < 2:
        raise ToolpathParameterError("a program needs at least 2 path points")
    step = float(np.abs(C[1] - C[0]))
    count = LEAD_POINTS
    j = np.arange(1, count + 1, dtype=np.float64)
    sense = np.sign(C[-1] - C[0])
    radial_per_step = feed * step / 360.0

    def beyond(z: np.ndarray) -> np.ndarray:
        """Z continued past z[0] (z runs away from the end) and lifted: the cubic through
        z[3] ... z[0] continued (Newton's backward form) plus lift (j / N)^4, the lift twice
        the fourth-order term the cubic leaves out over the lead."""
        d = np.zeros(5)
        d[:min(5, z.shape[0])] = z[:5]
        nabla = [np.diff(d[::-1], m)[-1] if z.shape[0] > m else 0.0 for m in range(5)]
        fourth = abs(nabla[4]) * (count + 3) * (count + 2) * (count + 1) * count / 24.0
        lift = max(LEAD_LIFT_MM, 2.0 * fourth)
        return (z[0] + nabla[1] * j + nabla[2] * j * (j + 1) / 2.0
                + nabla[3] * j * (j + 1) * (j + 2) / 6.0 + lift * (j / count) ** 4)

    lead_in = {"X": (X[0] + radial_per_step * j)[::-1],
               "C": (C[0] - sense * step * j)[::-1],
               "Z": beyond(Z)[::-1]}
    lead_out = {"X": np.full(count, float(X[-1])),
                "C": C[-1] + sense * step * j,
                "Z": beyond(Z[::-1])}
    return lead_in, lead_out


def programmed_axes(path: ToolPath, trajectory: str, segment_s: float,
                    precompensation: str = "exact") -> AxisProgram:
    """The interpolated section a dialect of ``trajectory`` writes for ``path``
    (see :func:`axis_program`)."""
    return axis_program(path.X, path.Z, path.c, path.spiral.feed, trajectory, segment_s,
                        precompensation)


def axis_program(X: np.ndarray, Z: np.ndarray, C: np.ndarray, feed: float, trajectory: str,
                 segment_s: float, precompensation: str = "exact") -> AxisProgram:
    """The interpolated section a dialect of ``trajectory`` writes for the path X, Z, C.

    ``linear``: the path's points themselves. ``bspline``: lead-in + path + lead-out,
    pre-compensated as asked (``exact``, ``3pt`` or ``none``). ``hermite``: lead-in + path +
    lead-out with the velocities of the clamped C^2 spline through them.
    """
    check_trajectory(trajectory)
    if not segment_s > 0:
        raise ToolpathParameterError(f"segment time must be > 0 s, got {segment_s}")
    columns = {"X": np.asarray(X, float), "Z": np.asarray(Z, float), "C": np.asarray(C, float)}
    n = columns["C"].shape[0]
    if trajectory == "linear":
        return AxisProgram(columns["X"], columns["Z"], columns["C"], segment_s=segment_s,
                           trajectory=trajectory, cut=(0, n - 1))
    lead_in, lead_out = lead_in_out(columns["X"], columns["Z"], columns["C"], feed)
    first = lead_in["X"].shape[0]
    sequence = {a: np.concatenate([lead_in[a], columns[a], lead_out[a]]) for a in AXES}
    if trajectory == "bspline":
        check_precompensation(precompensation)
        # knot k of the executed B-spline is way point k - 1 of the sequence (knot 0: at rest)
        pre = {a: precompensate(sequence[a], precompensation) for a in AXES}
        return AxisProgram(pre["X"], pre["Z"], pre["C"], segment_s=segment_s,
                           trajectory=trajectory,
                           cut=(first + 1, first + n), precompensate=precompensation)
    v = {a: spline_velocities(sequence[a], segment_s) for a in AXES}
    return AxisProgram(sequence["X"], sequence["Z"], sequence["C"], VX=v["X"], VZ=v["Z"],
                       VC=v["C"], segment_s=segment_s, trajectory=trajectory,
                       cut=(first, first + n - 1))


# --- the executed motion -------------------------------------------------------------------------

def _bspline_control(program: AxisProgram, axis: str) -> np.ndarray:
    s = program.positions(axis)
    return np.concatenate([s[:1], s[:1], s, s[-1:], s[-1:]])


def executed(program: AxisProgram, knot: np.ndarray, axis: str, derivative: int = 0) -> np.ndarray:
    """Executed position of ``axis`` (or its time derivative 1, 2, 3) at knot times ``knot``.

    ``knot`` is time in segments from the section's start: knot k is point S_k for linear
    and hermite, and way point k - 1 of the control points for bspline (knot 0 and the last
    knot are the rests before and after the added zero-distance segments).
    """
    u = np.asarray(knot, dtype=np.float64)
    last = program.knots - 1
    if np.any(u < 0) or np.any(u > last):
        raise ToolpathParameterError(f"knot times must lie in [0, {last}]")
    k = np.minimum(np.floor(u).astype(np.int64), last - 1)
    f = u - k
    T = program.segment_s if program.durations is None else program.durations[k]
    scale = T ** -derivative
    if program.trajectory == "linear":
        s = program.positions(axis)
        if derivative == 0:
            return s[k] + f * (s[k + 1] - s[k])
        if derivative == 1:
            return (s[k + 1] - s[k]) / T
        return np.zeros_like(u)
    if program.durations is not None and program.trajectory == "bspline":
        raise ToolpathParameterError("a B-spline program runs every segment in one time")
    if program.trajectory == "bspline":
        c = _bspline_control(program, axis)
        p0, p1, p2, p3 = c[k], c[k + 1], c[k + 2], c[k + 3]
        # uniform cubic B-spline in power form: a + b f + c f^2 + d f^3
        a = (p0 + 4.0 * p1 + p2) / 6.0
        b = (p2 - p0) / 2.0
        cc = (p0 - 2.0 * p1 + p2) / 2.0
        d = (-p0 + 3.0 * p1 - 3.0 * p2 + p3) / 6.0
    else:
        s, v = program.positions(axis), program.velocities(axis)
        p0, p1 = s[k], s[k + 1]
        m0, m1 = v[k] * T, v[k + 1] * T
        a, b = p0, m0
        cc = 3.0 * (p1 - p0) - 2.0 * m0 - m1
        d = 2.0 * (p0 - p1) + m0 + m1
    if derivative == 0:
        return a + f * (b + f * (cc + f * d))
    if derivative == 1:
        return (b + f * (2.0 * cc + 3.0 * f * d)) * scale
    if derivative == 2:
        return (2.0 * cc + 6.0 * f * d) * scale
    if derivative == 3:
        return 6.0 * d * scale
    raise ToolpathParameterError("derivative must be 0, 1, 2 or 3")


def cut_knots(program: AxisProgram, subsamples: int, skip_degrees: float = 0.0,
              path_c: Optional[np.ndarray] = None) -> np.ndarray:
    """Knot times that sample the cut: ``subsamples`` per segment, the first
    ``skip_degrees`` of spindle angle left out (needs ``path_c``)."""
    k0, k1 = program.cut
    first = k0
    if skip_degrees and path_c is not None:
        swept = np.abs(path_c - path_c[0])
        first = k0 + int(np.searchsorted(swept, skip_degrees))
    if first >= k1:
        return np.array([float(k0)])
    return first + np.arange((k1 - first) * subsamples + 1) / subsamples


# --- how far the executed cut lies from the path -------------------------------------------------

REFERENCE_POINTS = 8  # the reference between points: the degree-7 polynomial through 8 of them


def path_between_points(c: np.ndarray, z: np.ndarray, c_query: np.ndarray) -> np.ndarray:
    """The path's height at spindle angles ``c_query``: the polynomial through the 8 path
    points around each query (in C), an O(h^8) reference between the points.

    The path's points are the exact tool-center heights (to ~0.01 nm); between them the
    spiral's height is smooth wherever the surface is, so this is the height the tool should
    have there, to well below the error of any controller model (O(h^2) or O(h^4)).

    The polynomial is taken in Newton's form: the divided differences of each window of 8
    points the queries use, once, then Horner's rule at each query (8 products where
    Lagrange's basis takes 56, and many queries share a window). Against the same polynomial
    in exact rational arithmetic it is within a unit or two in the heights' last place
    (4e-10 nm at 2 mm; tests/test_trajectory.py).
    """
    c = np.asarray(c, float)
    z = np.asarray(z, float)
    order = 1.0 if c[-1] >= c[0] else -1.0
    cs = c * order
    q = np.asarray(c_query, float) * order
    n = cs.shape[0]
    m = min(REFERENCE_POINTS, n)
    window = np.clip(np.searchsorted(cs, q) - m // 2, 0, n - m)
    # only the windows the queries use (callers ask block by block along the path)
    first = int(window.min(initial=0))
    last = int(window.max(initial=0)) + m
    window = window - first
    nodes = np.lib.stride_tricks.sliding_window_view(cs[first:last], m)  # w: w ... w + m - 1
    coef = np.lib.stride_tricks.sliding_window_view(z[first:last], m).copy()
    for level in range(1, m):  # divided differences of those windows, in place from the top
        coef[:, level:] = (coef[:, level:] - coef[:, level - 1:-1]) / (
            nodes[:, level:] - nodes[:, :m - level])
    out = np.empty_like(q)
    for start in range(0, q.shape[0], 1 << 18):
        part = slice(start, start + (1 << 18))
        w, x = window[part], q[part]
        total = coef[w, m - 1]
        for k in range(m - 2, -1, -1):
            total = total * (x - nodes[w, k]) + coef[w, k]
        out[part] = total
    return out


def segment_errors(path: ToolPath, program: AxisProgram, subsamples: int = 8,
                   decimals: Optional[int] = None) -> np.ndarray:
    """Largest |executed Z - path height at the executed C| in each cut segment, nm.

    With ``decimals`` the program's positions are rounded first, as the written program holds
    them. Segment i runs from the path's point i to point i + 1.
    """
    if decimals is not None:
        program = rounded(program, decimals)
    k0, k1 = program.cut
    out = np.empty(k1 - k0)
    block = 1 << 16  # segments per pass
    for first in range(0, k1 - k0, block):
        count = min(block, k1 - k0 - first)
        knots = (k0 + first + np.arange(count)[:, None]
                 + np.arange(subsamples + 1)[None, :] / subsamples).ravel()
        e = executed(program, knots, "Z") - path_between_points(
            path.c, path.Z, executed(program, knots, "C"))
        out[first:first + count] = np.abs(e).reshape(count, subsamples + 1).max(axis=1)
    return out * 1e6


def executed_errors(path: ToolPath, program: AxisProgram, subsamples: int = 8,
                    decimals: Optional[int] = None, skip_degrees: float = 0.0) -> dict:
    """Predicted executed error of a program over the cut, nm: the executed Z minus the path's
    height at the executed C, ``subsamples`` per segment, the first ``skip_degrees`` of
    spindle angle left out. Returns e_max, e_mean, where the largest lies (radius, mm) and
    how many samples were taken."""
    if decimals is not None:
        program = rounded(program, decimals)
    knots = cut_knots(program, subsamples, skip_degrees, path.c)
    e = np.empty(knots.shape[0])
    for start in range(0, knots.shape[0], 1 << 20):
        part = knots[start:start + (1 << 20)]
        e[start:start + part.shape[0]] = np.abs(executed(program, part, "Z") - path_between_points(
            path.c, path.Z, executed(program, part, "C"))) * 1e6
    worst = int(np.argmax(e))
    return {"e_max": float(e.max()), "e_mean": float(e.mean()),
            "worst_radius_mm": float(executed(program, knots[worst:worst + 1], "X")[0]),
            "samples": int(e.size)}


def rounded(program: AxisProgram, decimals: int) -> AxisProgram:
    """The program as written with ``decimals`` decimals (positions and velocities)."""
    import dataclasses

    program = dataclasses.replace(program, X=np.round(program.X, decimals),
                                  Z=np.round(program.Z, decimals),
                                  C=np.round(program.C, decimals))
    if program.VX is None:
        return program
    return dataclasses.replace(program, VX=np.round(program.velocities("X"), decimals),
                               VZ=np.round(program.velocities("Z"), decimals),
                               VC=np.round(program.velocities("C"), decimals))


NOISE_WARN_NM = 1.0  # point-to-point noise in a path above which exact pre-compensation warns


def path_noise_nm(z: np.ndarray) -> float:
    """Point-to-point noise of a path's Z, nm: the robust spread of its sixth difference
    scaled to white noise (std(D6) = sqrt(924) sigma). A smooth path's sixth difference is
    ~(k h)^6 of its amplitude, far below; measurement noise that went into the path is not."""
    z = np.asarray(z, float)
    if z.shape[0] < 16:
        return 0.0
    d6 = np.diff(z, 6)
    mad = np.median(np.abs(d6 - np.median(d6)))
    return float(1.4826 * mad / math.sqrt(924.0) * 1e6)


# how the executed error falls with the angle step, by model: linear and the raw B-spline
# err by the second difference (h^2), pre-compensated B-splines and the C^2 PVT by the fourth
ERROR_ORDER = {("linear", "none"): 2, ("bspline", "none"): 2, ("bspline", "3pt"): 4,
               ("bspline", "exact"): 4, ("hermite", "none"): 4}


def error_order(trajectory: str, precompensation: str) -> int:
    return ERROR_ORDER[(trajectory, precompensation if trajectory == "bspline" else "none")]


def error_kind(trajectory: str, precompensation: str) -> str:
    """Why a model's executed error falls as it does with the step: "linear" (the chord,
    h^2), "bspline-none" (a B-spline through the raw points, h^2), "other"."""
    if trajectory == "linear":
        return "linear"
    if trajectory == "bspline" and precompensation == "none":
        return "bspline-none"
    return "other"


MOTION_WORDS = {"linear": "straight lines", "bspline": "B-spline", "hermite": "PVT cubics"}


def describe_motion(trajectory: str, precompensate: str = "none") -> str:
    """How a controller of this model moves between the points, in words."""
    words = MOTION_WORDS[trajectory]
    return f"{words}, pre-compensation {precompensate}" if trajectory == "bspline" else words


def advice(trajectory: str, precompensate: str, e_max_nm: float,
           tolerance: Optional[float]) -> list:
    """What to change where the executed error is above 1 nm and no budget was given."""
    if tolerance is not None or e_max_nm <= 1.0:
        return []
    better = (" or pre-compensate 'exact'" if trajectory == "bspline"
              and precompensate == "none" else "")
    return [f"the controller will cut up to {e_max_nm:.3g} nm off the path between the "
            f"points; give a tolerance (nm) to pick a step that keeps within a budget{better}"]
