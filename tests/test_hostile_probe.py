"""Hostile input found by a probe written from the user docs.

Values YAML resolves but cannot build, keys nested past the limit, a wait's
``waited=`` figure edited in ``events.csv``, and a sweep stopped while it
writes its reports.

The rules of tests/test_hostile.py, whose helpers are reused: bad input is
exit 2 with one line, with no traceback and no ``internal error``, and
nothing changes.  Each found case is reproduced exactly, then generalised
with hypothesis.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

from tests.test_hostile import HYPOTHESIS, SCENARIO, box, refused
from tests.test_hostile_check import cli, read_rows, rejected, templates, unpack, write_rows
from workshop_sim.io.results import read_marker
from workshop_sim.sweep import engine

__all__ = ["box", "templates"]  # the fixtures, imported for the tests below


def scenario_with_seed(box: Path, seed: str) -> None:
    (box / "s.yaml").write_text(SCENARIO + f"seed: {seed}\n")


def test_an_integer_longer_than_python_reads_is_one_input_error(box):
    scenario_with_seed(box, "9" * 5000)
    err = refused(box, "validate", "s.yaml")
    assert err.startswith("s.yaml:") and "cannot read this value" in err
    assert "4300 digits" in err and "set_int_max_str_digits" not in err


def test_a_date_that_does_not_exist_is_one_input_error(box):
    scenario_with_seed(box, "2001-13-45")
    assert "month must be in 1..12" in refused(box, "validate", "s.yaml")


def test_a_long_integer_in_a_set_option_is_placed_at_the_option(box):
    err = refused(box, "validate", "s.yaml", "--set", "seed=" + "9" * 5000)
    assert err.startswith("--set:1:6: seed: cannot read this value")


def test_a_set_key_of_500_levels_is_one_input_error(box):
    err = refused(box, "validate", "s.yaml", "--set", ".".join(["a"] * 500) + "=1")
    assert err.startswith("--set:1:1: ") and "a key of 500 levels" in err


def test_a_sweep_factor_key_of_500_levels_is_one_input_error(box):
    key = ".".join(["a"] * 500)
    (box / "w.yaml").write_text(
        f"scenario: s.yaml\nreplications: 1\nseed: 1\nfactors:\n  {key}: [1, 2]\n"
    )
    err = refused(box, "sweep", "w.yaml", "--out", "sw", "--jobs", "1")
    assert err.startswith("w.yaml:5:3: ") and "a key of 500 levels" in err


@HYPOTHESIS
@given(levels=st.integers(33, 2000))
def test_any_set_key_deeper_than_the_limit_is_refused(box, levels):
    err = refused(box, "validate", "s.yaml", "--set", ".".join(["simulation"] * levels) + "=1")
    assert f"a key of {levels} levels" in err


@HYPOTHESIS
@given(
    value=st.one_of(
        st.integers(4301, 20_000).map(lambda n: "1" * n),
        st.tuples(st.integers(1000, 9999), st.integers(0, 99), st.integers(0, 99))
        .filter(lambda d: not (1 <= d[1] <= 12 and 1 <= d[2] <= 31))
        .map(lambda d: f"{d[0]}-{d[1]:02d}-{d[2]:02d}"),
    )
)
def test_any_unbuildable_scalar_is_one_input_error(box, value):
    scenario_with_seed(box, value)
    assert "s.yaml:" in refused(box, "validate", "s.yaml")


def first_wait_end(folder: Path) -> tuple[list[list[str]], int, float]:
    """The rows of ``events.csv``, the index of its first ``wait_end`` and that wait's span."""
    rows = read_rows(folder / "events.csv")
    opened = {}
    for i, (t, agv, _task, event, _detail) in enumerate(rows[1:], start=1):
        if event == "wait_start":
            opened[agv] = float(t)
        elif event == "wait_end":
            return rows, i, float(t) - opened[agv]
    raise AssertionError("no wait in the template")


def set_waited(rows: list[list[str]], i: int, text: str) -> None:
    rows[i][4] = re.sub(r"waited=[^ ]*", f"waited={text}", rows[i][4])


def test_an_edited_waited_figure_is_a_violation(templates, tmp_path):
    folder = unpack(templates["crossing"], tmp_path / "r")
    rows, i, _span = first_wait_end(folder)
    set_waited(rows, i, "9.000000")
    write_rows(folder / "events.csv", rows)
    rejected(folder, f"events.csv:{i + 1}: ", "says waited=9, but its wait_start was")


@HYPOTHESIS
@given(delta=st.one_of(st.floats(-1e6, -1e-5), st.floats(1e-5, 1e6), st.sampled_from([0.0])))
def test_a_waited_figure_passes_only_when_it_is_the_wait(templates, tmp_path, delta):
    folder = unpack(templates["crossing"], tmp_path / "r")
    rows, i, span = first_wait_end(folder)
    if delta:
        set_waited(rows, i, f"{span + delta:.6f}")
        write_rows(folder / "events.csv", rows)
    code, out, err = cli("check", folder)
    assert (code, err) == ((1 if delta else 0), ""), out


def test_a_signal_while_a_sweep_writes_its_reports_leaves_it_resumable(box, monkeypatch):
    (box / "w.yaml").write_text(
        "scenario: s.yaml\nreplications: 1\nseed: 1\nfactors:\n  simulation.until: [50, 60]\n"
    )
    write_summary = engine.write_summary

    def interrupted(path, summary):
        write_summary(path, summary)
        raise KeyboardInterrupt  # the signal, just after summary.csv is in place

    monkeypatch.setattr(engine, "write_summary", interrupted)
    argv = ("sweep", "w.yaml", "--out", "sw", "--jobs", "1", "--no-progress")
    assert cli(*argv)[0] == 130
    monkeypatch.setattr(engine, "write_summary", write_summary)
    code, out, err = cli(*argv, "--resume")
    assert code == 0, out + err
    assert read_marker(box / "sw")["state"] == "complete"


def test_a_ctrl_c_while_the_command_line_is_imported_is_one_line_and_exit_130():
    # The window before main() installs its handlers: the import of workshop_sim.cli itself.
    code = (
        "import builtins\n"
        "real = builtins.__import__\n"
        "def fake(name, *args, **kwargs):\n"
        "    if name == 'workshop_sim.cli':\n"
        "        raise KeyboardInterrupt\n"
        "    return real(name, *args, **kwargs)\n"
        "builtins.__import__ = fake\n"
        "from workshop_sim.__main__ import main\n"
        "main()\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stderr) == (130, "interrupted\n")


def test_the_workshop_sim_script_starts_where_ctrl_c_is_caught_early():
    import tomllib

    project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert project["project"]["scripts"]["workshop-sim"] == "workshop_sim.__main__:main"
