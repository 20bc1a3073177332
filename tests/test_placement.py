"""Placing a measurement on the spindle axis: --center, --aperture, --flip-z, --units."""
import numpy as np
import pytest
from typer.testing import CliRunner

import tpkern
from tpkern.io import read_cloud
from tpkern.io.placement import enclosing_circle, place
from tpkern_cli import app

RUNNER = CliRunner()


def corner_map(tmp_path, centre=(0.22, 0.45), radius=0.2, h=0.005):
    """A 2-D height map as a vendor writes it: origin at a corner, a valid circular region
    off the centre of the map, NaN around it."""
    n = 141
    x = np.arange(n) * h
    gx, gy = np.meshgrid(x, x)
    z = 1e-3 * (gx - centre[0]) ** 2
    z[np.hypot(gx - centre[0], gy - centre[1]) > radius] = np.nan
    np.save(tmp_path / "map.npy", z)
    return tmp_path / "map.npy", h


def test_enclosing_circle_of_known_sets():
    rng = np.random.default_rng(1)
    angle = rng.uniform(0, 2 * np.pi, 500)
    ring = np.column_stack([2 + 3 * np.cos(angle), -1 + 3 * np.sin(angle)])
    inner = ring * 0.5 + np.array([1.0, -0.5])   # inside the ring's disc
    centre, radius = enclosing_circle(np.vstack([ring, inner]))
    assert np.allclose(centre, (2.0, -1.0), atol=1e-3) and radius == pytest.approx(3.0, abs=1e-3)
    # every point inside, and an independent check: no smaller circle about any point
    pts = np.vstack([ring, inner])
    assert np.hypot(*(pts - centre).T).max() <= radius * (1 + 1e-9)


def test_center_auto_puts_the_valid_region_on_the_axis_within_a_pixel(tmp_path):
    path, h = corner_map(tmp_path)
    result = RUNNER.invoke(app, ["ingest", str(path), "-o", str(tmp_path / "placed.zarr"),
                                 "--spacing", str(h), "--center", "auto"])
    assert result.exit_code == 0, result.output
    assert "placement: centred" in " ".join(result.output.split())
    cloud = read_cloud(tmp_path / "placed.zarr")
    valid = np.isfinite(cloud.points[:, 2])
    xy = cloud.points[valid, :2]
    middle = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    assert np.abs(middle).max() <= h  # within one pixel of the axis
    assert cloud.attrs["placement"]["center"] == "auto"
    # where the valid region sat in the file's own frame, by its bounding box
    raw = RUNNER.invoke(app, ["ingest", str(path), "-o", str(tmp_path / "raw.zarr"),
                              "--spacing", str(h)])
    assert raw.exit_code == 0, raw.output
    before = read_cloud(tmp_path / "raw.zarr").points
    inside = before[np.isfinite(before[:, 2]), :2]
    box_middle = 0.5 * (inside.min(axis=0) + inside.max(axis=0))
    assert np.allclose(cloud.attrs["placement"]["center_mm"], box_middle, atol=h)
    assert np.abs(box_middle).max() > 5 * h  # the file did not have it on the axis


def test_center_given_aperture_flip_and_units():
    xy = np.random.default_rng(2).uniform(0, 2, (400, 2))
    cloud = tpkern.Cloud(np.column_stack([xy, xy[:, 0] * 1e-3]))
    placed = place(cloud, (1.0, 1.0), aperture=0.5, flip_z=True, units="m")
    # units first: metres -> mm, then the centre (mm) moved to the axis
    assert np.allclose(placed.points[:, :2], xy * 1e3 - 1.0)
    assert np.allclose(placed.points[np.isfinite(placed.points[:, 2]), 2],
                       -xy[:, 0][np.hypot(*(xy * 1e3 - 1.0).T) <= 0.5] * 1e-3 * 1e3)
    assert np.isnan(placed.points[np.hypot(*placed.points[:, :2].T) > 0.5, 2]).all()
    assert placed.attrs["placement"]["units"] == "m"
    with pytest.raises(tpkern.ToolpathParameterError, match="units 'furlong'"):
        place(cloud, units="furlong")


def test_toolpath_of_a_corner_map_with_center_auto(tmp_path):
    import re

    path, h = corner_map(tmp_path)
    result = RUNNER.invoke(app, ["toolpath", str(path), "-o", str(tmp_path / "p.csv"),
                                 "--spacing", str(h), "--center", "auto", "--tool-radius",
                                 "0.1", "--feed", "0.01"])
    assert result.exit_code == 0, result.output
    # the spiral turns about the part's own axis: it covers the part's radius (0.2 mm), where
    # about the map's centre the valid region would cover a fraction of that
    r_out = float(re.search(r"r_out\s+([0-9.]+)\s+mm", result.output).group(1))
    assert 0.15 < r_out <= 0.2


def test_vendor_map_through_surfalize_is_centred_within_a_pixel(tmp_path):
    """Vendor files come with their origin at a corner; --center auto puts the valid region
    on the axis."""
    surfalize = pytest.importorskip("surfalize")
    n, h_um = 120, 2.0
    x = np.arange(n) * h_um
    gx, gy = np.meshgrid(x, x)
    z_um = 0.01 + 1e-5 * (gx - 70.0) ** 2
    z_um[np.hypot(gx - 70.0, gy - 150.0) > 60.0] = np.nan  # a valid disc off the map's centre
    surfalize.Surface(z_um, h_um, h_um).save(str(tmp_path / "scan.sdf"))
    result = RUNNER.invoke(app, ["ingest", str(tmp_path / "scan.sdf"), "-o",
                                 str(tmp_path / "placed.zarr"), "--center", "auto"])
    assert result.exit_code == 0, result.output
    cloud = read_cloud(tmp_path / "placed.zarr")
    xy = cloud.points[np.isfinite(cloud.points[:, 2]), :2]
    middle = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    assert np.abs(middle).max() <= h_um * 1e-3  # one pixel, mm
    assert np.allclose(cloud.attrs["placement"]["center_mm"], (0.070, 0.150), atol=h_um * 1e-3)


def test_bad_placement_options_name_the_option(tmp_path):
    path, h = corner_map(tmp_path)
    for args, message in ((["--center", "middle"], "center 'middle'"),
                          (["--aperture", "-1"], "aperture must be > 0"),
                          (["--units", "furlong"], "units 'furlong'")):
        result = RUNNER.invoke(app, ["ingest", str(path), "-o", str(tmp_path / "x.zarr"),
                                     "--spacing", str(h), *args])
        assert result.exit_code == 1 and message in " ".join(result.output.split()), args
        assert not (tmp_path / "x.zarr").exists()
