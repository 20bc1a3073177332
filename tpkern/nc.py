"""``tpkern.nc`` is :mod:`tpkern.io.nc`: NC programs, their assembly and their execution report
(kept at this path: plugin authors import it)."""
from .io.nc import (
    angle_step,
    buffer_note,
    check_strict,
    check_tolerance,
    execution_report,
    export_program,
    header_facts,
    motion_facts,
    program_for,
    program_for_blocks,
    record_program,
    segment_time_ms,
    timing_facts,
    two_axis_facts,
    write_program,
    write_program_blocks,
)

__all__ = [
    "angle_step",
    "header_facts",
    "motion_facts",
    "program_for",
    "program_for_blocks",
    "execution_report",
    "segment_time_ms",
    "timing_facts",
    "two_axis_facts",
    "write_program",
    "write_program_blocks",
    "check_tolerance",
    "check_strict",
    "buffer_note",
    "record_program",
    "export_program",
]
