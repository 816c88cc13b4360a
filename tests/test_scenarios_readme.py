"""scenarios/README.md lists every shipped scenario, and every command in it runs."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from workshop_sim.cli import main

ROOT = Path(__file__).parent.parent
README = ROOT / "scenarios" / "README.md"
COMMANDS = [
    shlex.split(line)[1:]
    for block in re.findall(r"```bash\n(.*?)```", README.read_text(), flags=re.S)
    for line in block.splitlines()
    if line.startswith("workshop-sim ")
]
WRITES_OUT = {"run", "compare", "reproduce", "sweep", "mapf"}
#: A comparison runs every policy once per seed; the suite checks the command with one seed.
SUITE_SEEDS = "1"


def _for_the_suite(argv: list[str]) -> list[str]:
    """``argv`` as the suite runs it: a ``compare`` with ``--seeds`` uses :data:`SUITE_SEEDS`."""
    if argv[0] == "compare" and "--seeds" in argv:
        at = argv.index("--seeds") + 1
        argv = [*argv[:at], SUITE_SEEDS, *argv[at + 1 :]]
    return argv


def test_every_shipped_scenario_is_listed_with_a_command():
    listed = " ".join(" ".join(argv) for argv in COMMANDS)
    shipped = [p.relative_to(ROOT).as_posix() for p in sorted(ROOT.glob("scenarios/*.yaml"))]
    assert shipped and all(path in listed for path in shipped)


@pytest.mark.parametrize("argv", COMMANDS, ids=[" ".join(a) for a in COMMANDS])
def test_readme_command_runs(argv, tmp_path, monkeypatch, capsys):
    # Paths in the README are relative to the repository; the results go to a scratch folder.
    argv = [str(ROOT / a) if a.startswith("scenarios/") else a for a in _for_the_suite(argv)]
    if argv[0] in WRITES_OUT and "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 0
    assert capsys.readouterr().out
