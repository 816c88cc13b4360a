"""docs/cli.md is the argparse help of the current code."""

from __future__ import annotations

import argparse
from pathlib import Path

from workshop_sim.cli import COMMANDS, build_parser
from workshop_sim.cli.docs import cli_markdown, main

CLI_MD = Path(__file__).parents[1] / "docs" / "cli.md"


def test_cli_md_is_current():
    assert CLI_MD.read_text() == cli_markdown(), (
        "docs/cli.md is out of date: run python -m workshop_sim.cli.docs docs/cli.md"
    )


def test_every_registered_command_has_a_section():
    text = cli_markdown()
    parser = build_parser()
    registered = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert list(registered.choices) == [c for c in COMMANDS if c in registered.choices]
    for name in registered.choices:
        assert f"## `workshop-sim {name}`" in text


def test_help_width_does_not_depend_on_the_terminal(monkeypatch):
    monkeypatch.setenv("COLUMNS", "40")
    narrow = cli_markdown()
    monkeypatch.setenv("COLUMNS", "250")
    assert cli_markdown() == narrow


def test_check_mode(tmp_path, capsys):
    stale = tmp_path / "cli.md"
    stale.write_text("old\n")
    assert main([str(stale), "--check"]) == 1
    assert "out of date" in capsys.readouterr().out
    assert main([str(stale)]) == 0
    assert main([str(stale), "--check"]) == 0


def _quickstart(text: str) -> str:
    # The first fenced block after the "## Quickstart" heading.
    section = text.split("## Quickstart", 1)[1]
    return section.split("```", 2)[1]


def test_index_quickstart_is_the_readme_quickstart():
    root = Path(__file__).parents[1]
    readme = (root / "README.md").read_text()
    index = (root / "docs" / "index.md").read_text()
    assert _quickstart(index) == _quickstart(readme)


def _test_command(quickstart: str) -> str:
    (line,) = [ln for ln in quickstart.splitlines() if ln.startswith("python -m pytest")]
    return line.strip()


def test_ci_runs_the_readme_test_command():
    root = Path(__file__).parents[1]
    readme = (root / "README.md").read_text()
    ci = (root / ".ci" / "run").read_text()
    command = _test_command(_quickstart(readme))
    assert [ln.strip() for ln in ci.splitlines() if "pytest" in ln and "pip" not in ln] == [command]


def test_the_readme_and_the_index_list_every_doc():
    root = Path(__file__).parents[1]
    docs = sorted(p.name for p in (root / "docs").glob("*.md"))
    readme = (root / "README.md").read_text().split("## Documentation", 1)[1]
    index = (root / "docs" / "index.md").read_text().split("## Where to read more", 1)[1]
    assert [d for d in docs if f"`docs/{d}`" not in readme] == []
    assert [d for d in docs if d != "index.md" and f"]({d})" not in index] == []
