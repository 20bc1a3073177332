"""Conformance suites for plugin authors: subclass, fill in the blanks, run with pytest.

    from tpkern.testing.conformance import NCDialectTests

    class TestMyDialect(NCDialectTests):
        dialect_class = MyDialect

        def parse(self, text):          # your program -> X, Z, C of the cutting moves
            ...

Every built-in source and dialect is tested with these same suites.
"""
from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np
import pytest

from ..plugin.dialects import NCDialect, NCOptions
from ..plugin.sources import GridSource
from ..types import Cloud, Spiral, Tool, ToolPath


def sample_toolpath(n_turns: float = 3.0, step: float = 7.0) -> ToolPath:
    """A small steady-X path with a sloped, wavy Z: no shortcuts are exact on it."""
    spiral = Spiral(r_out=2.0, feed=2.0 / n_turns, angle_step=step)
    phi = np.arange(0.0, n_turns * 360.0 + step / 2, step)
    c = phi.copy()
    rho = 2.0 - spiral.feed * phi / 360.0
    theta = -np.deg2rad(c)
    x, y = rho * np.cos(theta), rho * np.sin(theta)
    z = 0.05 * x - 0.02 * y * y + 1e-4 * np.sin(7 * theta) + 0.3123456789
    return ToolPath(c=c, x=x, y=y, z=z, X=rho, Z=z - 0.3, cx=x, cy=y, cz=z - 0.3,
                    tool=Tool(radius=0.3), spiral=spiral)


class NCDialectTests:
    """Checks every NC dialect must pass. Set ``dialect_class``; implement ``parse``.

    ``parse`` returns the interpolated section as the program holds it: the point it starts
    from (where the plunge ends) and every move after it, in order, as X, Z, C arrays, plus
    VX, VZ, VC for a dialect that programs velocities (trajectory ``"hermite"``). tpkern
    builds that sequence from the path (:func:`tpkern.io.nc.program_for`: pre-compensation for a
    B-spline controller, leads, velocities); the suite checks the program holds it and that
    the controller's motion through it (the dialect's declared ``trajectory``) follows the
    path.
    """

    dialect_class: type[NCDialect]

    def parse(self, text: str) -> tuple[np.ndarray, ...]:
        """X, Z, C (and VX, VZ, VC for PVT dialects) of the interpolated section, in order."""
        raise NotImplementedError

    def write(self, path: ToolPath, **options) -> str:
        stream = io.StringIO()
        self.dialect_class().write(path, stream, options=NCOptions(**options))
        return stream.getvalue()

    def expected(self, path: ToolPath, **options):
        from ..io.nc import program_for

        return program_for(path, self.dialect_class(), NCOptions(**options))

    def test_metadata(self):
        from ..controller.trajectory import TRAJECTORIES

        cls = self.dialect_class
        assert isinstance(cls.name, str) and cls.name and " " not in cls.name
        assert cls.suffix.startswith(".") and cls.description
        assert cls.trajectory in TRAJECTORIES, (
            f"{cls.__name__}.trajectory must name how the controller moves: {TRAJECTORIES}")

    @pytest.mark.parametrize("decimals", [6, 7])
    def test_round_trip_within_half_a_unit(self, decimals):
        path = sample_toolpath()
        parsed = self.parse(self.write(path, decimals=decimals))
        program = self.expected(path, decimals=decimals)
        half = 0.5 * 10.0 ** -decimals * (1 + 1e-9)
        assert len(parsed[0]) == len(program), "every programmed point appears once"
        for values, axis in zip(parsed[:3], ("X", "Z", "C")):
            assert np.abs(values - program.positions(axis)).max() <= half, axis
        if program.VX is not None:
            assert len(parsed) == 6, "a PVT dialect's parse returns the velocities too"
            for values, axis in zip(parsed[3:], ("X", "Z", "C")):
                assert np.abs(values - program.velocities(axis)).max() <= half, "V" + axis
        assert np.all(np.diff(parsed[2]) > 0), "C is continuous and in order"

    @pytest.mark.parametrize("decimals", [6, 7])
    def test_executed_motion_meets_every_path_point(self, decimals):
        """The controller's motion through the parsed program (the declared trajectory
        model) passes through the path's points within the written rounding."""
        import dataclasses

        from ..controller.trajectory import executed

        path = sample_toolpath()
        parsed = self.parse(self.write(path, decimals=decimals))
        program = self.expected(path, decimals=decimals)
        fields = dict(zip(("X", "Z", "C"), parsed[:3]))
        if program.VX is not None:
            fields.update(zip(("VX", "VZ", "VC"), parsed[3:]))
        as_written = dataclasses.replace(program, **fields)
        knots = np.arange(program.cut[0], program.cut[1] + 1, dtype=np.float64)
        half = 0.5 * 10.0 ** -decimals * (1 + 1e-9)
        for axis, values in (("X", path.X), ("Z", path.Z), ("C", path.c)):
            assert np.abs(executed(as_written, knots, axis) - values).max() <= half, axis

    def test_machine_conventions(self):
        path = sample_toolpath()
        parsed = self.parse(self.write(path, x_sign=-1, c_sign=-1, z_reference="center",
                                        z_offset=0.25))
        program = self.expected(path)
        assert np.allclose(parsed[0], -program.X, atol=1e-6)
        assert np.allclose(parsed[2], -program.C, atol=1e-6)
        assert np.allclose(parsed[1], program.Z + path.tool.radius + 0.25, atol=1e-6)
        if program.VX is not None:
            assert np.allclose(parsed[3], -program.VX, atol=1e-6)
            assert np.allclose(parsed[4], program.VZ, atol=1e-6)
            assert np.allclose(parsed[5], -program.VC, atol=1e-6)

    def test_header_states_the_facts(self):
        text = self.write(sample_toolpath(), source="part.zarr")
        for fact in ("tpkern", "part.zarr", "0.300000 mm", "tip", "motion:"):
            assert fact in text

    @pytest.mark.parametrize("block", [1, 7, 50])
    def test_streamed_blocks_write_the_same_program(self, block):
        """A path written block by block (a tiled run's output) is the program the whole
        path gives, to the character, whatever the block size."""
        path = sample_toolpath()
        options = NCOptions(decimals=7, source="part.zarr")
        blocks = (path.rows(i, min(i + block, len(path))) for i in range(0, len(path), block))
        streamed = io.StringIO()
        self.dialect_class().write_stream(path.summary(), blocks, streamed, options=options)
        whole = io.StringIO()
        self.dialect_class().write(path, whole, options=options)
        assert streamed.getvalue() == whole.getvalue()


