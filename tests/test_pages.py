"""The pages people look at, opened in a real browser (headless Chromium, no network): no
console message, no reference leaving the page's folder, the scripts ran (the profile drawn),
and a screenshot."""
import numpy as np
import pytest

from tpkern.testing import browser

needs_chromium = pytest.mark.skipif(browser.CHROMIUM is None,
                                    reason="chromium is not installed (.ci/run installs it)")


@pytest.fixture(scope="module")
def error_page(tmp_path_factory):
    from typer.testing import CliRunner

    from tpkern.io.files import write_cloud
    from tpkern.surfaces.analytic import Sphere
    from tpkern.surfaces.sampling import cartesian_disc
    from tpkern.types import Cloud
    from tpkern_cli import app

    folder = tmp_path_factory.mktemp("error")
    xy, grid = cartesian_disc(3.0, spacing=0.05)
    nominal = Sphere(40.0).sample(xy)
    measured = nominal.copy()
    u, v = xy[:, 0] / 3.0, xy[:, 1] / 3.0
    measured[:, 2] += 1e-6 * (50.0 * (2 * (u * u + v * v) - 1) + 20.0 * (u * u - v * v))
    measured[::97, 2] = np.nan  # dropouts: masked on the map
    write_cloud(Cloud(nominal, kind="grid", grid=grid), folder / "nominal.zarr")
    np.save(folder / "measured.npy", measured)
    result = CliRunner().invoke(app, ["error", str(folder / "measured.npy"),
                                      str(folder / "nominal.zarr"), "-o",
                                      str(folder / "out" / "form_error.png")])
    assert result.exit_code == 0, result.output
    return folder / "out" / "report.html"


def test_the_error_page_holds_its_figures(error_page):
    text = error_page.read_text()
    assert "Content-Security-Policy" in text and "default-src 'none'" in text
    for needed in ("PVr nm", "Fringe Zernike terms", "ISO 10110-5", "sagitta_deviation_nm",
                   "form_error.png", "SHA-256", "<svg"):
        assert needed in text, needed
    assert browser.outside_references(error_page) == []


@needs_chromium
def test_the_error_page_renders_in_chromium_with_no_network(error_page, tmp_path):
    shot = tmp_path / "error.png"
    messages, dom = browser.open_page(error_page, screenshot=shot)
    assert messages == [], messages
    # the profile's polyline was drawn by the page's own script
    drawn = [p for p in __import__("re").findall(r"<polyline[^>]*points=\"([^\"]*)\"", dom)]
    assert drawn and len(drawn[0].split()) > 100
    assert shot.exists() and shot.stat().st_size > 20_000


@needs_chromium
def test_the_browser_check_catches_an_outside_request_and_a_script_error(tmp_path):
    """The check itself: a page that loads an outside image and throws is caught."""
    bad = tmp_path / "bad.html"
    bad.write_text("<!doctype html><meta http-equiv='Content-Security-Policy' content=\""
                   "default-src 'none'; script-src 'unsafe-inline'\"><img src='http://example."
                   "com/x.png'><script>undefinedFunction()</script>")
    messages, _ = browser.open_page(bad)
    assert any("Content Security Policy" in m for m in messages)
    assert any("undefinedFunction" in m for m in messages)
    assert browser.outside_references(bad) == ["http://example.com/x.png"]


@pytest.fixture(scope="module")
def simulate_page(tmp_path_factory):
    from typer.testing import CliRunner

    from tpkern.surfaces.analytic import CosineSurface
    from tpkern.surfaces.sampling import cartesian_disc
    from tpkern_cli import app

    folder = tmp_path_factory.mktemp("simulate")
    xy, _ = cartesian_disc(2.0, spacing=0.02)
    np.save(folder / "nominal.npy", CosineSurface(0.05).sample(xy))
    runner = CliRunner()
    result = runner.invoke(app, ["toolpath", str(folder / "nominal.npy"), "-o",
                                 str(folder / "path.csv"), "--tool-radius", "0.5", "--feed",
                                 "0.02", "--r-out", "1.2", "--angle-step", "2", "-q"])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["simulate", str(folder / "path.csv"), "--nominal",
                                 str(folder / "nominal.npy"), "--spacing", "0.02", "-o",
                                 str(folder / "out" / "cut.png")])
    assert result.exit_code == 0, result.output
    return folder / "out" / "report.html"


def test_the_simulate_page_holds_the_cut(simulate_page):
    text = simulate_page.read_text()
    for needed in ("Simulated cut - nominal", "scallop_flat_nm", "PVr nm", "cut.png"):
        assert needed in text, needed
    assert browser.outside_references(simulate_page) == []


@needs_chromium
def test_the_simulate_page_renders_in_chromium_with_no_network(simulate_page, tmp_path):
    messages, dom = browser.open_page(simulate_page, screenshot=tmp_path / "simulate.png")
    assert messages == [], messages
    assert "<polyline" in dom and (tmp_path / "simulate.png").stat().st_size > 20_000


@pytest.fixture(scope="module")
def toolpath_page(tmp_path_factory):
    from importlib.resources import files

    from typer.testing import CliRunner

    from tpkern.surfaces.analytic import CosineSurface
    from tpkern.surfaces.sampling import cartesian_disc
    from tpkern_cli import app

    folder = tmp_path_factory.mktemp("toolpath")
    xy, _ = cartesian_disc(2.0, spacing=0.02)
    np.save(folder / "nominal.npy", CosineSurface(0.05).sample(xy))
    profile = folder / "lathe.toml"
    profile.write_bytes(files("tpkern").joinpath("data/machine-example.toml").read_bytes())
    result = CliRunner().invoke(app, ["toolpath", str(folder / "nominal.npy"), "-o",
                                      str(folder / "part.pmc"), "--dialect", "power-pmac-pvt",
                                      "--machine", str(profile), "--tool-radius", "0.5",
                                      "--feed", "0.05", "--r-out", "1.2", "--angle-step", "3",
                                      "-q"])
    assert result.exit_code == 0, result.output
    return folder / "part.pmc.report.html"


def test_the_toolpath_page_holds_the_path_and_the_program(toolpath_page):
    text = toolpath_page.read_text()
    for needed in ("Tool tip height Z over XY", "power-pmac-pvt", "cycle_s", "peaks under the "
                   "machine profile", "part.pmc", "um"):
        assert needed in text, needed
    assert browser.outside_references(toolpath_page) == []


@needs_chromium
def test_the_toolpath_page_renders_in_chromium_with_no_network(toolpath_page, tmp_path):
    messages, dom = browser.open_page(toolpath_page, screenshot=tmp_path / "toolpath.png")
    assert messages == [], messages
    assert "<polyline" in dom and (tmp_path / "toolpath.png").stat().st_size > 20_000
