"""The documentation site builds with `mkdocs build --strict` (a broken link, a page left out
of the navigation or a docstring mkdocstrings cannot read fails it), its command reference
holds every command's --help, and README.md stays what a newcomer reads first."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    pytest.importorskip("mkdocs", reason="the test extras install mkdocs")
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d",
                           str(out)], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"}, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    return out


def test_the_site_builds_strict_with_every_page(site):
    pages = sorted(p.stem for p in (ROOT / "docs").glob("*.md"))
    assert len(pages) >= 15
    for page in pages:
        built = site / ("index.html" if page == "index" else f"{page}/index.html")
        assert built.exists(), page


def test_the_command_reference_is_every_commands_own_help(site):
    from typer.main import get_command

    from tpkern_cli import app

    text = (site / "command-reference" / "index.html").read_text()
    commands = get_command(app).commands
    assert {"toolpath", "export", "correct", "error", "simulate", "fts-table", "loop"} <= set(
        commands)
    for name in commands:
        assert f"tpkern {name}" in text, name
    for sub in ("init", "add", "next", "status"):
        assert f"tpkern loop {sub}" in text
    # the text is the --help itself: an option only --help knows
    assert "--clearance-angle" in text and "--repeatability" in text


def test_the_api_pages_come_from_the_docstrings(site):
    text = re.sub(r"<[^>]+>", "", (site / "api" / "index.html").read_text())
    for name in ("generate_toolpath", "NCDialect", "GridSource", "corrective_pass", "next_pass"):
        assert name in text, name
    assert "Rows with NaN or inf are dropped" in text  # generate_toolpath's own docstring


def test_the_readme_is_short_and_links_into_the_site():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    assert "python -m pip install . && tpkern demo" in readme
    assert 'python -m pip install ".[test]" && python -m pytest -q' in readme
    links = re.findall(r"\]\((docs/[^)#]+)", readme)
    assert len(links) >= 8
    for link in links:
        assert (ROOT / link).exists(), link
