"""The pages people look at: every command that writes files writes a report.html, opened here
in a real browser (headless Chromium, no network): no console message, no reference leaving
the page's folder, every map and figure there, the scripts ran (the profiles drawn, the path
inside its zoomable picture), and a screenshot."""
import re

import numpy as np
import pytest

from tpkern.testing import browser
from tpkern.testing.sample_pages import write_sample_pages

needs_chromium = pytest.mark.skipif(browser.CHROMIUM is None,
                                    reason="chromium is not installed (.ci/run installs it)")

# what each command's page must hold, besides the run's facts
HOLDS = {
    "demo": ("Tool-center height - exact (nm)", "The path over XY", "Executed error against the "
             "radius", "toolpath.csv", "summary.json"),
    "error": ("PVr nm", "Fringe Zernike terms", "ISO 10110-5", "sagitta deviation nm",
              "form_error.png", "masked points"),
    "toolpath": ("Tool tip height Z over XY", "The path over XY", "Executed error against the "
                 "radius", "gcode (linear)", "power-pmac (bspline)", "power-pmac-pvt (hermite)"),
    "toolpath --dialect": ("power-pmac-pvt (hermite) - written", "cycle time s", "program bytes",
                           "The axes against the radius", "lathe.toml dashed",
                           "peaks under the machine profile", "part.pmc"),
    "export": ("NC program", "gcode (linear) - written", "The axes against the radius",
               "part.nc", "program bytes"),
    "simulate": ("Simulated cut - nominal", "scallop_flat_nm", "PVr nm", "cut.png"),
    "correct": ("Measured form error", "Correction taken off", "Predicted residual",
                "Fringe Zernike terms of the measured error", "ISO 10110-5 figures of the "
                "measured error", "Gains by band", "power-pmac (bspline) - written",
                "corrected.zarr"),
    "fts-table": ("FTS offsets dz over XY", "Harmonics of dz per revolution", "base.pmc",
                  "fts_table.zarr"),
    "loop": ("The trend over the passes", "Measured, predicted and floor; the gains each band",
             "Registration (first measurement) and the tool set", "The programs",
             "pass-01/report.html"),
    "loop next": ("Corrective loop, pass 1", "Mean measured error", "non-repeatable floor",
                  "Registration of each measurement", "Repeatable error taken off",
                  "Gains and trend", "gcode (linear) - written"),
}


MAPLESS = {"loop"}  # the loop's own page: its trend and tables; the maps are on each pass's


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    return write_sample_pages(tmp_path_factory.mktemp("pages"))


def test_every_command_that_writes_files_writes_a_page(pages):
    assert set(pages) == set(HOLDS)
    for command, page in pages.items():
        text = page.read_text()
        assert "Content-Security-Policy" in text and "default-src 'none'" in text, command
        for needed in HOLDS[command] + ("SHA-256", "<svg", f"tpkern {command.split()[0]}"):
            assert needed in text, (command, needed)
        assert browser.outside_references(page) == [], command
        assert page.stat().st_size <= 1_000_000, (command, page.stat().st_size)  # <= 1 MB
        for link in re.findall(r"<li><a href='([^']+)'", text):  # every file written, linked
            assert (page.parent / link).exists(), (command, link)


@needs_chromium
@pytest.mark.parametrize("command", sorted(HOLDS))
def test_each_page_renders_in_chromium_with_no_network(pages, command, tmp_path):
    shot = tmp_path / "page.png"
    messages, dom = browser.open_page(pages[command], screenshot=shot)
    assert messages == [], messages
    # every map's profile was drawn by the page's own script
    profiles = re.findall(r"<polyline fill=\"none\"[^>]*points=\"([^\"]*)\"", dom)
    maps = pages[command].read_text().count("class=angle")
    assert maps >= (0 if command in MAPLESS else 1)
    assert len([p for p in profiles if len(p.split()) > 50]) == maps
    if "The path over XY" in HOLDS[command] or "written" in " ".join(HOLDS[command]):
        # the path sits in its zoomable picture (not swallowed by an unclosed element)
        assert re.search(r"<svg class=\"zoomable\"[^>]*>(<line[^>]*></line>){2}"
                         r"<polyline class=\"path\"", dom)
    assert shot.stat().st_size > 20_000


@needs_chromium
def test_no_map_shows_the_background_inside_its_aperture(pages):
    """Chromium draws every map's raster and reads its pixels: none inside the aperture is
    transparent. The demo's tool-center map had 4 (bins finer than the spiral's arc step
    near the rim left empty, taken for dropouts)."""
    for command, page in pages.items():
        holes = browser.map_holes(page, margin=1)  # the rim cell aside
        assert (command in MAPLESS or holes) and not any(holes), (command, holes)


