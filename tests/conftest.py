import numpy as np
import pytest

pytest_plugins = ["pytester"]  # the arch fixture is tested on a small suite of its own


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


# tests/data holds files for the tests (a fake installed plugin, among others), not tests:
# collecting it for doctests would put the fake plugin on sys.path for every later test
collect_ignore = ["data"]


@pytest.fixture(autouse=True)
def linuxcnc_reads_every_gcode_program(request):
    """After every test that used a tmp_path: each G-code program it wrote there is read by
    LinuxCNC's rs274, move for move against the program's own words (skipped in silence
    where rs274 is not installed: .ci/run installs it)."""
    from tpkern.testing import linuxcnc

    uses = "tmp_path" in request.fixturenames and linuxcnc.RS274 is not None
    folder = request.getfixturevalue("tmp_path") if uses else None  # set up before, kept after
    yield
    if folder is None:
        return
    for path in sorted(folder.rglob("*")):
        if path.is_file() and path.suffix.lower() in (".nc", ".ngc", ".gcode", ".tap") \
                and linuxcnc.is_gcode(path):
            linuxcnc.check_program(path)
            READ_BY_RS274.append(path.name)


READ_BY_RS274: list = []  # the G-code programs rs274 read this session


def pytest_terminal_summary(terminalreporter):
    if READ_BY_RS274:
        terminalreporter.write_line(f"rs274 read {len(READ_BY_RS274)} G-code programs the "
                                    "tests wrote; every one's moves, feed modes and feed "
                                    "rates equal the program's own")
