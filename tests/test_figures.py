"""Fringe Zernike terms and ISO 10110-5 figures of form-error maps, against what built them."""
import numpy as np
import pytest

from tpkern.correction.figures import iso10110_5
from tpkern.correction.zernike import fringe_terms
from tpkern.surfaces.analytic import zernike_index, zernike_value_and_gradient
from tpkern.surfaces.sampling import cartesian_disc


def fringe(j, u, v):
    return zernike_value_and_gradient(*zernike_index(j, "fringe"), u, v, False)[0]


def test_known_fringe_terms_are_recovered():
    """A map of 37 known Fringe terms (nm) over a 4 mm radius: every term to 1e-6 of the
    largest."""
    radius = 4.0
    xy, _ = cartesian_disc(radius, spacing=0.05)
    u, v = xy[:, 0] / radius, xy[:, 1] / radius
    known = np.random.default_rng(7).normal(0.0, 20.0, 37)
    known[3] = 150.0   # power dominates, as on a real part
    values = sum(c * 1e-6 * fringe(j, u, v) for j, c in enumerate(known, start=1))
    found = np.array([t["nm"] for t in fringe_terms(xy, values, radius, 37)])
    assert np.abs(found - known).max() <= 1e-6 * np.abs(known).max()
    assert [t["term"] for t in fringe_terms(xy, values, radius, 37)][:4] == ["Z1", "Z2", "Z3",
                                                                            "Z4"]


def test_iso10110_5_figures_of_a_sphere_plus_astigmatism_equal_their_closed_forms():
    """e = a (2 rho^2 - 1) + b rho^2 cos 2 theta (+ piston and tilt, which the figures leave
    out): sagitta deviation 2 |a|, irregularity 2 |b|, no rotationally symmetric irregularity,
    RMSt sqrt(a^2 / 3 + b^2 / 6), RMSi = RMSa = |b| / sqrt 6 (disc moments)."""
    radius, a, b = 5.0, 120.0, 35.0
    xy, _ = cartesian_disc(radius, spacing=0.01)
    u, v = xy[:, 0] / radius, xy[:, 1] / radius
    values = 1e-6 * (a * (2 * (u * u + v * v) - 1) + b * (u * u - v * v) + 7.0 + 3.0 * u)
    f = iso10110_5(xy, values, radius)
    assert f["sagitta_deviation_nm"] == pytest.approx(2 * a, rel=1e-6)
    assert f["irregularity_nm"] == pytest.approx(2 * b, rel=2e-3)
    assert f["rotationally_symmetric_irregularity_nm"] < 1e-2 * b
    assert f["rms_total_nm"] == pytest.approx(np.sqrt(a * a / 3 + b * b / 6), rel=2e-3)
    assert f["rms_irregularity_nm"] == pytest.approx(b / np.sqrt(6), rel=2e-3)
    assert f["rms_asymmetric_nm"] == pytest.approx(b / np.sqrt(6), rel=2e-3)


def test_a_rotationally_symmetric_irregularity_is_told_from_the_power():
    """Primary spherical (Fringe Z9 = 6 rho^4 - 6 rho^2 + 1, orthogonal to the power term) is
    irregularity, all of it rotationally symmetric: RSI = its PV = 1.5 |c| (from -0.5 at
    rho^2 = 1/2 to 1 at the centre and the rim)."""
    radius, c = 3.0, 40.0
    xy, _ = cartesian_disc(radius, spacing=0.01)
    u, v = xy[:, 0] / radius, xy[:, 1] / radius
    f = iso10110_5(xy, 1e-6 * c * fringe(9, u, v), radius)
    assert f["sagitta_deviation_nm"] < 1e-3 * c   # Z9 is orthogonal to Z4 on the disc
    assert f["irregularity_nm"] == pytest.approx(1.5 * c, rel=1e-3)
    assert f["rotationally_symmetric_irregularity_nm"] == pytest.approx(
        f["irregularity_nm"], rel=2e-2)
    assert f["rms_asymmetric_nm"] < 2e-2 * c


