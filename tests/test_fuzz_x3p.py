"""X3P files fuzzed (Hypothesis): a valid file with bytes changed, cut short or grown, and
main.xml's fields given other values: the right heights, or one CloudFormatError naming the
file; never another exception (FUZZ_EXAMPLES examples a run)."""
import hashlib
import zipfile

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_plugins import independent_x3p

from tpkern.errors import CloudFormatError
from tpkern_plugins.sources.interferometer import X3PSource

FUZZ_EXAMPLES = 200
Z = np.arange(20, dtype=float).reshape(4, 5) * 1e-7
FIELDS = ["SizeX", "SizeY", "DataType", "Increment", "Offset", "AxisType", "FeatureType",
          "PointDataLink", "MD5ChecksumPointData"]
SETTINGS = dict(deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


def opens_or_names(path):
    try:
        cloud = X3PSource().open(path)
    except CloudFormatError as exc:
        assert str(exc).startswith(str(path)), exc
        return None
    return cloud


@settings(max_examples=FUZZ_EXAMPLES, **SETTINGS)
@given(edits=st.lists(st.tuples(st.integers(0, 10 ** 6), st.integers(0, 255)), max_size=4),
       cut=st.one_of(st.none(), st.integers(0, 10 ** 6)))
def test_changed_bytes(tmp_path, edits, cut):
    path = independent_x3p(tmp_path / "f.x3p", Z, 1e-5)
    data = bytearray(path.read_bytes())
    for where, value in edits:
        data[where % len(data)] = value
    if cut is not None:
        data = data[:cut % (len(data) + 1)]
    path.write_bytes(bytes(data))
    cloud = opens_or_names(path)
    if cloud is not None and not edits and cut is None:
        assert np.allclose(cloud.points[:, 2], Z.ravel() * 1e3)


@settings(max_examples=FUZZ_EXAMPLES, **SETTINGS)
@given(field=st.sampled_from(FIELDS),
       value=st.one_of(st.text(max_size=8), st.integers(-3, 10 ** 9).map(str),
                       st.sampled_from(["D", "F", "I", "L", "X", "nan", "-1", "1e400", ""])))
def test_main_xml_fields(tmp_path, field, value):
    path = independent_x3p(tmp_path / "f.x3p", Z, 1e-5)
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    text = members["main.xml"].decode()
    start = text.index(f"<{field}>") + len(field) + 2
    end = text.index(f"</{field}>", start)
    escaped = value.replace("&", "&amp;").replace("<", "&lt;")
    members["main.xml"] = (text[:start] + escaped + text[end:]).encode()
    members["md5checksum.hex"] = (hashlib.md5(members["main.xml"]).hexdigest()
                                  + " *main.xml\n").encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    opens_or_names(path)
