"""LinuxCNC's standalone G-code interpreter ``rs274`` (Debian's ``linuxcnc-uspace``) as a
second, independent reader of the G-code programs tpkern writes.

:func:`canonical_moves` runs ``rs274 -g`` and returns its canonical motion (STRAIGHT_TRAVERSE
and STRAIGHT_FEED with X, Z and C, and the feed modes it set); :func:`program_moves` reads
the same from the program's own words (modal X, Z, C; G00/G01); :func:`check_program`
compares the two. rs274 prints positions with 4 decimals.
"""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np

RS274 = shutil.which("rs274")
PRINTED = 5e-5 + 1e-9   # half a unit of rs274's 4 decimals
MOVE = re.compile(r"(STRAIGHT_TRAVERSE|STRAIGHT_FEED)\(([^)]*)\)")
FEED_EVENT = re.compile(r"(SET_FEED_MODE|SET_FEED_RATE|STRAIGHT_FEED)\(([^)]*)\)")
PER_REVOLUTION = 1  # SET_FEED_MODE's second argument under G95 (0: units per minute)
WORD = re.compile(r"([GXZCF])(-?\d+(?:\.\d+)?)")


def is_gcode(path: Path) -> bool:
    """A G-code program tpkern wrote: its first line a ( ) comment, G90 in its first lines."""
    try:
        with open(path, errors="replace") as stream:
            head = [stream.readline() for _ in range(40)]
    except OSError:
        return False
    return bool(head) and head[0].startswith("(") and any("G90" in line for line in head)


def canonical_moves(path: Path, timeout: float = 600.0) -> tuple[list, np.ndarray, str]:
    """(kinds, X Z C per move, the interpreter's output) of ``rs274 -g path``."""
    if RS274 is None:
        raise FileNotFoundError("rs274 (Debian's linuxcnc-uspace) is not installed")
    done = subprocess.run([RS274, "-g", str(path)], capture_output=True, text=True,
                          timeout=timeout)
    if done.returncode != 0:
        raise AssertionError(f"rs274 refused {path}: {done.stdout[-800:]} {done.stderr[-800:]}")
    kinds, rows = [], []
    for kind, values in MOVE.findall(done.stdout):
        v = [float(x) for x in values.split(",")]
        kinds.append(kind)
        rows.append((v[0], v[2], v[5]))
    return kinds, np.asarray(rows).reshape(-1, 3), done.stdout


def program_moves(path: Path) -> tuple[list, np.ndarray, bool]:
    """(kinds, X Z C per move, whether it sets inverse time) from the program's own words:
    a block's G00/G01 (modal) moves to its X, Z, C, the others kept."""
    kinds, rows, state, motion, inverse = [], [], {"X": 0.0, "Z": 0.0, "C": 0.0}, None, False
    with open(path) as stream:
        for raw in stream:
            line = re.sub(r"\([^)]*\)", "", raw)
            words = WORD.findall(line)
            axes = {k: float(v) for k, v in words if k in "XZC"}
            for letter, value in words:
                if letter == "G" and float(value) in (0.0, 1.0):
                    motion = "STRAIGHT_TRAVERSE" if float(value) == 0.0 else "STRAIGHT_FEED"
                if letter == "G" and float(value) == 93.0:
                    inverse = True
            if axes and motion:
                state.update(axes)
                kinds.append(motion)
                rows.append((state["X"], state["Z"], state["C"]))
    return kinds, np.asarray(rows).reshape(-1, 3), inverse


def feed_readout(output: str) -> list:
    """(mode, rate) in force at every STRAIGHT_FEED of rs274's output: mode 0 units per
    minute (G93's blocks arrive as the rate they need), 1 units per revolution."""
    mode, rate, out = 0, 0.0, []
    for name, values in FEED_EVENT.findall(output):
        if name == "SET_FEED_MODE":
            mode = int(float(values.split(",")[-1]))
        elif name == "SET_FEED_RATE":
            rate = float(values)
        else:
            out.append((mode, rate))
    return out


def check_feeds(path: Path, output: str) -> int:
    """rs274's feed rate and mode at every feed move against the program's own feeds read
    as LinuxCNC reads them; the number of feed moves compared."""
    from .program_units import LINUXCNC_INVERSE_TIME_FLOOR, read_gcode

    theirs = feed_readout(output)
    ours = [m for m in read_gcode(Path(path).read_text(),
                                  inverse_time_floor=LINUXCNC_INVERSE_TIME_FLOOR).moves
            if m.kind == "feed"]
    if len(theirs) != len(ours):
        raise AssertionError(f"{path}: rs274 made {len(theirs)} feed moves, the units reader "
                             f"{len(ours)}")
    for k, ((mode, rate), move) in enumerate(zip(theirs, ours)):
        expected = PER_REVOLUTION if move.word == "G95" else 0
        if mode != expected:
            raise AssertionError(f"{path}: feed move {k}: rs274's feed mode {mode}, the "
                                 f"program's {move.word}")
        if abs(rate - move.rate) > PRINTED + 1e-9 * abs(move.rate):
            raise AssertionError(f"{path}: feed move {k}: rs274's feed rate {rate}, the "
                                 f"program's {move.rate:.6g} ({move.word})")
    return len(ours)


def check_program(path: Path) -> int:
    """rs274 reads ``path`` without error and moves as its words say; the number of moves."""
    kinds, moves, output = canonical_moves(path)
    own_kinds, own, inverse = program_moves(path)
    if "error" in output.lower():
        raise AssertionError(f"rs274 reports an error in {path}: {output[-800:]}")
    if kinds != own_kinds:
        raise AssertionError(f"{path}: rs274 moved {len(kinds)} times, the program "
                             f"{len(own_kinds)}")
    worst = float(np.abs(moves - own).max(initial=0.0))
    if worst > PRINTED:
        raise AssertionError(f"{path}: rs274's moves differ from the program's by {worst} mm")
    if inverse and "feed mode set to inverse time" not in output:
        raise AssertionError(f"{path}: G93 was not read as inverse time")
    check_feeds(path, output)
    return len(kinds)
