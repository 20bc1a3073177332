"""The NC-dialect contract: how a plugin writes a tool path for one controller.

A dialect states what it can do in capability flags and writes a whole program to a text
stream; tpkern opens the file under a temporary name and renames it when ``write`` returns.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Iterable, Optional, TextIO

import numpy as np

from ..types import PathSummary, ToolPath

if TYPE_CHECKING:  # the profile's module imports nothing of this one
    from ..controller.machine import MachineProfile

Z_REFERENCES = ("tip", "center")  # the program's Z: the tool tip or the nose center

@dataclass(frozen=True)
class NCOptions:
    """Machine conventions and number format shared by every dialect.

    Attributes
    ----------
    decimals : int
        Decimals of X and Z in mm (6: 1 nm; 7: 0.1 nm) and of C in degrees.
    x_sign : {1, -1}
        Sign of the radial slide: +1 when the tool cuts at +X (the project convention).
    c_sign : {1, -1}
        Sign of the spindle angle; vendors differ, and some pairs flip C and X together.
    z_reference : {"tip", "center"}
        Whether Z is the tool tip (center - r_T; a flat at z = 0 is cut at Z = 0) or the
        nose center.
    z_offset : float
        Added to every Z, mm: where the program's Z zero lies on the machine.
    spindle_rpm : float
        Spindle speed, rev/min; sets the segment time of time-based dialects and the feed of
        feed-based ones.
    spindle_rpm_stated : bool
        Whether the user gave ``spindle_rpm`` (False: the three-axis default of 20 rpm, which
        an X-Z program without a machine profile replaces by
        ``tpkern.controller.two_axis.DEFAULT_XZ_RPM``).
    source : str
        The file the path came from, for the header.
    precompensate : {"exact", "3pt", "none"}
        For dialects whose controller runs a B-spline through the points (trajectory
        ``"bspline"``): program the points whose way points equal the path (``exact``), the
        local 3-point pre-filter (``3pt``), or the path itself (``none``: the controller cuts
        inside it by about the second difference / 6). Ignored by other dialects.
    """

    decimals: int = 6
    x_sign: int = 1
    c_sign: int = 1
    z_reference: str = "tip"
    z_offset: float = 0.0
    spindle_rpm: float = 20.0
    source: str = ""
    precompensate: str = "exact"
    machine: Optional[MachineProfile] = None
    spindle_rpm_stated: bool = True  # last: a new field never moves the others' positions

    @property
    def timed(self) -> bool:
        """Whether the program plays a schedule (a profile that bounds the spindle)."""
        return self.machine is not None and bool(getattr(self.machine, "schedules", False))

    def __post_init__(self):
        from ..controller.trajectory import check_precompensation
        from ..errors import ToolpathParameterError

        check_precompensation(self.precompensate)

        if self.decimals not in range(3, 10):
            raise ToolpathParameterError(f"decimals must lie in 3...9, got {self.decimals}")
        if self.x_sign not in (1, -1) or self.c_sign not in (1, -1):
            raise ToolpathParameterError("x_sign and c_sign must be +1 or -1")
        if self.z_reference not in Z_REFERENCES:
            raise ToolpathParameterError(
                f"z_reference must be 'tip' or 'center', got {self.z_reference!r}")
        if not self.spindle_rpm > 0:
            raise ToolpathParameterError(f"spindle speed must be > 0 rpm, got {self.spindle_rpm}")


def program_feeds(options: NCOptions):
    """The approach, plunge and retract speeds (mm/s) a program writes around its cut: the
    machine profile's ``[feeds]`` or the defaults (tpkern.controller.machine.MoveFeeds), within
    the slides' velocity limits. Each dialect writes them in its controller's own unit."""
    from ..controller.machine import move_feeds

    return move_feeds(options.machine)


def signless_zero(values, decimals: int):
    """``values`` with those that the program's decimals write as zero set to +0.0: a
    program (and its reader) should never see "Z-0.000000"."""
    values = np.asarray(values, dtype=np.float64)
    return np.where(np.abs(values) < 0.5 * 10.0 ** -decimals, 0.0, values)


def machine_axes(path: ToolPath, options: NCOptions):
    """X, Z, C as the controller sees them (signs, Z reference and offset applied)."""
    z = path.Z if options.z_reference == "tip" else path.z
    return tuple(signless_zero(v, options.decimals) for v in (
        options.x_sign * path.X, z + options.z_offset, options.c_sign * path.c))


def machine_profile_axes(profile, tool_radius: float, options: NCOptions):
    """X and Z of a two-axis profile as the controller sees them."""
    z_shift = options.z_offset + (tool_radius if options.z_reference == "center" else 0.0)
    return (signless_zero(options.x_sign * profile.X, options.decimals),
            signless_zero(profile.Z + z_shift, options.decimals))


def machine_program(program, tool_radius: float, options: NCOptions):
    """Positions (and velocities, or None) of an interpolated section as the controller sees
    them: X, Z, C and VX, VZ, VC with the signs, Z reference and offset applied."""
    z_shift = options.z_offset + (tool_radius if options.z_reference == "center" else 0.0)
    d = options.decimals
    positions = tuple(signless_zero(v, d) for v in (
        options.x_sign * program.X, program.Z + z_shift, options.c_sign * program.C))
    if program.VX is None:
        return positions, None
    return positions, (options.x_sign * program.VX, program.VZ, options.c_sign * program.VC)


class NCDialect(ABC):
    """Writes a tool path as a program for one controller family."""

    name: ClassVar[str]              # registry key, e.g. "power-pmac"
    description: ClassVar[str] = ""  # one line for `tpkern plugins`
    suffix: ClassVar[str] = ".nc"    # default file suffix of its programs
    comment_prefix: ClassVar[str] = ""  # how a comment line starts, for readers and tests
    # how the controller moves between the programmed points (tpkern.controller.trajectory):
    # "linear" (G01), "bspline" (a uniform cubic B-spline with the points as control points) or
    # "hermite" (PVT: cubics through the points with the programmed velocities). tpkern builds
    # the points (pre-compensation, leads, velocities) and predicts the cut from it.
    trajectory: ClassVar[str] = "linear"
    supports_spline: ClassVar[bool] = False  # cutting section as a spline through the points
    supports_inverse_time: ClassVar[bool] = False  # feed given as inverse time per block
    supports_streaming: ClassVar[bool] = False  # a form for programs beyond a program buffer
    # programs longer than this may not fit the controller's program buffer (None: no limit
    # known); ``streaming_form`` names the dialect that streams them instead
    program_buffer_lines: ClassVar[Optional[int]] = None
    streaming_form: ClassVar[Optional[str]] = None
    supports_two_axis: ClassVar[bool] = False  # X-Z programs, the spindle in velocity mode

    @abstractmethod
    def write(self, path: ToolPath, stream: TextIO, *, options: NCOptions) -> None:
        """Write the whole program for ``path`` to ``stream``."""

    def write_two_axis(self, profile, summary: PathSummary, spindle: dict, stream: TextIO, *,
                       options: NCOptions) -> None:
        """Write an X-Z program through ``profile`` (tpkern.controller.two_axis.RadialProfile)
        with the spindle in velocity mode: ``spindle`` holds ``rpm_cap`` and, for constant
        surface speed, ``cutting_speed`` (m/min). Dialects that can set
        ``supports_two_axis``."""
        raise NotImplementedError(f"{self.name} writes no two-axis programs")

    def write_stream(self, summary: PathSummary, blocks: Iterable[ToolPath], stream: TextIO, *,
                     options: NCOptions) -> None:
        """Write the program from consecutive blocks of the path (paths beyond memory).

        ``summary`` holds the size, the first and last points and the typical step. This
        default joins the blocks and calls :meth:`write`, which needs the whole path in
        memory; a dialect that writes one line per point should override it (the built-in
        ones do).
        """
        parts = list(blocks)
        joined = {name: np.concatenate([getattr(p, name) for p in parts])
                  for name in ("c", "x", "y", "z", "X", "Z", "cx", "cy", "cz")}
        self.write(ToolPath(**joined, tool=summary.tool, spiral=summary.spiral,
                            stats=summary.stats), stream, options=options)
