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

from ..dialects import NCOptions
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
    """Checks every NC dialect must pass. Set ``dialect_class``; implement ``parse``."""

    dialect_class: type = None

    def parse(self, text: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X, Z, C of the cutting moves of a program, in order."""
        raise NotImplementedError

    def write(self, path: ToolPath, **options) -> str:
        stream = io.StringIO()
        self.dialect_class().write(path, stream, options=NCOptions(**options))
        return stream.getvalue()

    def test_metadata(self):
        cls = self.dialect_class
        assert isinstance(cls.name, str) and cls.name and " " not in cls.name
        assert cls.suffix.startswith(".") and cls.description

    @pytest.mark.parametrize("decimals", [6, 7])
    def test_round_trip_within_half_a_unit(self, decimals):
        path = sample_toolpath()
        x, z, c = self.parse(self.write(path, decimals=decimals))
        assert len(x) == len(path), "every point appears once, nothing missing"
        half = 0.5 * 10.0 ** -decimals * (1 + 1e-9)
        assert np.abs(x - path.X).max() <= half
        assert np.abs(z - path.Z).max() <= half
        assert np.abs(c - path.c).max() <= half
        assert np.all(np.diff(c) > 0), "C is continuous and in order"

    def test_machine_conventions(self):
        path = sample_toolpath()
        x, z, c = self.parse(self.write(path, x_sign=-1, c_sign=-1, z_reference="center",
                                        z_offset=0.25))
        assert np.allclose(x, -path.X, atol=1e-6) and np.allclose(c, -path.c, atol=1e-6)
        assert np.allclose(z, path.z + 0.25, atol=1e-6)

    def test_header_states_the_facts(self):
        text = self.write(sample_toolpath(), source="part.zarr")
        for fact in ("tpkern", "part.zarr", "0.300000 mm", "tip"):
            assert fact in text


class GridSourceTests:
    """Checks every grid source must pass. Set ``source_class``; implement ``make_file``."""

    source_class: type = None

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
