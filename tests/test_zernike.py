"""Zernike surface definitions (Fringe and Noll orderings on a base conic)."""
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from tpkern.surfaces.analytic import EvenAsphere, ZernikeSurface, zernike_index

RHO = np.linspace(0.0, 1.0, 7)[:, None]
THETA = np.linspace(0.0, 2 * np.pi, 9)[None, :]
U, V = RHO * np.cos(THETA), RHO * np.sin(THETA)

# closed forms in polar coordinates (peak-normalised Fringe, RMS-normalised Noll)
FRINGE = {1: (0, 0, lambda r, t: 1.0 + 0 * r * t), 2: (1, 1, lambda r, t: r * np.cos(t)),
          3: (1, -1, lambda r, t: r * np.sin(t)), 4: (2, 0, lambda r, t: 2 * r ** 2 - 1 + 0 * t),
          5: (2, 2, lambda r, t: r ** 2 * np.cos(2 * t)),
          7: (3, 1, lambda r, t: (3 * r ** 3 - 2 * r) * np.cos(t)),
          9: (4, 0, lambda r, t: 6 * r ** 4 - 6 * r ** 2 + 1 + 0 * t),
          10: (3, 3, lambda r, t: r ** 3 * np.cos(3 * t)),
          16: (6, 0, lambda r, t: 20 * r ** 6 - 30 * r ** 4 + 12 * r ** 2 - 1 + 0 * t)}
NOLL = {4: (2, 0, lambda r, t: math.sqrt(3) * (2 * r ** 2 - 1) + 0 * t),
        5: (2, -2, lambda r, t: math.sqrt(6) * r ** 2 * np.sin(2 * t)),
        6: (2, 2, lambda r, t: math.sqrt(6) * r ** 2 * np.cos(2 * t)),
        7: (3, -1, lambda r, t: math.sqrt(8) * (3 * r ** 3 - 2 * r) * np.sin(t)),
        8: (3, 1, lambda r, t: math.sqrt(8) * (3 * r ** 3 - 2 * r) * np.cos(t)),
        11: (4, 0, lambda r, t: math.sqrt(5) * (6 * r ** 4 - 6 * r ** 2 + 1) + 0 * t)}


@pytest.mark.parametrize("ordering, table", [("fringe", FRINGE), ("noll", NOLL)])
def test_terms_against_their_closed_forms(ordering, table):
    for j, (n, m, closed) in table.items():
        assert zernike_index(j, ordering) == (n, m), j
        surface = ZernikeSurface({j: 1.0}, norm_radius=1.0, ordering=ordering)
        assert np.allclose(surface.height(U, V), closed(RHO, THETA), atol=1e-13), j


def test_noll_terms_are_orthonormal_on_the_unit_disc():
    # Gauss-Legendre in rho (weight rho) x uniform in theta: exact for these polynomials
    nodes, weights = np.polynomial.legendre.leggauss(24)
    rho, w_rho = 0.5 * (nodes + 1), 0.5 * weights
    theta = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    r, t = np.meshgrid(rho, theta, indexing="ij")
    weight = (w_rho * rho)[:, None] * np.full(theta.size, 2 * np.pi / theta.size)[None, :] / np.pi
    values = [ZernikeSurface({j: 1.0}, 1.0, "noll").height(r * np.cos(t), r * np.sin(t))
              for j in range(1, 16)]
    gram = np.array([[np.sum(a * b * weight) for b in values] for a in values])
    assert np.allclose(gram, np.eye(15), atol=1e-12)


def test_gradient_against_finite_differences_on_a_base_conic():
    surface = ZernikeSurface({4: 2e-3, 5: -1e-3, 8: 5e-4, 9: 3e-4, 12: -2e-4, 16: 1e-4},
                             norm_radius=8.0, ordering="fringe", radius=-80.0, conic=-0.5)
    x, y = np.meshgrid(np.linspace(-6, 6, 13), np.linspace(-6, 6, 13))
    step = 1e-5
    fx, fy = surface.gradient(x, y)
    dx = (surface.height(x + step, y) - surface.height(x - step, y)) / (2 * step)
    dy = (surface.height(x, y + step) - surface.height(x, y - step)) / (2 * step)
    assert np.abs(fx - dx).max() < 1e-9 and np.abs(fy - dy).max() < 1e-9
    assert np.isfinite(surface.gradient(0.0, 0.0)).all()  # exact at the centre
    # the base conic is the plain even asphere
    flat = ZernikeSurface({}, 8.0, "fringe", radius=-80.0, conic=-0.5)
    assert np.allclose(flat.height(x, y), EvenAsphere(-80.0, -0.5).height(x, y), atol=0)


def test_zernike_from_the_command_line_and_a_toml_definition(tmp_path):
    from tpkern_cli import app

    runner = CliRunner()
    result = runner.invoke(app, ["surface", "zernike", "-p", "z4=1e-3", "-p", "z9=2e-4", "-p",
                                 "norm_radius=5", "-p", "radius=-60", "--aperture", "5",
                                 "--points", "2e3", "-o", str(tmp_path / "z.npy")])
    assert result.exit_code == 0, result.output
    points = np.load(tmp_path / "z.npy")
    expected = ZernikeSurface({4: 1e-3, 9: 2e-4}, 5.0, "fringe", -60.0).height(*points[:, :2].T)
    assert np.allclose(points[:, 2], expected, atol=1e-15)
    (tmp_path / "f.toml").write_text(
        '[surface]\ntype = "zernike"\nordering = "noll"\nnorm_radius = 4.0\nz6 = 5e-4\n'
        '[sampling]\naperture = 4.0\npoints = 2000\n')
    result = runner.invoke(app, ["ingest", str(tmp_path / "f.toml"), "-o",
                                 str(tmp_path / "f.npy")])
    assert result.exit_code == 0, result.output
    points = np.load(tmp_path / "f.npy")
    expected = ZernikeSurface({6: 5e-4}, 4.0, "noll").height(*points[:, :2].T)
    assert np.allclose(points[:, 2], expected, atol=1e-15)
    bad = runner.invoke(app, ["surface", "zernike", "-p", "ordering=ansi", "-o",
                              str(tmp_path / "b.npy")])
    assert bad.exit_code == 1 and "ordering" in bad.output
