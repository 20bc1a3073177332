"""Every dialect's every program form, written by the command line and read back as its
controller reads it (tpkern.testing.program_units): what each feed, time and velocity word
makes the machine do against what was asked. ``tests/test_units.py`` asserts every row;
``bench/units_audit.py`` prints the table.

A row: dialect, program form, word, what the controller reads, what was asked, equal.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from .program_units import (
    PVT,
    Asked,
    Program,
    check_units,
    header_cycle_s,
    read_gcode,
    read_power_pmac,
)

RPM = 1500.0            # the lathe's spindle cap: X-Z programs run at it
APPROACH, PLUNGE, RETRACT = 4.0, 0.2, 3.0  # the profile's [feeds], mm/s
UNTIMED_RPM = 300.0     # --spindle-rpm of the three-axis programs without a profile
CSS = 20.0              # m/min: the constant-surface-speed profile's cutting speed
FTS_RPM = 60.0
RELATIVE = 0.01         # the 1 %: every row here holds far closer (see ``read``)

PROFILE = """name = "audit lathe"
[axes.X]
velocity = 20.0
acceleration = 500.0
[axes.Z]
velocity = 20.0
acceleration = 500.0
[axes.C]
velocity = 12000.0
acceleration = 6000.0
[spindle]
rpm_min = 1.0
rpm_max = {rpm}
{css}
[feeds]
approach = {approach}
plunge = {plunge}
retract = {retract}
{controller}
"""


@dataclass
class Form:
    dialect: str
    form: str
    command: list                 # tpkern's arguments; {cloud}, {out}, {profile} filled in
    asked: Asked
    feed_time_ms: float = 1000.0  # the controller's Coord[x].FeedTime (Power PMAC)
    profile: str = "lathe"        # which profile file {profile} names
    per_pass: list = field(default_factory=list)  # each pass's feed, where passes differ
    out: str = "part"


def write_inputs(folder: Path) -> dict:
    """The clouds and machine profiles the forms read; their paths by name."""
    from ..surfaces.analytic import CosineSurface, Sphere, inverse_offset
    from ..surfaces.sampling import cartesian_disc

    folder.mkdir(parents=True, exist_ok=True)
    xy, _ = cartesian_disc(3.0, spacing=0.05)
    sphere = np.column_stack([xy, Sphere(40.0).height(xy[:, 0], xy[:, 1])])
    np.save(folder / "sphere.npy", sphere)
    # the seed's z1 (b = 1) as the tool-center surface, the cloud its exact inverse offset
    xy_z1, _ = cartesian_disc(3.0, n_points=3e4)
    np.save(folder / "z1.npy", inverse_offset(CosineSurface(1.0), xy_z1, 0.5))
    paths = {"sphere": folder / "sphere.npy", "z1": folder / "z1.npy"}
    for name, css, controller in (("lathe", "", ""),
                                  ("css", f"cutting_speed_max = {CSS}", ""),
                                  ("feedtime60000", "", "[controller]\nfeed_time_ms = 60000.0")):
        path = folder / f"{name}.toml"
        path.write_text(PROFILE.format(rpm=RPM, css=css, controller=controller,
                                       approach=APPROACH, plunge=PLUNGE, retract=RETRACT))
        paths[name] = path
    return paths


def profiled(feed: float, **asked) -> Asked:
    """What a program written under the audit's profiles was asked: their [feeds] too."""
    return Asked(feed=feed, approach=APPROACH, plunge=PLUNGE, retract=RETRACT, **asked)


