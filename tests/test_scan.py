"""Spiral probe scans: own triangulation, normals from it, resampling, the source plugin."""
import numpy as np
import pytest
from scipy.spatial import Delaunay

import tpkern
from tpkern.io.resample import resample_to_grid
from tpkern.method.scan import triangulation_normals, zipper_triangles
from tpkern.surfaces.sampling import spiral_scan
from tpkern.testing.conformance import GridSourceTests
from tpkern.testing.reference import quadratic_fit_numpy
from tpkern_plugins.sources.spiral_probe import SpiralProbeSource


@pytest.fixture(scope="module")
def scan_xy():
    return spiral_scan(1.0, dr=0.02, ds=0.02)


def test_zipper_triangles_are_the_delaunay_triangles_inside(scan_xy):
    pts = np.column_stack([scan_xy, np.zeros(len(scan_xy))])
    ours = {tuple(sorted(t)) for t in zipper_triangles(pts).tolist()}
    delaunay = Delaunay(scan_xy).simplices
    rho = np.hypot(scan_xy[:, 0], scan_xy[:, 1])
    inner = np.all((rho[delaunay] < 0.95) & (rho[delaunay] > 0.1), axis=1)
    theirs = {tuple(sorted(t)) for t in delaunay[inner].tolist()}
    assert len(theirs - ours) / len(theirs) < 0.005  # the same strip, but for rare near-ties


def test_each_inner_point_is_surrounded_by_its_triangles(scan_xy):
    pts = np.column_stack([scan_xy, np.zeros(len(scan_xy))])
    tri = zipper_triangles(pts)
    total = np.zeros(len(pts))
    for corner in range(3):
        e1 = scan_xy[tri[:, (corner + 1) % 3]] - scan_xy[tri[:, corner]]
        e2 = scan_xy[tri[:, (corner + 2) % 3]] - scan_xy[tri[:, corner]]
        cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        angle = np.abs(np.arctan2(cross, np.einsum("ij,ij->i", e1, e2)))
        total += np.bincount(tri[:, corner], weights=angle, minlength=len(pts))
    rho = np.hypot(scan_xy[:, 0], scan_xy[:, 1])
    inside = (rho < 0.95) & (rho > 0.1)
    assert np.allclose(total[inside], 2 * np.pi, atol=1e-9)


def test_triangulation_normals_of_a_plane_are_exact(scan_xy):
    pts = np.column_stack([scan_xy, 0.3 * scan_xy[:, 0] - 0.2 * scan_xy[:, 1]])
    n = triangulation_normals(pts)
    exact = np.array([-0.3, 0.2, 1.0]) / np.sqrt(1.13)
    # near the axis the innermost turns' faces make no proper fan: those points take a
    # quadratic fit's normal (exact for a plane to the 6 x 6 solve's ~1e-9)
    spacing = np.sqrt(np.ptp(pts[:, 0]) * np.ptp(pts[:, 1]) / len(pts))
    away = np.hypot(pts[:, 0], pts[:, 1]) >= 20 * spacing
    assert np.abs(n[away] - exact).max() < 1e-13
    assert np.abs(n - exact).max() < 1e-8


def test_triangulation_normals_converge_on_z1():
    surface = tpkern.surfaces.analytic.CosineSurface(1.0)
    errors = []
    for h in (0.04, 0.02):
        xy = spiral_scan(3.0, h, h)
        pts = surface.sample(xy)
        n = triangulation_normals(pts)
        exact = surface.normal(xy[:, 0], xy[:, 1])
        inner = np.hypot(xy[:, 0], xy[:, 1]) < 2.9
        errors.append(np.degrees(np.arccos(np.clip((n * exact).sum(1), -1, 1)))[inner].mean())
    assert errors[1] < errors[0] / 1.8  # about first order in h on an irregular strip


def test_resample_matches_lstsq_and_is_exact_for_quadratics(rng):
    xy = spiral_scan(1.0, 0.03, 0.03)
    z = 0.2 + 0.1 * xy[:, 0] - 0.3 * xy[:, 1] + 0.05 * xy[:, 0] ** 2 - 0.02 * xy[:, 0] * xy[:, 1]
    grid = resample_to_grid(np.column_stack([xy, z]), 0.05)
    gx, gy = grid.points[:, 0], grid.points[:, 1]
    exact = 0.2 + 0.1 * gx - 0.3 * gy + 0.05 * gx ** 2 - 0.02 * gx * gy
    assert np.abs(grid.points[:, 2] - exact).max() < 1e-13
    assert grid.kind == "grid" and np.hypot(gx, gy).max() <= 1.0 - 0.05 + 1e-12
    # a non-quadratic surface: the fit of the 16 nearest points, as numpy.linalg.lstsq does it
    pts = tpkern.surfaces.analytic.CosineSurface(2.0).sample(xy)
    grid = resample_to_grid(pts, 0.05)
    idx, _ = tpkern.nearest_neighbours(pts, 16, query=grid.points[:, :2])
    rows = rng.choice(len(grid), 20, replace=False)
    fit = quadratic_fit_numpy(pts, idx[rows], grid.points[rows, :2])
    assert np.abs(fit[:, 0] - grid.points[rows, 2]).max() < 1e-12


class TestSpiralProbe(GridSourceTests):
    source_class = SpiralProbeSource

    def make_file(self, tmp_path):
        xy = spiral_scan(0.5, 0.05, 0.05)
        rho, theta = np.hypot(xy[:, 0], xy[:, 1]), np.degrees(np.arctan2(xy[:, 1], xy[:, 0]))
        z = 0.01 * rho ** 2
        path = tmp_path / "scan.csv"
        np.savetxt(path, np.column_stack([rho, theta, z]), delimiter=",", header="rho,theta,z",
                   comments="", fmt="%.17g")
        t = np.deg2rad(theta)
        return path, np.column_stack([rho * np.cos(t), rho * np.sin(t), z])


def test_toolpath_from_a_probe_scan_with_its_own_triangulation(tmp_path):
    from typer.testing import CliRunner

    from tpkern_cli import app

    surface = tpkern.surfaces.analytic.Sphere(20.0)
    xy = spiral_scan(3.0, 0.01, 0.01)
    pts = surface.sample(xy)
    rho, theta = np.hypot(xy[:, 0], xy[:, 1]), np.degrees(np.arctan2(xy[:, 1], xy[:, 0]))
    np.savetxt(tmp_path / "scan.csv", np.column_stack([rho, theta, pts[:, 2]]), delimiter=",",
               header="rho,theta,z", comments="", fmt="%.17g")
    out = tmp_path / "p.zarr"
    result = CliRunner().invoke(app, ["toolpath", str(tmp_path / "scan.csv"), "-o", str(out),
                                      "--normals", "scan-triangulation", "--tool-radius", "0.5",
                                      "--r-out", "2.0", "--feed", "0.02", "-q"])
    assert result.exit_code == 0, result.output
    path = tpkern.io.files.read_toolpath(out)
    # rotational symmetry: the exact center is the sphere of radius R - r_T about (0, 0, R)
    exact = 20.0 - np.sqrt(19.5 ** 2 - path.x ** 2 - path.y ** 2)
    assert np.abs(path.z - exact).max() * 1e6 < 10.0  # nm; linear in h = 10 um
    result = CliRunner().invoke(app, ["ingest", str(tmp_path / "scan.csv"), "-o",
                                      str(tmp_path / "grid.zarr"), "--resample", "0.01"])
    assert result.exit_code == 0, result.output
    assert tpkern.io.files.read_cloud(tmp_path / "grid.zarr").kind == "grid"
