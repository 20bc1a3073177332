"""Files written by tpkern 0.1.0 read by today's code with the same values
(tests/data/v0.1.0/README.md says which commit wrote each); a newer format is refused."""
import json
import shutil

import numpy as np
import pytest

from tpkern.errors import CloudFormatError
from tpkern.io.files import read_cloud, read_toolpath

OLD = __import__("pathlib").Path(__file__).parent / "data" / "v0.1.0"
COLUMNS = ("c", "x", "y", "z", "X", "Z", "cx", "cy", "cz")


def test_a_0_1_0_cloud_store_reads_with_its_points_and_lattice():
    cloud = read_cloud(OLD / "cloud.zarr")
    written = np.load(OLD / "cloud_points.npy")
    assert np.array_equal(cloud.points, written, equal_nan=True)
    assert np.isnan(cloud.points[100, 2])  # the dropout it was written with
    assert cloud.kind == "grid" and cloud.grid.shape == (41, 41)
    assert cloud.grid.spacing == (0.1, 0.1) and cloud.grid.origin == (-2.0, -2.0)


@pytest.mark.parametrize("name", ["toolpath.zarr", "toolpath.csv"])
def test_a_0_1_0_tool_path_reads_with_every_column(name):
    if name.endswith(".csv"):  # 0.1.0's CSV had no record line: its tool is not in it
        with pytest.raises(CloudFormatError, match="does not say its tool: give its "
                                                   "tool_radius"):
            read_toolpath(OLD / name)
    path = read_toolpath(OLD / name, **({"tool_radius": 0.5} if name.endswith(".csv") else {}))
    written = np.load(OLD / "toolpath_columns.npy")
    table = np.column_stack([getattr(path, c) for c in COLUMNS])
    if name.endswith(".zarr"):
        assert np.array_equal(table, written)  # float64 as written
    else:  # the CSV holds 12 decimals: 1e-12 mm
        assert np.abs(table - written).max() <= 0.5e-12 * (1 + 1e-9)
    assert path.tool.radius == 0.5
    assert path.spiral.r_out == 1.5 and abs(path.spiral.feed - 0.1) < 1e-9


def test_a_0_1_0_loop_folder_reads_and_says_what_the_next_pass_needs(tmp_path):
    from tpkern.correction.loop_folder import read_loop
    from tpkern.io.files import read_cloud as read

    loop = tmp_path / "loop"
    shutil.copytree(OLD / "loop", loop)
    manifest = read_loop(loop)  # every file's SHA-256 checked
    assert [p["number"] for p in manifest["passes"]] == [0]
    assert manifest["options"]["tool_radius"] == 0.5 and manifest["options"]["feed"] == 0.1
    assert read(loop / "nominal.zarr").grid is not None
    assert np.array_equal(np.load(loop / "pass-00" / "correction.npy"),
                          np.zeros(len(read(loop / "nominal.zarr").points)))
    from typer.testing import CliRunner

    from tpkern_cli import app

    status = CliRunner().invoke(app, ["loop", "status", str(loop)])
    assert status.exit_code == 0 and "all files as written" in status.output


def test_a_0_1_0_fts_table_reads_from_its_store_and_its_csv():
    from tpkern.fts.files import FTS_FORMAT, read_fts_table

    store = read_fts_table(OLD / "fts" / "fts_table.zarr")
    text = read_fts_table(OLD / "fts" / "fts_table.csv")
    meta = json.loads((OLD / "fts" / "fts.json").read_text())
    assert store["meta"]["format"] == FTS_FORMAT == meta["format"]
    assert store["dz_mm"].shape == (meta["rings"], meta["n_theta"])
    assert np.array_equal(store["r_mm"], np.arange(meta["rings"]) * meta["radial_step_mm"])
    for name in ("r_mm", "theta_deg", "base_mm", "dz_mm"):  # the CSV's 10 decimals
        assert np.abs(store[name] - text[name]).max() <= 0.5e-10 * (1 + 1e-9), name


def version_99(store, tmp_path):
    import zarr

    copy = tmp_path / store.name
    shutil.copytree(store, copy)
    group = zarr.open_group(str(copy), mode="r+")
    meta = dict(group.attrs["tpkern"])
    meta["version"] = 99
    group.attrs["tpkern"] = meta
    return copy


@pytest.mark.parametrize("reader, store, says", [
    (read_cloud, "cloud.zarr", "store format version 99 is newer than this tpkern reads (1)"),
    (read_toolpath, "toolpath.zarr",
     "store format version 99 is newer than this tpkern reads (1)"),
    ("fts", "fts/fts_table.zarr", "FTS table format version 99 is newer than this tpkern "
                                  "(0.2.0) reads (1)"),
])
def test_a_store_claiming_version_99_is_refused_in_one_line(reader, store, says, tmp_path):
    if reader == "fts":
        from tpkern.fts.files import read_fts_table as reader
    copy = version_99(OLD / store, tmp_path)
    with pytest.raises(CloudFormatError) as caught:
        reader(copy)
    message = str(caught.value)
    assert "\n" not in message and str(copy) in message and says in message


def test_a_loop_folder_claiming_version_99_is_refused_naming_both(tmp_path):
    from tpkern.correction.loop_folder import read_loop

    loop = tmp_path / "loop"
    shutil.copytree(OLD / "loop", loop)
    manifest = json.loads((loop / "loop.json").read_text())
    manifest["version"] = 99
    (loop / "loop.json").write_text(json.dumps(manifest))
    with pytest.raises(CloudFormatError, match=r"loop\.json: loop version 99, this tpkern "
                                               r"reads 1"):
        read_loop(loop)