def forms() -> list:
    """The program forms of every built-in dialect."""
    xz = ["toolpath", "{sphere}", "-o", "{out}", "--tool-radius", "0.5", "--r-out", "2.9",
          "--machine", "{profile}", "--axes", "xz"]
    three = ["toolpath", "{z1}", "-o", "{out}", "--tool-radius", "0.5", "--r-out", "2.9",
             "--feed", "0.02", "--angle-step", "2", "--axes", "xzc"]
    stock = ["--stock", "0.12", "--depth-of-cut", "0.05", "--rough-feed", "0.1"]
    fts = ["fts-table", "{sphere}", "-o", "{out}", "--tool-radius", "0.5", "--r-out", "2.9",
           "--feed", "0.02", "--spindle-rpm", str(FTS_RPM), "--machine", "{profile}"]
    pmac = ("power-pmac", "power-pmac-pvt", "power-pmac-rotary")
    out: list = []
    for dialect in pmac + ("gcode",):
        out.append(Form(dialect, "X-Z", xz + ["--feed", "0.004", "--dialect", dialect],
                        profiled(0.004, rpm=RPM, two_axis=True)))
    out.append(Form("gcode", "X-Z, constant surface speed",
                    xz + ["--feed", "0.004", "--dialect", "gcode"],
                    profiled(0.004, two_axis=True), profile="css"))
    out.append(Form("power-pmac", "X-Z, FeedTime 60000 ms",
                    xz + ["--feed", "0.004", "--dialect", "power-pmac"],
                    profiled(0.004, rpm=RPM, two_axis=True), feed_time_ms=60000.0,
                    profile="feedtime60000"))
    for dialect in pmac + ("gcode", "gcode-g94"):
        out.append(Form(dialect, "three-axis, one speed",
                        three + ["--spindle-rpm", str(UNTIMED_RPM), "--dialect", dialect],
                        Asked(feed=0.02, rpm=UNTIMED_RPM, approach=5.0, plunge=0.5,
                              retract=5.0)))
    for dialect in ("power-pmac", "power-pmac-pvt", "gcode", "gcode-g94"):
        out.append(Form(dialect, "three-axis, timed",
                        three + ["--machine", "{profile}", "--dialect", dialect],
                        profiled(0.02)))
    out.append(Form("power-pmac-pvt", "three-axis, timed, FeedTime 60000 ms",
                    three + ["--machine", "{profile}", "--dialect", "power-pmac-pvt"],
                    profiled(0.02), feed_time_ms=60000.0, profile="feedtime60000"))
    for dialect in ("power-pmac", "gcode"):
        out.append(Form(dialect, "X-Z passes from a blank, joined",
                        xz + ["--feed", "0.02", "--dialect", dialect] + stock,
                        profiled(0.02, rpm=RPM, two_axis=True),
                        per_pass=[0.1, 0.1, 0.1, 0.02]))
    out.append(Form("power-pmac", "X-Z passes from a blank, a program each",
                    xz + ["--feed", "0.02", "--dialect", "power-pmac", "--program-per-pass"]
                    + stock, profiled(0.02, rpm=RPM, two_axis=True),
                    per_pass=[0.1, 0.1, 0.1, 0.02]))
    out.append(Form("power-pmac-pvt", "three-axis passes from a blank, joined",
                    [a if a != "xz" else "xzc" for a in xz] + [
                        "--feed", "0.02", "--angle-step", "2", "--dialect", "power-pmac-pvt"]
                    + stock, profiled(0.02), per_pass=[0.1, 0.1, 0.1, 0.02]))
    for dialect in ("power-pmac", "gcode"):
        out.append(Form(dialect, "FTS base program", fts + ["--dialect", dialect],
                        profiled(0.02, rpm=FTS_RPM, two_axis=True), out="fts"))
    return out


def run_form(form: Form, folder: Path, inputs: dict) -> list:
    """Write the form's program(s) with the command line; the audit's rows."""
    from typer.testing import CliRunner

    from tpkern_cli import app

    suffix = ".ngc" if form.dialect.startswith("gcode") else ".pmc"
    slug = re.sub(r"[^a-z0-9]+", "-", f"{form.dialect} {form.form}".lower()).strip("-")
    out = folder / slug / (form.out + ("" if form.out == "fts" else suffix))
    out.parent.mkdir(parents=True, exist_ok=True)
    names = {"out": str(out), "profile": str(inputs[form.profile]),
             **{k: str(v) for k, v in inputs.items()}}
    args = [a.format(**names) for a in form.command]
    result = CliRunner().invoke(app, args)
    if result.exit_code != 0:
        raise AssertionError(f"tpkern {' '.join(args)}: {result.output[-2000:]}")
    programs = written_programs(out, suffix)
    rows = []
    for program_path in programs:
        rows += read_rows(form, program_path)
    return rows


def written_programs(out: Path, suffix: str) -> list:
    if out.is_dir():  # the FTS folder: its base program, in its dialect's own suffix
        return sorted(p for p in out.glob("base.*") if p.suffix in (".pmc", ".nc"))
    if out.exists():
        return [out]
    return sorted(out.parent.glob(f"{out.stem}_pass*{suffix}"))


def read_rows(form: Form, path: Path) -> list:
    """Read one program as its controller does; a row per word."""
    from . import linuxcnc

    text = path.read_text()
    gcode = form.dialect.startswith("gcode")
    if gcode:
        # the times as RS-274 defines G93 (the audit's rows); LinuxCNC's own reading, with
        # its least inverse-time rate, is compared with rs274 move for move
        program = read_gcode(text)
        if linuxcnc.RS274 is not None:
            linuxcnc.check_program(path)  # rs274's feed rates and modes, move for move
    else:
        program = read_power_pmac(text, form.feed_time_ms)
    label = form.form if "_pass" not in path.stem else f"{form.form} ({path.stem[-6:]})"
    rows: list = []
    sections = program.passes()
    feeds = form.per_pass if len(sections) > 1 else []
    if "_pass" in path.stem:
        feeds = [form.per_pass[int(path.stem[-2:]) - 1]]
    titles = pass_times(program)
    stated = header_cycle_s(program)
    for k, section in enumerate(sections):
        asked = Asked(**form.asked.__dict__)
        if feeds:
            asked.feed = feeds[k]
        if titles:  # a joined program: each pass's title, to 0.1 s
            asked.cycle_s, asked.cycle_atol = titles[k], 0.05
        elif stated is not None:
            asked.cycle_s, asked.cycle_atol = stated
        one = Program(moves=_with_ends(program, section), comments=program.comments)
        read = check_units(one, asked, rtol=1e-3)
        where = label if len(sections) == 1 else f"{label}, pass {k + 1}"
        rows += describe(form.dialect, where, read, asked, program, gcode)
    if any(m.kind == PVT for m in program.moves):
        rows.append(pvt_velocity_row(form, label, program))
    return rows


