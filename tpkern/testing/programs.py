"""Timed programs read back as a controller reads them: positions and times of the section
(the plunge's point, then every move), and each axis's peaks by numerical differentiation.
Independent of tpkern's own program model (tpkern.controller.trajectory): the tests and
``bench/cycle_time.py`` judge the written programs with these."""
from __future__ import annotations

import re
from typing import Optional

import numpy as np

# the differentiation a reader applies lives with the controller models (the programs' own
# check uses it too); here for the tests and the bench beside the parsers
from ..controller.readback import SERVO_PERIOD_S, numeric_peaks

__all__ = ["section_of_pmac", "section_of_gcode", "numeric_peaks", "jerk_peak",
           "SERVO_PERIOD_S"]

NUMBER = r"(-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)"


def section_of_pmac(text):
    """(times, X, Z, C, spline, velocities) of a written Power PMAC program's section: the
    plunge's point, then every move; spline mode's one segment time (else None) or each PVT
    move's own; a PVT program's velocities (axis -> array, at rest at the plunge), else
    None."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.endswith("// plunge"))
    first = [float(v) for v in re.findall(NUMBER, lines[start].split("//")[0])]
    rows, times, speeds = [first[:3]], [0.0], [[0.0, 0.0, 0.0]]
    spline: Optional[float] = None  # spline mode's segment time, s (None: PVT)
    for line in lines[start + 1:]:
        if line.startswith("spline"):
            spline = float(line[len("spline"):]) / 1e3
            continue
        if line.startswith("linear"):
            break
        if line.startswith("pvt"):
            duration, rest = line[3:].split(" ", 1)
            values = [float(v) for v in re.findall(NUMBER, rest)]
            rows.append(values[0::2])
            speeds.append(values[1::2])
            times.append(times[-1] + float(duration) / 1e3)
        else:
            if spline is None:
                raise ValueError(f"a move before any spline or pvt line: {line!r}")
            rows.append([float(v) for v in re.findall(NUMBER, line)])
            times.append(times[-1] + spline)
    table = np.asarray(rows)
    velocities = None
    if len(speeds) == len(rows):
        v = np.asarray(speeds)
        velocities = {"X": v[:, 0], "Z": v[:, 1], "C": v[:, 2]}
    return np.asarray(times), table[:, 0], table[:, 1], table[:, 2], spline, velocities


def section_of_gcode(text):
    """(times, X, Z, C) of a timed G-code program, read with pygcode: the plunge's end, then
    every G93 block (its F is 1 / minutes)."""
    import pygcode

    state: dict[str, float] = {}
    rows: list = []
    times: list = []
    inverse = False
    for raw in text.splitlines():
        line = pygcode.Line(raw)
        words = {w.letter: w.value for w in line.block.words}
        codes = {str(g) for g in line.block.gcodes}
        if any(code.startswith("G93") for code in codes):
            inverse = True
            rows, times = [[state["X"], state["Z"], state["C"]]], [0.0]
        if any(code.startswith("G94") for code in codes) and inverse:
            break  # the retract, at its own feed
        state.update({k: float(v) for k, v in words.items() if k in "XZC"})
        if inverse and "G" in words and float(words["G"]) == 1 and "F" in words:
            rows.append([state["X"], state["Z"], state["C"]])
            times.append(times[-1] + 60.0 / float(words["F"]))
    table = np.asarray(rows)
    return np.asarray(times), table[:, 0], table[:, 1], table[:, 2], None, None


def jerk_peak(times, values, spline=None, velocity=None) -> Optional[float]:
    """Peak |jerk| of one axis as its program's own cubics have it: a PVT move's Hermite
    cubic through the written positions and velocities (its jerk 6 (2 (p0 - p1) + T (v0 +
    v1)) / T^3, constant over the move), a uniform B-spline's (p3 - 3 p2 + 3 p1 - p0) / T^3
    of its control points; None for straight lines, whose blocks step the velocity."""
    values = np.asarray(values, dtype=np.float64)
    if spline is not None:
        p = np.concatenate([values[:1], values[:1], values, values[-1:], values[-1:]])
        return float(np.abs(np.diff(p, 3)).max() / spline ** 3)
    if velocity is None:
        return None
    times = np.asarray(times, dtype=np.float64)
    v = np.asarray(velocity, dtype=np.float64)
    h = np.diff(times)
    keep = h > 0
    h, p0, p1, v0, v1 = h[keep], values[:-1][keep], values[1:][keep], v[:-1][keep], v[1:][keep]
    return float(np.abs(6.0 * (2.0 * (p0 - p1) + h * (v0 + v1)) / h ** 3).max(initial=0.0))