@needs_chromium
def test_a_dropout_is_drawn_masked_and_the_pixel_check_sees_a_hole(tmp_path):
    """A real dropout (a 0.4 mm hole in the data) is drawn grey, the masked colour, not the
    background; and the check of the check: the same page with a transparent hole punched
    into its raster is caught."""
    import base64
    import io

    from PIL import Image

    from tpkern.pages.report import MASKED_RGBA, MapPanel, Page, write_report

    xy = np.random.default_rng(0).uniform(-1, 1, (200_000, 2))
    xy = xy[np.hypot(*xy.T) <= 1.0]
    values = np.where(np.hypot(xy[:, 0] - 0.3, xy[:, 1]) < 0.2, np.nan, 1e-6 * xy[:, 0])
    page = write_report(Page("holes", maps=[MapPanel("a map with a dropout", xy, values, 1.0)]),
                        tmp_path / "report.html")
    assert browser.map_holes(page) == [0]
    text = page.read_text()
    data = re.search(r'href="data:image/png;base64,([^"]+)"', text).group(1)
    pixels = np.array(Image.open(io.BytesIO(base64.b64decode(data))).convert("RGBA"))
    grey = np.all(np.abs(pixels[..., :3] / 255.0 - MASKED_RGBA[:3]) < 0.02, axis=2)
    assert grey.sum() > 100  # the dropout, masked
    pixels[grey] = 0  # now punch it through: the background would show
    out = io.BytesIO()
    Image.fromarray(pixels).save(out, format="PNG")
    (tmp_path / "punched.html").write_text(text.replace(data, base64.b64encode(
        out.getvalue()).decode()))
    (holes,) = browser.map_holes(tmp_path / "punched.html")
    assert holes > 100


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


def test_the_executed_error_by_radius_is_the_controllers_own():
    """The page's curve for a dialect is the ring-wise maximum of the per-segment executed
    error: for the program written, sampled as its execution report samples it (its peak is
    the program's e_max); for the others at the segments' ends and middles, a subset of those
    samples (their peak at most e_max, and near it: chords and spline errors peak midway)."""
    import tpkern
    from tpkern.io.nc import execution_report
    from tpkern.pages.program import executed_by_radius
    from tpkern.plugin.dialects import NCOptions
    from tpkern.plugin.registry import get_registry
    from tpkern.surfaces.analytic import CosineSurface
    from tpkern.surfaces.sampling import cartesian_disc

    xy, _ = cartesian_disc(2.0, spacing=0.02)
    path = tpkern.generate_toolpath(tpkern.Cloud(CosineSurface(0.05).sample(xy)),
                                    tool=tpkern.Tool(0.5),
                                    spiral=tpkern.Spiral(r_out=1.2, feed=0.02, angle_step=4))
    options = NCOptions(decimals=8)
    curves = executed_by_radius(path, options, "gcode")
    assert list(curves) == ["gcode (linear)", "power-pmac (bspline)",
                            "power-pmac-pvt (hermite)"]
    for label in curves:
        dialect = label.split()[0]
        predicted = execution_report(path, get_registry().dialect(dialect), options)[
            "predicted_executed"]["e_max"]
        rings, peak = curves[label]
        if dialect == "gcode":
            assert peak.max() == pytest.approx(predicted, rel=1e-12), label
        else:
            assert 0.8 * predicted <= peak.max() <= predicted * (1 + 1e-12), label
        assert rings.min() >= 0 and rings.max() <= 1.2 + 0.5
    # chords grow with the curvature along the turn: G01 is worse than the exact B-spline
    assert curves["gcode (linear)"][1].max() > 10 * curves["power-pmac (bspline)"][1].max()


def test_the_path_drawn_is_every_point_of_the_turns_nearest_the_axis():
    """No thinned whole path (a moire of spokes): every point of the NEAR_AXIS_TURNS turns
    nearest the axis, at most PATH_POINTS, and nothing farther out than they reach."""
    import numpy as np

    import tpkern
    from tpkern.pages.program import NEAR_AXIS_TURNS, PATH_POINTS, drawn_points

    turns = 600
    c = np.arange(0, turns * 360.0, 0.5)
    r = 6.0 - c / 360.0 * 0.01
    zeros = np.zeros_like(c)
    x, y = r * np.cos(np.radians(c)), r * np.sin(np.radians(c))
    path = tpkern.ToolPath(c, x, y, zeros, r, zeros, x, y, zeros)
    pick, reach = drawn_points(path)
    assert len(pick) == min(PATH_POINTS, NEAR_AXIS_TURNS * 720 + 1)
    assert np.all(np.diff(pick) == 1) and pick[-1] == len(c) - 1  # consecutive: the last turns
    assert reach == pytest.approx(r[pick].max()) and reach < 0.1 + NEAR_AXIS_TURNS * 0.01
