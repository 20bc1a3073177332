"""One truth: every figure a command prints, its page shows and its JSON keeps is the same
number under the same name and aperture (outside the axis zone), read from each of them.
Before, `tpkern error` printed PV 90.42 nm and its page 91.01 nm (the page took the axis
zone in), and `tpkern correct` printed a predicted residual of 0.0 nm two lines below an
executed 0.9 nm without saying which was which."""
import html
import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from tpkern.correction.form_error import AXIS_EXCLUSION_MM
from tpkern_cli import app

RUNNER = CliRunner()


def page_value(page_text: str, name: str) -> float:
    """The figure ``name`` of the page's first table that has it (4 significant digits)."""
    found = re.search(r"<td>" + re.escape(name) + r"</td><td>([-+0-9.e]+)</td>", page_text)
    assert found, name
    return float(found.group(1))


def same(a: float, b: float) -> bool:
    """Equal to the coarser of the two printed precisions (2 decimals, 4 digits)."""
    return abs(a - b) <= max(0.006, 6e-4 * abs(b))


@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    from tpkern.testing.sample_pages import measured_parts

    folder = tmp_path_factory.mktemp("truth")
    return folder, *measured_parts(folder)


def test_error_console_page_and_json_agree(parts):
    folder, nominal, measured = parts
    record = folder / "error.json"
    result = RUNNER.invoke(app, ["error", str(measured[0]), str(nominal), "-o",
                                 str(folder / "error" / "map.png"), "--json", str(record)])
    assert result.exit_code == 0, result.output
    kept = json.loads(record.read_text())["form_error"]
    console = re.search(r"PV ([0-9.]+) nm, RMS ([0-9.]+) nm, PVr ([0-9.]+) nm", result.output)
    text = (folder / "error" / "report.html").read_text()
    where = f" (outside {AXIS_EXCLUSION_MM:g} mm of the axis)"
    for k, name, key in ((1, "PV nm", "pv_nm"), (2, "RMS nm", "rms_nm"),
                         (3, "PVr nm", "pvr_nm")):
        number = float(console.group(k))
        assert same(number, kept[key]) and same(page_value(text, name + where), kept[key])
    assert f"outside {AXIS_EXCLUSION_MM} mm of the axis" in result.output


def test_correct_names_each_residual_the_same_everywhere(parts):
    folder, nominal, measured = parts
    out = folder / "pass"
    result = RUNNER.invoke(app, ["correct", str(nominal), *map(str, measured), "-o", str(out),
                                 "--dialect", "gcode", "--tool-radius", "0.5", "--feed", "0.05",
                                 "--r-out", "2.5"])
    assert result.exit_code == 0, result.output
    said = " ".join(result.output.split())
    report = json.loads((out / "report.json").read_text())
    text = (out / "report.html").read_text()
    for key, words in (("predicted_residual", "geometric (the corrected cloud's points)"),
                       ("predicted_residual_executed", "executed (as the controller moves)")):
        pv = re.search(re.escape(words) + r" PV ([0-9.]+) nm, RMS ([0-9.]+) nm", said)
        assert pv, words
        assert same(float(pv.group(1)), report[key]["pv_nm"])
        assert same(float(pv.group(2)), report[key]["rms_nm"])
        row = re.search(re.escape(html.escape(words)) + r", PV / RMS nm \(outside [0-9.]+ mm "
                        r"of the axis\)</td><td>([0-9.]+) / ([0-9.]+)</td>", text)
        assert row, words
        assert same(float(row.group(1)), report[key]["pv_nm"])
    for line in report["program"]["lines"]:  # the new program, in the console's words
        assert " ".join(line.split()) in said, line
        assert html.escape(line) in text, line
    assert "cycle time s (the new program)" in text
    measured_row = re.search(r"measured error PV ([0-9.]+) nm", said)
    assert same(float(measured_row.group(1)), report["measured_error"]["pv_nm"])
    assert np.isfinite(report["measured_error"]["pv_nm"])
