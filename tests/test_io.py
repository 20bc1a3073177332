"""Files: round trips of every format, and clear errors on bad input."""
import numpy as np
import pytest

import tpkern
from tpkern.errors import CloudFormatError
from tpkern.io import read_cloud, read_toolpath, write_cloud, write_toolpath


@pytest.fixture
def cloud(rng):
    gx, gy = np.meshgrid(0.1 * np.arange(25), 0.1 * np.arange(20))  # on its grid's nodes
    pts = np.column_stack([gx.ravel(), gy.ravel(), rng.normal(size=500)])
    pts[7] = np.nan
    return tpkern.Cloud(pts, kind="grid", grid=tpkern.GridInfo((0.0, 0.0), (0.1, 0.1), (20, 25)),
                        attrs={"source": "test"})


@pytest.mark.parametrize("suffix", [".npy", ".zarr", ".csv", ".xyz", ".txt"])
def test_cloud_round_trip(tmp_path, cloud, suffix):
    path = tmp_path / f"c{suffix}"
    write_cloud(cloud, path)
    back = read_cloud(path)
    assert np.array_equal(back.points, cloud.points, equal_nan=True)
    if suffix == ".zarr":
        assert back.kind == "grid" and back.grid == cloud.grid and back.attrs == cloud.attrs


def test_zarr_store_layout(tmp_path, cloud):
    import zarr

    write_cloud(cloud, tmp_path / "c.zarr")
    group = zarr.open_group(str(tmp_path / "c.zarr"), mode="r")
    assert group.metadata.zarr_format == 3
    meta = group.attrs["tpkern"]
    assert meta["format"] == "tpkern.cloud" and meta["version"] == 1 and meta["units"] == "mm"
    assert group["points"].dtype == np.float64 and group["points"].shape == (500, 3)


def test_ascii_with_comments_header_and_commas(tmp_path):
    path = tmp_path / "scan.csv"
    path.write_text("# probe scan\nx,y,z\n0,0,1.5\n# mid comment\n1,0,2.5\n0,1,3.5\n")
    assert read_cloud(path).points.tolist() == [[0, 0, 1.5], [1, 0, 2.5], [0, 1, 3.5]]


def test_toolpath_round_trip(tmp_path):
    g = np.linspace(-1.2, 1.2, 41)
    x, y = [a.ravel() for a in np.meshgrid(g, g)]
    path = tpkern.generate_toolpath(np.column_stack([x, y, 0.1 * x * y]),
                                    spiral=tpkern.Spiral(r_out=1.0, feed=0.1, angle_step=5))
    write_toolpath(path, tmp_path / "p.zarr")
    write_toolpath(path, tmp_path / "p.csv")
    exact = read_toolpath(tmp_path / "p.zarr")
    fixed = read_toolpath(tmp_path / "p.csv")
    assert open(tmp_path / "p.csv").readlines()[1].strip() == "c,x,y,z,X,Z,cx,cy,cz"
    for name in "c x y z X Z cx cy cz".split():
        assert np.array_equal(getattr(exact, name), getattr(path, name))
        assert np.abs(getattr(fixed, name) - getattr(path, name)).max() <= 5e-13
    assert exact.tool == path.tool and exact.spiral == path.spiral


@pytest.mark.parametrize("name, content, message", [
    ("bad.xyz", "0 0 0\n1 0 0\n1 x 0\n", "line 3"),
    ("short.csv", "0,0,0\n1,0\n", "line 2"),
    ("empty.xyz", "", "empty"),
    ("comments.xyz", "# nothing\n", "empty"),
    ("two.txt", "0 0\n1 1\n", "expected 3"),
])
def test_bad_ascii_names_file_and_line(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(CloudFormatError, match=message) as info:
        read_cloud(path)
    assert name in str(info.value)


def test_bad_npy(tmp_path):
    np.save(tmp_path / "flat.npy", np.zeros((10, 2)))
    with pytest.raises(CloudFormatError, match=r"shape \(10, 2\)"):
        read_cloud(tmp_path / "flat.npy")
    np.save(tmp_path / "ok.npy", np.zeros((1000, 3)))
    data = (tmp_path / "ok.npy").read_bytes()
    (tmp_path / "cut.npy").write_bytes(data[: len(data) // 2])
    with pytest.raises(CloudFormatError, match="cut.npy"):
        read_cloud(tmp_path / "cut.npy")
    (tmp_path / "junk.npy").write_bytes(b"not numpy at all")
    with pytest.raises(CloudFormatError, match="junk.npy"):
        read_cloud(tmp_path / "junk.npy")


def test_bad_store_and_suffix(tmp_path):
    with pytest.raises(CloudFormatError, match="unknown suffix '.stl'"):
        read_cloud(tmp_path / "part.stl")
    (tmp_path / "empty.zarr").mkdir()
    with pytest.raises(CloudFormatError, match="empty.zarr"):
        read_cloud(tmp_path / "empty.zarr")
    with pytest.raises(CloudFormatError, match="no such file"):
        read_cloud(tmp_path / "missing.npy")


def test_failed_write_leaves_nothing(tmp_path, cloud, monkeypatch):
    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "save", broken)
    with pytest.raises(OSError):
        write_cloud(cloud, tmp_path / "c.npy")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("decimals", [12, 10, 6, 1])
def test_fixed_decimal_text_is_pythons_to_the_character(decimals, rng):
    """The CSV writer's digits (integer arithmetic on whole columns) against Python's
    "%.<d>f" (correctly rounded, ties to even): random values of every scale, exact ties
    (dyadic values), negative zero, negatives that round to zero, the largest integer part
    it takes, and the tables it hands to Python (NaN, inf, too large)."""
    from tpkern.io.fixed import format_fixed

    def python(table):
        row = ",".join([f"%.{decimals}f"] * table.shape[1]) + "\n"
        return (row * table.shape[0]) % tuple(table.ravel().tolist())

    edge = np.array([[0.0, -0.0, 1 / 8192, -1 / 8192, 0.5e-12, 2.5, 1e14 + 0.5,
                      9.999999999999e14, -1e-13]])
    tables = [rng.normal(0, 10, (3000, 9)), rng.normal(0, 1e-9, (500, 9)),
              rng.uniform(-1e6, 1e6, (500, 9)), edge, rng.integers(-10**6, 10**6, (500, 9))
              / 2.0 ** 13, np.round(rng.normal(0, 5, (500, 4)), decimals),
              np.array([[np.nan, 1.0, -np.inf]]), np.array([[2e15, 1.0]])]
    for table in tables:
        assert format_fixed(table, decimals) == python(table)
