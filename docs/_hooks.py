"""MkDocs hook: the command reference page is written from the commands' own ``--help``, so
it cannot drift from what `tpkern` prints."""
from __future__ import annotations

MARKER = "<!-- every command's --help -->"


def on_page_markdown(markdown, page, config, files):
    if page.file.src_uri != "command-reference.md":
        return markdown
    return markdown.replace(MARKER, command_reference())


def command_reference() -> str:
    from typer.main import get_command
    from typer.testing import CliRunner

    from tpkern_cli import app

    group = get_command(app)
    sections = []

    def walk(command, words):
        result = CliRunner().invoke(app, [*words, "--help"],
                                    env={"COLUMNS": "100", "TERM": "dumb", "NO_COLOR": "1"})
        if result.exit_code != 0:
            raise RuntimeError(f"tpkern {' '.join(words)} --help failed: {result.output}")
        title = " ".join(["tpkern", *words])
        sections.append(f"## {title}\n\n```text\n{result.output.rstrip()}\n```\n")
        for name, child in (getattr(command, "commands", None) or {}).items():  # a group
            walk(child, [*words, name])

    walk(group, [])
    return "\n".join(sections)
