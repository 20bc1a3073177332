"""An FTS-table job from files to a folder: what ``tpkern fts-table`` runs, as one call."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

from ..errors import CutCheckError, naming
from ..io.placement import Placement
from ..method import Method
from ..plugin.dialects import NCOptions
from ..types import Spiral, Tool


@dataclass(frozen=True)
class FtsJob:
    """The cloud and its reading, the tool (and its measured edge), the spiral whose C and X
    the base program runs, the table's grid (``n_theta`` a revolution, ``radial_step`` mm,
    default the feed), the base program's dialect and options, and the servo's limits (a
    machine profile's ``[fts]``; ``strict`` makes an excess an error)."""

    cloud: Path
    out: Path
    tool: Tool = Tool()
    spiral: Spiral = Spiral()
    method: Method = Method()
    n_theta: int = 720
    radial_step: Optional[float] = None
    dialect: str = "power-pmac"
    nc: NCOptions = NCOptions()
    machine: Optional[Path] = None
    strict: bool = False
    tool_edge: Optional[object] = None
    placement: Placement = Placement()
    source: Optional[str] = None


def make_fts_table(job: FtsJob) -> dict:
    """Compute, judge and write the table; the report (the metadata, the servo's figures,
    the reconstruction check, what was written)."""
    from ..io.files import open_cloud
    from ..io.nc import execution_report
    from ..pipeline.run import machine_profile
    from ..plugin.registry import get_registry
    from .files import write_fts_folder
    from .table import base_program_path, fts_table, servo_report

    writer = get_registry().dialect(job.dialect)
    profile = machine_profile(job.machine)
    cloud = job.placement.apply(open_cloud(job.cloud, job.source))
    with naming(job.cloud):
        table, path, reconstruction = fts_table(cloud, job.tool, job.spiral,
                                                method=job.method, n_theta=job.n_theta,
                                                radial_step=job.radial_step,
                                                tool_edge=job.tool_edge)
    servo = servo_report(table, job.nc.spindle_rpm, profile)
    over = [name for name, ok in (("stroke", servo.get("stroke_ok", True)),
                                  ("band", servo.get("band_ok", True))) if not ok]
    if job.strict and over:
        raise CutCheckError(f"the table's {' and '.join(over)} exceed the servo's limits in "
                            f"{job.machine} ({servo_line(servo)}; strict: nothing written)")
    options = dataclasses.replace(job.nc, source=f"{job.nc.source} -- FTS base: Z a function "
                                  "of X alone; the servo adds fts_table's dz")
    base = base_program_path(table, path)
    two_axis = None
    if writer.supports_two_axis:
        # the base moves Z with X alone: an X-Z program, the spindle in velocity mode at the
        # table's speed (the servo reads the spindle's angle), judged by its chord
        from ..controller.two_axis import cycle_time, radial_profile
        from ..pipeline.run import TWO_AXIS_NM

        profile_xz = radial_profile(base, TWO_AXIS_NM)
        spindle: dict[str, Any] = {"rpm_cap": float(job.nc.spindle_rpm),
                                   "cutting_speed": None}
        two_axis = (profile_xz, spindle)
        # the profile's feeds and controller units reach the base program's writer
        options = dataclasses.replace(options, machine=profile)
        execution = {"two_axis": True, "dialect": writer.name, "spindle": spindle,
                     "variation": profile_xz.variation, "chord_nm": profile_xz.chord_nm,
                     "program_points": int(profile_xz.X.shape[0]),
                     "cycle_s": cycle_time(profile_xz, spindle["rpm_cap"]),
                     "decimals": options.decimals}
    else:  # the base program judged as every program is: what its controller executes
        execution = execution_report(base, writer, options, profile)
    report = {"servo": servo, "reconstruction": reconstruction, "base_execution": execution}
    meta = write_fts_folder(job.out, table, base, writer, options, report, two_axis)
    return {**meta, **report, "out": str(job.out)}


def servo_line(servo: dict) -> str:
    """The servo's figures in a line."""
    line = (f"stroke {servo['stroke_um']:.4g} um, harmonics up to k = "
            f"{servo['highest_harmonic']} (>= {servo['significant_nm']:g} nm): "
            f"{servo['band_hz']:.4g} Hz at {servo['spindle_rpm']:g} rpm")
    if "stroke_limit_um" in servo:
        line += f"; servo stroke {servo['stroke_limit_um']:.4g} um"
    if "bandwidth_hz" in servo:
        line += f", bandwidth {servo['bandwidth_hz']:.4g} Hz"
        if servo.get("rpm_max_for_band"):
            line += f" (the band fits up to {servo['rpm_max_for_band']:.4g} rpm)"
    return line
