"""Written programs read as their controllers read them: every move's time and speed from
the program's own words and the controller's documented units, nothing from tpkern's
writers or program model.

- Power PMAC (:func:`read_power_pmac`): ``linear`` moves at ``F`` (axis units per
  ``Coord[x].FeedTime`` ms over the feedrate axes X, Y, Z: C is not one) or with a move time
  ``tm`` (ms), whichever came last (both set ``Coord[x].Tm``); ``spline{T}`` and ``pvt{T}``
  moves of T ms each; PVT velocities in units per FeedTime. The points of a spline are the
  control points of a uniform cubic B-spline: between the knots of the run the controller
  is at the way points (P[k-1] + 4 P[k] + P[k+1]) / 6, which the moves inside a run report
  (the first and last move of a run, where the controller's end treatment decides, keep
  their programmed points and are marked ``ends``). FeedTime is the controller's
  setting (1000 ms as delivered), or a ``Coord[n].FeedTime=`` the program sets.
- RS-274/NGC as LinuxCNC reads it (:func:`read_gcode`): the modal G93 (F = 1 / the block's
  minutes), G94 (F in units per minute of the X-Z motion, or of C where X and Z stand
  still) and G95 (F per spindle revolution along the X-Z line: the spindle's speed from
  G97 S rpm, or G96 S m/min of surface speed up to D rpm at the move's radius); G00 is a
  rapid, at the machine's own speed (no time). LinuxCNC's interpreter raises an inverse-time
  rate below 0.1 units/min to 0.1 (``rate = MAX(0.1, length * F)``, interp_inverse.cc):
  ``inverse_time_floor`` reads a program as LinuxCNC does.

:func:`check_units` turns the moves into what a machinist asked for: the approach, plunge
and retract speeds, the cut's radial feed per revolution or its spindle rate, and the cycle
time the header states.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

AS_DELIVERED_FEED_TIME_MS = 1000.0  # Power PMAC's Coord[x].FeedTime on a new controller
LINUXCNC_INVERSE_TIME_FLOOR = 0.1   # units/min: LinuxCNC's least G93 rate
# Power PMAC's move modes, as the reader names its moves
LINEAR, RAPID, SPLINE, PVT = "linear", "rapid", "spline", "pvt"
NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
PMAC_TOKEN = re.compile(rf"(open\s+\w+(?:\s+\d+)?|close|abs|inc|linear|rapid|"
                        rf"spline(?:{NUMBER})?|pvt(?:{NUMBER})?|tm{NUMBER}|F{NUMBER}|"
                        rf"Coord\[\d+\]\.FeedTime\s*=\s*{NUMBER}|"
                        rf"[XYZC]{NUMBER}(?::{NUMBER})?)", re.IGNORECASE)
GCODE_WORD = re.compile(rf"([A-Z])\s*({NUMBER})", re.IGNORECASE)


@dataclass
class Move:
    """One move as the controller makes it.

    ``seconds`` is None for a rapid (the machine's own speed). ``rate`` is what the
    controller's feed means for this move: mm/s of the X-Z line for Power PMAC's F; for
    G-code the units-per-minute rate (LinuxCNC's SET_FEED_RATE) or, under G95, mm/rev.
    """

    kind: str                  # "rapid", "linear", "spline", "pvt", "feed"
    start: tuple
    end: tuple
    seconds: Optional[float]
    label: str = ""            # the comment on its line (approach, plunge, retract, ...)
    word: str = ""             # what set its time: F, tm, spline, pvt, G93, G94, G95
    rate: Optional[float] = None
    rpm: Optional[float] = None  # the spindle's speed at its start (G-code X-Z programs)
    velocity: Optional[tuple] = None  # a PVT move's end velocities, units per second
    ends: bool = False         # a spline run's first or last move

    @property
    def xz_length(self) -> float:
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    @property
    def speed(self) -> Optional[float]:
        """mm/s of the X-Z line."""
        if not self.seconds:
            return None
        return self.xz_length / self.seconds


@dataclass
class Program:
    moves: list
    comments: list = field(default_factory=list)
    feed_time_ms: Optional[float] = None  # Power PMAC

    def labelled(self, label: str) -> list:
        return [m for m in self.moves if m.label.startswith(label)]

    def section(self) -> list:
        """The moves between the (last) plunge and the (first) retract after it."""
        plunges = [i for i, m in enumerate(self.moves) if m.label.startswith("plunge")]
        start = plunges[0] + 1
        end = next(i for i, m in enumerate(self.moves) if i > start
                   and m.label.startswith("retract"))
        return self.moves[start:end]

    def passes(self) -> list:
        """Each plunge-to-retract section of a program of several passes."""
        out: list = []
        current: Optional[list] = None
        for m in self.moves:
            if m.label.startswith("plunge"):
                current = []
            elif m.label.startswith("retract") and current is not None:
                out.append(current)
                current = None
            elif current is not None:
                current.append(m)
        return out


def read_power_pmac(text: str, feed_time_ms: float = AS_DELIVERED_FEED_TIME_MS) -> Program:
    """The moves of a Power PMAC program under ``Coord[x].FeedTime = feed_time_ms`` (or the
    FeedTime the program sets)."""
    position = {"X": 0.0, "Z": 0.0, "C": 0.0}
    mode, absolute = LINEAR, True
    timing: Optional[tuple] = None  # ("F", speed per FeedTime) or ("tm", ms)
    segment_ms: dict = {}
    moves, comments = [], []
    for raw in text.splitlines():
        code, _, comment = raw.partition("//")
        comment = comment.strip()
        if not code.strip():
            if comment:
                comments.append(comment)
            continue
        axes: dict = {}
        velocities: dict = {}
        for token in PMAC_TOKEN.findall(code):
            low = token.lower()
            if low.startswith(("open", "close")):
                continue
            if low in ("abs", "inc"):
                absolute = low == "abs"
            elif low in (LINEAR, RAPID):
                mode = low
            elif low.startswith((SPLINE, PVT)):
                name = SPLINE if low.startswith(SPLINE) else PVT
                mode = name
                if len(token) > len(name):
                    segment_ms[name] = float(token[len(name):])
            elif low.startswith("tm"):
                timing = ("tm", float(token[2:]))
            elif low.startswith("coord"):
                feed_time_ms = float(token.split("=")[1])
            elif low.startswith("f"):
                timing = ("F", float(token[1:]))
            else:
                axis = token[0].upper()
                value, _, velocity = token[1:].partition(":")
                axes[axis] = float(value)
                if velocity:
                    velocities[axis] = float(velocity)
        if not axes:
            continue
        start = (position["X"], position["Z"], position["C"])
        for axis, value in axes.items():
            position[axis] = value if absolute else position[axis] + value
        end = (position["X"], position["Z"], position["C"])
        move = Move(mode, start, end, None, comment)
        per_second = 1000.0 / feed_time_ms
        if mode == LINEAR:
            if timing is None:
                raise ValueError(f"a linear move with no F or tm before it: {raw!r}")
            move.word = timing[0]
            if timing[0] == "tm":
                move.seconds = timing[1] / 1e3
            else:
                move.rate = timing[1] * per_second  # mm/s
                length = move.xz_length
                if length == 0.0:
                    raise ValueError(f"a C-only linear move is timed by AltFeedRate, which "
                                     f"no program sets: {raw!r}")
                move.seconds = length / move.rate
        elif mode in (SPLINE, PVT):
            if mode not in segment_ms:
                raise ValueError(f"a {mode} move with no segment time: {raw!r}")
            move.word, move.seconds = mode, segment_ms[mode] / 1e3
            if mode == PVT:
                move.velocity = tuple(velocities.get(a, 0.0) * per_second for a in "XZC")
        moves.append(move)
    return Program(_spline_way_points(moves), comments, feed_time_ms)


def _spline_way_points(moves: list) -> list:
    """Each run of spline moves between its way points (see the module)."""
    k = 0
    while k < len(moves):
        if moves[k].kind != SPLINE:
            k += 1
            continue
        end = k
        while end < len(moves) and moves[end].kind == SPLINE:
            end += 1
        run = moves[k:end]
        control = np.array([run[0].start] + [m.end for m in run])  # P_0 ... P_n
        way = (control[:-2] + 4.0 * control[1:-1] + control[2:]) / 6.0  # W_1 ... W_(n-1)
        for i, move in enumerate(run):
            if i in (0, len(run) - 1):
                move.ends = True
            else:
                move.start, move.end = tuple(way[i - 1]), tuple(way[i])
        k = end
    return moves


def read_gcode(text: str, inverse_time_floor: Optional[float] = None) -> Program:
    """The moves of an RS-274/NGC program (radius mode, mm); with ``inverse_time_floor``
    (LINUXCNC_INVERSE_TIME_FLOOR) G93 rates below it are raised to it, as LinuxCNC does."""
    position = {"X": 0.0, "Z": 0.0, "C": 0.0}
    motion, feed_mode, feed = None, "G94", None
    spindle: dict = {"mode": "G97", "S": None, "D": None}
    moves, comments = [], []
    for raw in text.splitlines():
        comment = " ".join(re.findall(r"\(([^)]*)\)", raw))
        code = re.sub(r"\([^)]*\)", "", raw).split(";")[0]
        words = [(k.upper(), float(v)) for k, v in GCODE_WORD.findall(code)]
        if not words:
            if comment:
                comments.append(comment)
            continue
        axes: dict = {}
        block_feed = None
        for letter, value in words:
            if letter == "G":
                g = round(value, 1)
                if g in (0.0, 1.0):
                    motion = "rapid" if g == 0.0 else "feed"
                elif g in (93.0, 94.0, 95.0):
                    feed_mode = f"G{int(g)}"
                elif g in (96.0, 97.0):
                    spindle["mode"] = f"G{int(g)}"
            elif letter in "XZC":
                axes[letter] = value
            elif letter == "F":
                block_feed = value
            elif letter in "SD":
                spindle[letter] = value
        if block_feed is not None:
            feed = block_feed
        if not axes or motion is None:
            continue
        start = (position["X"], position["Z"], position["C"])
        position.update(axes)
        end = (position["X"], position["Z"], position["C"])
        move = Move(motion, start, end, None, comment, feed_mode)
        if motion == "feed":
            move.seconds, move.rate, move.rpm = _gcode_time(move, feed_mode, feed, block_feed,
                                                            spindle, raw, inverse_time_floor)
        moves.append(move)
    return Program(moves, comments)


def _gcode_time(move: Move, mode: str, feed, block_feed, spindle: dict, raw: str,
                floor: Optional[float]):
    """(seconds, the rate as LinuxCNC states it, rpm at the start) of a G01 block."""
    length = move.xz_length
    rotary = abs(move.end[2] - move.start[2])
    if mode == "G93":
        if block_feed is None:
            raise ValueError(f"G93 needs an F word on every G01 block: {raw!r}")
        travel = length if length > 0 else rotary
        rate = travel * block_feed
        if floor is not None and rate < floor:
            rate = floor
            return travel / rate * 60.0, rate, None
        return 60.0 / block_feed, rate, None
    if feed is None or feed <= 0:
        raise ValueError(f"a G01 block with no feed rate: {raw!r}")
    if mode == "G94":
        travel = length if length > 0 else rotary
        return travel / feed * 60.0, feed, None
    # G95: F per revolution along the block's line, the spindle's speed where the tool is
    x0, x1 = abs(move.start[0]), abs(move.end[0])
    rpm = spindle_rpm(x0, spindle)
    if length == 0.0:
        return 0.0, feed, rpm
    if x0 == x1:
        return length / (feed * rpm) * 60.0, feed, rpm
    # dt = dL / (F n) with dL = (L / |dx|) dx: integrate 1 / n(x) over the X travel
    minutes = length / abs(x1 - x0) * abs(_inverse_rpm_integral(x0, x1, spindle)) / feed
    return minutes * 60.0, feed, rpm


def spindle_rpm(radius: float, spindle: dict) -> float:
    """The spindle's rev/min at ``radius`` mm: G97 S, or G96 S (m/min) up to D."""
    if spindle["S"] is None:
        raise ValueError("G95 with no spindle speed")
    if spindle["mode"] == "G97":
        return spindle["S"]
    css = 1000.0 * spindle["S"] / (2.0 * math.pi * max(radius, 1e-300))
    return min(css, spindle["D"]) if spindle["D"] else css


def _inverse_rpm_integral(x0: float, x1: float, spindle: dict) -> float:
    """The integral of 1 / n(x) dx from x0 to x1 (x >= 0): n the cap inside the radius
    where constant surface speed reaches it, 1000 S / (2 pi x) outside."""
    if spindle["mode"] == "G97":
        return (x1 - x0) / spindle["S"]
    cap = spindle["D"] or math.inf
    knee = 1000.0 * spindle["S"] / (2.0 * math.pi * cap)

    def primitive(x: float) -> float:
        inner = min(x, knee)
        outer = max(x - knee, 0.0)
        return inner / cap + math.pi * ((knee + outer) ** 2 - knee ** 2) / (1000.0 * spindle["S"])

    return primitive(x1) - primitive(x0)


@dataclass
class Asked:
    """What the program was asked to do, in the machinist's terms."""

    feed: float                      # mm/rev, radial
    rpm: Optional[float] = None      # the spindle, where it is one speed
    plunge: Optional[float] = None   # mm/s, at most
    approach: Optional[float] = None
    retract: Optional[float] = None
    two_axis: bool = False           # X-Z: the feed from the X travel per revolution
    cycle_s: Optional[float] = None  # the header's cycle time
    cycle_atol: float = 0.0          # s: the decimals it is stated to


def check_units(program: Program, asked: Asked, *, rtol: float = 0.01) -> dict:
    """Compare the moves with what was asked; raise AssertionError naming the first word
    that differs. Returns the figures read (for the audit table)."""
    read: dict = {}

    def at_most(label: str, limit: Optional[float]):
        moves = program.labelled(label)
        if not moves:
            return
        speeds = [m.speed for m in moves if m.seconds is not None]
        if not speeds:
            return
        read[label] = max(speeds)
        if limit is not None and read[label] > limit * (1 + 1e-9):
            raise AssertionError(f"the {label} runs at {read[label]:.6g} mm/s, over the "
                                 f"{limit:g} mm/s asked")

    at_most("plunge", asked.plunge)
    at_most("approach", asked.approach)
    at_most("retract", asked.retract)
    sections = program.passes() or [program.section()]
    total = 0.0
    feeds, spindle = [], []
    for section in sections:
        for move in section:
            if move.seconds is None:
                raise AssertionError(f"a rapid inside the cut: {move}")
            total += move.seconds
            if move.seconds == 0 or move.ends:
                continue
            dx = abs(move.end[0] - move.start[0])
            if move.end == move.start:  # a block that moves nothing (the first point again)
                continue
            if asked.two_axis:
                rpm = move.rpm if move.rpm is not None else asked.rpm
                if rpm is None:
                    raise AssertionError("an X-Z program's spindle speed is not known")
                if move.word == "G95":  # F per revolution along the line
                    revolutions = move.xz_length / move.rate
                else:
                    revolutions = move.seconds * rpm / 60.0
                feeds.append(dx / revolutions)
            else:
                turns = abs(move.end[2] - move.start[2]) / 360.0
                spindle.append(turns / move.seconds * 60.0)
                if turns > 0:
                    feeds.append(dx / turns)
    if asked.two_axis:
        f = np.asarray(feeds)
        read["feed_mm_rev"] = (float(f.min()), float(f.max()))
        if np.any(np.abs(f - asked.feed) > rtol * asked.feed):
            worst = float(f[np.argmax(np.abs(f - asked.feed))])
            raise AssertionError(f"the cut advances {worst:.6g} mm/rev in X where "
                                 f"{asked.feed:g} was asked")
    else:
        n = np.asarray(spindle)
        read["rpm"] = (float(n.min()), float(n.max()))
        if asked.rpm is not None and np.any(np.abs(n - asked.rpm) > rtol * asked.rpm):
            worst = float(n[np.argmax(np.abs(n - asked.rpm))])
            raise AssertionError(f"the spindle turns at {worst:.6g} rpm where {asked.rpm:g} "
                                 "was asked")
    read["cycle_s"] = total
    if asked.cycle_s is not None and \
            abs(total - asked.cycle_s) > asked.cycle_atol + rtol * asked.cycle_s:
        raise AssertionError(f"the moves take {total:.6g} s, the header says "
                             f"{asked.cycle_s:.6g} s")
    return read


def header_cycle_s(program: Program) -> Optional[tuple]:
    """The cycle time a program's header states (X-Z: 'cycle N s'; timed: 'cycle N s (cut')
    and half a unit of its last decimal, s; None where it states none."""
    for comment in program.comments:
        found = re.search(r"cycle (\d+)(?:\.(\d+))? s", comment)
        if found:
            decimals = len(found.group(2) or "")
            return float(found.group(0).split()[1]), 0.5 * 10.0 ** -decimals
    return None
