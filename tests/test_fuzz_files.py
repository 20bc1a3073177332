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


PLY_TYPES = ["char", "uchar", "short", "ushort", "int", "uint", "float", "double", "float32",
             "int8", "list uchar int", "bogus"]


@settings(**SETTINGS)
@given(fmt=st.sampled_from(["ascii", "binary_little_endian", "binary_big_endian", "utf8"]),
       count=st.integers(-1, 4), names=st.lists(st.sampled_from(["x", "y", "z", "nx", "x"]),
                                                max_size=4),
       types=st.lists(st.sampled_from(PLY_TYPES), min_size=4, max_size=4),
       body=st.one_of(st.binary(max_size=60), TEXT.map(lambda rows: lines_of(rows, " ")
                                                         .encode())))
def test_ply_clouds(tmp_path, fmt, count, names, types, body):
    """A PLY header as writers vary it (format, element count, property names and types),
    then a body that may or may not match."""
    from tpkern_plugins.sources.cad_export import PLYSource

    header = f"ply\nformat {fmt} 1.0\nelement vertex {count}\n" + "".join(
        f"property {kind} {name}\n" for kind, name in zip(types, names)) + "end_header\n"
    path = tmp_path / "cloud.ply"
    path.write_bytes(header.encode() + body)
    cloud = reads_or_names(path, PLYSource().open)
    if cloud is not None:
        assert cloud.points.shape[1] == 3 and cloud.points.dtype == np.float64


@settings(**SETTINGS)
@given(ascii=st.booleans(), facets=st.integers(0, 3), count=st.integers(0, 5),
       values=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=40),
       cut=st.integers(0, 400))
def test_stl_clouds(tmp_path, ascii, facets, count, values, cut):
    """ASCII STL (solid/facet/vertex lines, some missing) and binary STL (the 80-byte
    header, a facet count that may lie, 50 bytes a facet), truncated anywhere."""
    import struct

    from tpkern_plugins.sources.cad_export import STLSource

    numbers = iter(values + [0.0] * 40)
    if ascii:
        text = "solid part\n" + "".join(
            "facet normal 0 0 1\nouter loop\n" + "".join(
                f"vertex {next(numbers)!r} {next(numbers)!r} {next(numbers)!r}\n"
                for _ in range(count % 4)) + "endloop\nendfacet\n" for _ in range(facets))
        data = (text + "endsolid part\n").encode()
    else:
        data = b"\0" * 80 + struct.pack("<I", count) + b"".join(
            struct.pack("<12fH", *[next(numbers) for _ in range(12)], 0) for _ in range(facets))
    path = tmp_path / "cloud.stl"
    path.write_bytes(data[:cut] if cut < len(data) else data)
    cloud = reads_or_names(path, STLSource().open)
    if cloud is not None:
        assert cloud.points.shape[1] == 3 and cloud.points.dtype == np.float64