class GridSourceTests:
    """Checks every grid source must pass. Set ``source_class``; implement ``make_file``."""

    source_class: type[GridSource]

    def make_file(self, tmp_path: Path) -> tuple[Path, np.ndarray]:
        """Write a sample file; return it and the points (N, 3, mm, NaN = dropout) it holds."""
        raise NotImplementedError

    open_options: dict = {}

    def test_metadata(self):
        cls = self.source_class
        assert isinstance(cls.name, str) and cls.name and " " not in cls.name
        assert cls.description and all(s.startswith(".") for s in cls.suffixes)

    def test_reads_what_it_claims(self, tmp_path):
        path, expected = self.make_file(tmp_path)
        source = self.source_class()
        assert source.guess_can_open(path)
        cloud = source.open(path, **self.open_options)
        assert isinstance(cloud, Cloud)
        assert np.array_equal(cloud.points, expected, equal_nan=True)

    def test_streamed_rows_are_the_whole_file(self, tmp_path):
        """``open_rows`` (a chunked ingest) must give the lattice ``open`` gives, bit for
        bit: the same grid, the same heights, NaN where ``open`` has no point."""
        path, _ = self.make_file(tmp_path)
        source = self.source_class()
        streamed = source.open_rows(path, **self.open_options)
        if streamed is None:
            pytest.skip("source does not stream rows")
        grid, rows, _ = streamed
        heights = np.concatenate([np.asarray(r, dtype=np.float64) for r in rows])
        cloud = source.open(path, **self.open_options)
        assert cloud.grid is not None and heights.shape == tuple(grid.shape)
        assert np.allclose(grid.origin, cloud.grid.origin, rtol=0, atol=1e-12)
        assert np.allclose(grid.spacing, cloud.grid.spacing, rtol=1e-12, atol=0)
        ny, nx = grid.shape
        node_x = grid.origin[0] + np.arange(nx) * grid.spacing[0]
        node_y = grid.origin[1] + np.arange(ny) * grid.spacing[1]
        xx, yy = np.meshgrid(node_x, node_y)
        finite = np.isfinite(heights)
        whole = cloud.points[np.isfinite(cloud.points).all(axis=1)]
        assert whole.shape[0] == int(finite.sum())
        assert np.array_equal(whole[:, 2], heights[finite])
        assert np.allclose(whole[:, :2], np.column_stack([xx[finite], yy[finite]]),
                           rtol=0, atol=1e-9)

    def test_declines_other_files(self, tmp_path):
        other = tmp_path / "notes.txt"
        other.write_text("not a measurement\n")
        assert not self.source_class().guess_can_open(other)

    def test_write_round_trip_is_bit_exact(self, tmp_path):
        source = self.source_class()
        if not source.can_write:
            pytest.skip("source does not write")
        path, _ = self.make_file(tmp_path)
        cloud = source.open(path, **self.open_options)
        again = tmp_path / f"again{self.source_class.suffixes[0]}"
        source.write(cloud, again)
        back = source.open(again, **self.open_options)
        assert np.array_equal(back.points, cloud.points, equal_nan=True)
        assert np.array_equal(np.isnan(back.points), np.isnan(cloud.points))


NUMBER = r"(-?\d+(?:\.\d+)?)"
AXES = re.compile(rf"X{NUMBER}\s+Z{NUMBER}\s+C{NUMBER}")
# a PVT move: X{pos}:{vel} Z{pos}:{vel} C{pos}:{vel}
PVT_AXES = re.compile(rf"X{NUMBER}:{NUMBER}\s+Z{NUMBER}:{NUMBER}\s+C{NUMBER}:{NUMBER}")
