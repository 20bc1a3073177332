"""Checks before cutting: gouging where the surface is more concave than the nose, clearance."""
import numpy as np
import pytest
from typer.testing import CliRunner

import tpkern
from tpkern.method.checks import check_cut
from tpkern.surfaces.sampling import cartesian_disc


def cloud_of(surface, radius=3.0, spacing=0.02):
    xy, _ = cartesian_disc(radius, spacing=spacing)
    return surface.sample(xy), surface.normal(xy[:, 0], xy[:, 1])


def test_concave_sphere_radius_is_measured_and_gouges_a_larger_nose():
    pts, normals = cloud_of(tpkern.surfaces.analytic.Sphere(5.0))
    ok = check_cut(pts, normals, tool_radius=1.0)
    assert len(ok.gouge) == 0
    assert ok.min_concave_radius == pytest.approx(5.0, rel=0.02)  # every radial section: R
    bad = check_cut(pts, normals, tool_radius=6.0)
    assert len(bad.gouge) > 0.9 * len(pts)


def test_convex_surfaces_never_gouge_and_slopes_are_checked():
    pts, normals = cloud_of(tpkern.surfaces.analytic.Sphere(-5.0))
    result = check_cut(pts, normals, tool_radius=10.0, clearance_deg=20.0)
    assert len(result.gouge) == 0
    steepest = np.degrees(np.arcsin(3.0 / 5.0))  # at the rim of the 3 mm aperture
    assert result.max_slope_deg == pytest.approx(steepest, abs=0.1)
    rho = np.hypot(pts[:, 0], pts[:, 1])
    expected = np.sum(np.degrees(np.arcsin(rho / 5.0)) > 20.0)
    assert abs(len(result.steep) - expected) <= 0.01 * len(pts)


def test_strict_toolpath_refuses_a_gouging_surface(tmp_path):
    from tpkern_cli import app

    pts, _ = cloud_of(tpkern.surfaces.analytic.Sphere(2.0), radius=1.2)
    np.save(tmp_path / "deep.npy", pts)
    out = tmp_path / "p.csv"
    result = CliRunner().invoke(app, ["toolpath", str(tmp_path / "deep.npy"), "-o", str(out),
                                      "--tool-radius", "3.0", "--feed", "0.1", "--r-out", "0.5",
                                      "--strict"])
    assert result.exit_code == 1 and "would gouge" in result.output and not out.exists()
    result = CliRunner().invoke(app, ["toolpath", str(tmp_path / "deep.npy"), "-o", str(out),
                                      "--tool-radius", "3.0", "--feed", "0.1", "--r-out", "0.5",
                                      "--clearance-angle", "10"])
    assert result.exit_code == 0 and "warning:" in result.output and out.exists()
    assert "clearance angle 10" in result.output
