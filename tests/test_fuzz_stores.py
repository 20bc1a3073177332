"""The zarr cloud store's attributes, surface definitions (TOML) and spiral probe scans
fuzzed (Hypothesis, derandomized): the data, or one error of tpkern's naming the file
(FUZZ_EXAMPLES examples a reader a run)."""
import json
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tpkern.errors import TpkernError
from tpkern.io.files import read_cloud
from tpkern.io.store import write_cloud_store
from tpkern.types import Cloud, GridInfo
from tpkern_plugins.sources.cad_export import SurfaceDefinitionSource
from tpkern_plugins.sources.spiral_probe import SpiralProbeSource

FUZZ_EXAMPLES = 120
SETTINGS = dict(max_examples=FUZZ_EXAMPLES, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture])
JSON = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(-5, 5),
                              st.floats(allow_nan=False, allow_infinity=False),
                              st.text(max_size=5)),
                    lambda inner: st.one_of(st.lists(inner, max_size=3),
                                            st.dictionaries(st.text(max_size=5), inner,
                                                            max_size=3)), max_leaves=8)
FIELDS = ["format", "version", "units", "kind", "grid", "attrs", "layout"]


def reads_or_names(path, read):
    try:
        return read(path)
    except TpkernError as exc:
        assert str(path) in str(exc), exc
        return None


@settings(**SETTINGS)
@given(field=st.sampled_from(FIELDS), value=JSON)
def test_cloud_store_attributes(tmp_path, field, value):
    path = tmp_path / f"c{abs(hash((field, json.dumps(value)))) % 10 ** 8}.zarr"
    points = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.1, 0.1, 1e-3]])
    write_cloud_store(Cloud(points, kind="grid", grid=GridInfo((0.0, 0.0), (0.1, 0.1), (2, 2))),
                      path)
    meta_file = path / "zarr.json"
    meta = json.loads(meta_file.read_text())
    meta["attributes"]["tpkern"][field] = value
    meta_file.write_text(json.dumps(meta))
    cloud = reads_or_names(path, read_cloud)
    if cloud is not None:
        assert cloud.points.shape == (4, 3)


TOML_VALUES = st.one_of(st.floats(-20, 20).map(repr), st.integers(-3, 3000).map(str),
                        st.sampled_from(['"sphere"', '"z1"', '"asphere"', '"nope"', '"halton"',
                                         '"cartesian"', '"spiral"', "true", "nan", "inf",
                                         '"um"', '"mm"', "[1, 2]"]))


@settings(**SETTINGS)
@given(entries=st.lists(st.tuples(st.sampled_from(["surface", "sampling", ""]),
                                  st.sampled_from(["type", "radius", "b", "conic", "grid",
                                                   "aperture", "points", "spacing", "units",
                                                   "dr", "ds", "alpha"]),
                                  TOML_VALUES), max_size=8))
def test_surface_definitions(tmp_path, entries):
    text = ""
    for table in ("", "surface", "sampling"):
        text += f"[{table}]\n" if table else ""
        text += "".join(f"{key} = {value}\n" for t, key, value in entries if t == table)
    path = tmp_path / "surface.toml"
    path.write_text(text)
    cloud = reads_or_names(path, SurfaceDefinitionSource().open)
    if cloud is not None:
        assert cloud.points.shape[1] == 3 and np.isfinite(cloud.points).all(axis=1).any()


@settings(**SETTINGS)
@given(rows=st.lists(st.tuples(*[st.floats(allow_nan=True, allow_infinity=True)] * 3),
                     max_size=30),
       header=st.sampled_from(["rho,theta,z\n", "x,y,z\n", "rho,theta\n", ""]))
def test_probe_scans(tmp_path, rows, header):
    path = tmp_path / "scan.csv"
    path.write_text(header + "".join(",".join(repr(v) for v in row) + "\n" for row in rows))
    cloud = reads_or_names(path, SpiralProbeSource().open)
    if cloud is not None:
        assert cloud.points.shape[1] == 3 and not math.isnan(float(len(cloud.points)))
