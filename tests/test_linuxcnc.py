"""LinuxCNC's rs274 reads every form of G-code program tpkern writes, move for move (the
conftest fixture does the same for every program any test writes); a program it cannot read
is caught."""
import io

import numpy as np
import pytest

from tpkern.controller.machine import EXAMPLE_PROFILE, read_profile
from tpkern.plugin.dialects import NCOptions
from tpkern.plugin.registry import get_registry
from tpkern.testing import linuxcnc
from tpkern.testing.conformance import sample_toolpath

pytestmark = pytest.mark.skipif(linuxcnc.RS274 is None, reason="LinuxCNC's rs274 (Debian "
                                "linuxcnc-uspace) is not installed")


@pytest.mark.parametrize("dialect, options", [
    ("gcode", {}), ("gcode-g94", {}), ("gcode", {"decimals": 7}),
    ("gcode", {"machine": "example"}), ("gcode", {"x_sign": -1, "c_sign": -1})])
def test_rs274_reads_each_form_move_for_move(tmp_path, dialect, options):
    if options.get("machine"):
        options = dict(options, machine=read_profile(EXAMPLE_PROFILE))
    path = sample_toolpath()
    stream = io.StringIO()
    get_registry().dialect(dialect).write(path, stream, options=NCOptions(**options))
    out = tmp_path / "p.nc"
    out.write_text(stream.getvalue())
    moves = linuxcnc.check_program(out)
    assert moves >= len(path) + 1  # the rapid, the plunge and every point (leads when timed)
    kinds, xzc, _ = linuxcnc.canonical_moves(out)
    # the rapid above the start, then feeds alone: the plunge, the cut and the retract
    assert kinds[0] == "STRAIGHT_TRAVERSE" and set(kinds[1:]) == {"STRAIGHT_FEED"}
    assert np.isfinite(xzc).all()


def test_a_program_rs274_cannot_read_is_caught(tmp_path):
    out = tmp_path / "bad.nc"
    out.write_text("(tool path by tpkern)\nG90 G21 G18\nG01 X1.0 Z2.0 C3.0 F\nM30\n")
    with pytest.raises(AssertionError, match="rs274"):
        linuxcnc.check_program(out)
    out.unlink()  # not left for the fixture that reads every program a test wrote