def _with_ends(program: Program, section: list) -> list:
    """A section with the plunge before it and the retract after it (and the approach)."""
    moves = program.moves
    first = moves.index(section[0])
    last = moves.index(section[-1])
    start = max(i for i in range(first) if moves[i].label.startswith("plunge"))
    approach = [m for m in moves[:start] if m.label.startswith("approach")][-1:]
    return approach + moves[start:last + 2]


def pass_times(program: Program) -> list:
    """Each pass's time as its title in a joined program states it (``pass N: ..., T s``)."""
    times = []
    for comment in program.comments:
        found = re.match(r"pass \d+: .*, (\d+(?:\.\d+)?) s$", comment)
        if found:
            times.append(float(found.group(1)))
    return times


def describe(dialect: str, form: str, read: dict, asked: Asked, program: Program,
             gcode: bool) -> list:
    """Rows for what :func:`check_units` read (it has already raised on a mismatch)."""
    rows = []
    words = {"approach": "F (approach)", "plunge": "F (plunge)", "retract": "F (retract)"}
    for move, word in words.items():
        if move in read:
            unit = "G94 F mm/min" if gcode else f"F per FeedTime {program.feed_time_ms:g} ms"
            rows.append((dialect, form, f"{word}, {unit}", f"{read[move]:.6g} mm/s",
                         f"<= {getattr(asked, move):g} mm/s", True))
    if "feed_mm_rev" in read:
        low, high = read["feed_mm_rev"]
        word = "G95 F along each line" if gcode else "tm (ms) per move"
        rows.append((dialect, form, word, f"X {low:.7g} ... {high:.7g} mm/rev",
                     f"{asked.feed:g} mm/rev", True))
    if "rpm" in read and asked.rpm is not None:
        low, high = read["rpm"]
        word = "G93 F (1/min)" if gcode and "G93" in {m.word for m in program.moves} else (
            "G94 F (mm/min of X-Z)" if gcode else "spline/pvt T (ms)")
        rows.append((dialect, form, word, f"C {low:.7g} ... {high:.7g} rpm",
                     f"{asked.rpm:g} rpm", True))
    if asked.cycle_s is not None:
        rows.append((dialect, form, "all times: cycle", f"{read['cycle_s']:.4f} s",
                     f"{asked.cycle_s:g} s (header)", True))
    return rows


def pvt_velocity_row(form: Form, label: str, program: Program) -> tuple:
    """PVT velocities (units per FeedTime) against the positions' own rate of change."""
    ratio = pvt_velocity_ratio(program)
    if abs(ratio - 1.0) > RELATIVE:
        raise AssertionError(f"{form.dialect} {label}: the PVT velocities read under "
                             f"FeedTime {form.feed_time_ms:g} ms are {ratio:.4g}x the "
                             "positions' own rate")
    return (form.dialect, label, f"PVT X:v Z:v C:v per FeedTime {form.feed_time_ms:g} ms",
            f"{ratio:.6f} x the positions' rate (C)", "1", True)


def pvt_velocity_ratio(program: Program) -> float:
    """Median over the PVT moves of C's read velocity over its central difference (within
    each run of PVT moves: a joined program has one a pass)."""
    ratios = []
    kinds = "".join("p" if m.kind == PVT else "." for m in program.moves)
    for run in re.finditer(r"p{3,}", kinds):
        moves = program.moves[run.start():run.end()]
        c = np.array([m.end[2] for m in moves])
        t = np.cumsum([m.seconds for m in moves])
        v = np.array([m.velocity[2] for m in moves])
        numeric = (c[2:] - c[:-2]) / (t[2:] - t[:-2])
        moving = np.abs(numeric) > 0.5 * np.abs(numeric).max()
        ratios.append(v[1:-1][moving] / numeric[moving])
    return float(np.median(np.concatenate(ratios)))


def audit(folder: Path, selected: Optional[list] = None) -> list:
    """Every form's rows (``selected``: the forms to run, default all)."""
    inputs = write_inputs(folder / "inputs")
    rows = []
    for form in selected or forms():
        rows += run_form(form, folder, inputs)
    return rows


def table(rows: list) -> str:
    """The rows as a Markdown table."""
    lines = ["| dialect | program form | word | the controller reads | asked | equal |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {d} | {f} | {w} | {r} | {a} | {'yes' if e else 'NO'} |"
              for d, f, w, r, a, e in rows]
    return "\n".join(lines)