def test_error_prints_and_keeps_the_drawing_figures(tmp_path):
    import json

    from typer.testing import CliRunner

    from tpkern.io.files import write_cloud
    from tpkern.surfaces.analytic import Sphere
    from tpkern.types import Cloud

    xy, grid = cartesian_disc(3.0, spacing=0.05)
    nominal = Sphere(40.0).sample(xy)
    measured = nominal.copy()
    u, v = xy[:, 0] / 3.0, xy[:, 1] / 3.0
    measured[:, 2] += 1e-6 * (50.0 * (2 * (u * u + v * v) - 1) + 20.0 * (u * u - v * v))
    write_cloud(Cloud(nominal, kind="grid", grid=grid), tmp_path / "nominal.zarr")
    np.save(tmp_path / "measured.npy", measured)
    from tpkern_cli import app

    result = CliRunner().invoke(app, ["error", str(tmp_path / "measured.npy"),
                                      str(tmp_path / "nominal.zarr"), "--json",
                                      str(tmp_path / "error.json")])
    assert result.exit_code == 0, result.output
    kept = json.loads((tmp_path / "error.json").read_text())
    assert f"PV {kept['form_error']['pv_nm']:.2f} nm" in result.output  # its summary
    assert "Z4 +50.00 nm" in result.output and "Z5 +20.00 nm" in result.output
    terms = {t["term"]: t["nm"] for t in kept["zernike_fringe"]["terms"]}
    assert len(terms) == 37 and terms["Z4"] == pytest.approx(50.0, abs=0.05)
    assert terms["Z5"] == pytest.approx(20.0, abs=0.05)
    assert kept["iso10110_5"]["sagitta_deviation_nm"] == pytest.approx(100.0, abs=0.1)


@pytest.mark.parametrize("register, radius", [(False, 5.0), (True, 2.0)])
def test_a_measurement_on_another_lattice_gives_the_form_error_to_a_tenth_of_a_nm(register,
                                                                                 radius):
    """A sphere (R 40 mm) nominal on a 20 um lattice, measured on a 25 um lattice of a disc
    0.1 mm smaller with 40 nm of power and 15 nm of astigmatism: the form error at the
    nominal points is the terms' own value, with no sag between the measured points
    (h^2 / 8R = 2 nm) and no spikes where the hull bridges the measured lattice's stepped rim
    (0.46 um before). What is left is the deviation's own sag across those bridges (L ~ 0.5
    mm): 0.14 nm. Registered (six degrees of freedom) the same holds once the rigid motion's
    own share of the terms, a plane here, is taken off both."""
    from tpkern.correction import form_error
    from tpkern.surfaces.analytic import Sphere, ZernikeSurface
    from tpkern.types import Cloud

    xy, grid = cartesian_disc(radius, spacing=0.02)
    nominal = Cloud(Sphere(40.0).sample(xy), kind="grid", grid=grid)
    terms = {4: 40e-6, 5: 15e-6}
    part = ZernikeSurface(terms, norm_radius=radius, radius=40.0)
    measured = Cloud(part.sample(cartesian_disc(radius - 0.1, spacing=0.025)[0]))
    error = form_error(measured, nominal, register=register).error
    u, v = xy[:, 0] / radius, xy[:, 1] / radius
    exact = sum(c * fringe(j, u, v) for j, c in terms.items())
    ok = np.isfinite(error)
    assert ok.sum() > 0.9 * np.pi * (radius - 0.1) ** 2 / 0.02 ** 2
    difference = (error - exact)[ok]
    if register:  # the fitted rigid motion takes a plane of the terms with it
        plane = np.column_stack([np.ones(ok.sum()), xy[ok]])
        difference -= plane @ np.linalg.lstsq(plane, difference, rcond=None)[0]
    off = np.abs(difference) * 1e6
    assert off.max() < 0.25 and np.percentile(off, 99) < 0.02
