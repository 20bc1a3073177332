"""Machine profiles fuzzed (Hypothesis): whatever the file holds, either a profile or one
CloudFormatError that names the file; never another exception. A bounded number of examples
(FUZZ_EXAMPLES) in every run."""
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tpkern.controller.machine import read_profile
from tpkern.errors import CloudFormatError

FUZZ_EXAMPLES = 300
KEYS = ["velocity", "acceleration", "jerk", "bandwidth", "rpm_min", "rpm_max",
        "cutting_speed_min", "cutting_speed_max", "margin", "band_fraction", "stroke", "speed"]
TABLES = ["axes.X", "axes.Z", "axes.C", "axes.Q", "spindle", "schedule", "fts", "tool"]


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'


values = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 10 ** 6),
                   st.booleans(), st.text(alphabet="abc -_.0123", max_size=6))
tables = st.dictionaries(st.sampled_from(TABLES),
                         st.dictionaries(st.sampled_from(KEYS), values, max_size=5),
                         max_size=5)


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tables=tables, name=st.one_of(st.none(), values))
def test_any_profile_reads_or_names_the_file_and_the_field(tmp_path, tables, name):
    text = "" if name is None else f"name = {toml_value(name)}\n"
    for table, fields in tables.items():
        text += f"[{table}]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in fields.items())
    path = tmp_path / "fuzzed.toml"
    path.write_text(text)
    try:
        profile = read_profile(path)
    except CloudFormatError as exc:
        assert str(exc).startswith(str(path)), exc
        return
    for limits in profile.axes.values():  # what was read is what a schedule may use
        for value in (limits.velocity, limits.acceleration, limits.jerk, limits.bandwidth):
            assert value is None or (isinstance(value, float) and 0 < value < math.inf)
    assert all(0 < v <= 1 for v in profile.schedule.values())


@settings(max_examples=FUZZ_EXAMPLES // 3, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=200))
def test_any_bytes_read_or_name_the_file(tmp_path, data):
    path = tmp_path / "bytes.toml"
    path.write_bytes(data)
    try:
        read_profile(path)
    except CloudFormatError as exc:
        assert str(exc).startswith(str(path))


def test_a_boolean_is_no_limit(tmp_path):
    path = tmp_path / "b.toml"
    path.write_text("[axes.Z]\nvelocity = true\n")
    with pytest.raises(CloudFormatError, match="axes.Z.velocity must be a number"):
        read_profile(path)
