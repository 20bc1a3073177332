"""The plain-file readers fuzzed (Hypothesis): ASCII and NPY clouds, CSV tool paths, tool-edge
files. Whatever the bytes, either the data or one error of tpkern's naming the file; never
another exception (FUZZ_EXAMPLES examples a reader a run)."""
import io

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tpkern.errors import TpkernError
from tpkern.io.files import read_cloud, read_toolpath
from tpkern.tool.edge import read_edge

FUZZ_EXAMPLES = 150
SETTINGS = dict(max_examples=FUZZ_EXAMPLES, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture])
CELLS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                  st.integers(-10, 10).map(str), st.sampled_from(["", "x", "nan", "1e999",
                                                                  "-", "1,2", "#", "\t"]))
TEXT = st.lists(st.lists(CELLS, min_size=0, max_size=5), max_size=12)
HEADERS = ["", "x,y,z\n", "# a comment\n", "c,x,y,z,X,Z,cx,cy,cz\n",
           "angle_deg,delta_nm\n", "x_mm,z_mm\n"]


def lines_of(rows, separator):
    return "".join(separator.join(row) + "\n" for row in rows)


def reads_or_names(path, reader, **options):
    try:
        return reader(path, **options)
    except TpkernError as exc:
        assert str(path) in str(exc), exc
        return None


@pytest.mark.parametrize("suffix, separator", [(".csv", ","), (".xyz", " "), (".txt", "\t")])
def test_ascii_clouds(tmp_path, suffix, separator):
    @settings(**SETTINGS)
    @given(header=st.sampled_from(HEADERS), rows=TEXT)
    def check(header, rows):
        path = tmp_path / f"cloud{suffix}"
        path.write_text(header + lines_of(rows, separator))
        cloud = reads_or_names(path, read_cloud)
        if cloud is not None:
            assert cloud.points.ndim == 2 and cloud.points.shape[1] == 3

    check()


@settings(**SETTINGS)
@given(data=st.binary(max_size=300), shape=st.sampled_from([(0,), (4,), (3, 3), (2, 4),
                                                             (5, 3), (2, 2, 3)]),
       dtype=st.sampled_from(["<f8", "<f4", "<i4", "|b1", "<c16", "|S3"]))
def test_npy_clouds(tmp_path, data, shape, dtype):
    path = tmp_path / "cloud.npy"
    buffer = io.BytesIO()
    np.save(buffer, np.zeros(shape, dtype=dtype))
    good = buffer.getvalue()
    path.write_bytes(good if not data else good[:len(good) // 2] + data)
    cloud = reads_or_names(path, read_cloud)
    if cloud is not None:
        assert cloud.points.shape[1] == 3 and cloud.points.dtype == np.float64


@settings(**SETTINGS)
@given(header=st.sampled_from(HEADERS), rows=TEXT)
def test_csv_tool_paths(tmp_path, header, rows):
    path = tmp_path / "path.csv"
    path.write_text(header + lines_of(rows, ","))
    reads_or_names(path, read_toolpath, tool_radius=0.5)


@settings(**SETTINGS)
@given(header=st.sampled_from(HEADERS), rows=TEXT,
       radius=st.one_of(st.none(), st.floats(-1.0, 2.0)))
def test_tool_edge_files(tmp_path, header, rows, radius):
    path = tmp_path / "edge.csv"
    path.write_text(header + lines_of(rows, ","))
    reads_or_names(path, read_edge, radius=radius)


def test_edge_points_that_span_no_arc_are_refused_by_name(tmp_path):
    """Found by the fuzzing: three equal points had ended in numpy's LinAlgError."""
    for rows in (["0,0", "0,0", "0,0"], ["0,0", "1,1", "2,2", "3,3"]):
        path = tmp_path / "edge.csv"
        path.write_text("x_mm,z_mm\n" + "\n".join(rows) + "\n")
        with pytest.raises(TpkernError, match=r"edge.csv: .*do not span an arc"):
            read_edge(path)
