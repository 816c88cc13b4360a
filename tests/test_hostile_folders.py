"""Output folders that never touch a user's data: leftovers, locks, kinds, pages, figures, CSVs.

Each reported case is reproduced as the shell lines of the report did it (with
``cli.main`` in-process, or a subprocess where a process must die), then
generalised with hypothesis where it can be.  The helpers of
tests/test_hostile.py are reused: exit code, a one-line message, and no file
outside the intended output changed (the sandbox is hashed before and after).
"""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.test_hostile import (
    HYPOTHESIS,
    MARKER,
    ROOT,
    SCENARIO,
    assert_clean,
    box,
    cli,
    refused,
    tree,
)
from workshop_sim.io.folder_lock import PROOF
from workshop_sim.io.results import KINDS, read_marker, reserve_output, write_marker

__all__ = ["box"]  # the fixture, imported for the tests below

SWEEP = "scenario: s.yaml\nfactors:\n  simulation.until: [50, 60]\n"


def run_into(out: str | Path, *extra: str) -> tuple[int, str, str]:
    return cli("run", "s.yaml", "--out", out, "--no-plots", *extra)


def entries(box: Path) -> list[str]:
    return sorted(p.name for p in box.iterdir())


def dies_while(box: Path, script: str) -> None:
    """Run ``script`` (which ends with ``main([...])``) in a process that kills itself midway."""
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)],
        cwd=box,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr


KILLED_WHILE_WRITING = """
    import os, signal
    import workshop_sim.run.folder as r
    real = r.write_moves
    def die(*a, **k):
        real(*a, **k)
        os.kill(os.getpid(), signal.SIGKILL)
    r.write_moves = die
    from workshop_sim.cli import main
    main(["run", "s.yaml", "--out", "r", "--no-plots"])
"""

KILLED_WHILE_SWAPPING = """
    import os, signal
    real = os.replace
    def replace(src, dst, *a, **k):
        real(src, dst, *a, **k)
        if ".old-" in os.fspath(dst):  # the earlier results are aside, the new not yet in
            os.kill(os.getpid(), signal.SIGKILL)
    os.replace = replace
    from workshop_sim.cli import main
    main(["run", "s.yaml", "--out", "r", "--no-plots", "--seed", "5"])
"""


# -- 1. a user folder named like a leftover is never deleted or moved ----------------


def test_a_user_tmp_folder_beside_out_survives_a_run(box):
    # mkdir res.tmp-2024; echo x > res.tmp-2024/summary.csv; workshop-sim run tiny.yaml --out res
    (box / "res.tmp-2024").mkdir()
    (box / "res.tmp-2024" / "summary.csv").write_text("x\n")
    (box / "res.tmp-2").mkdir()
    (box / "res.tmp-2" / "photos.png").mkdir()  # a subfolder named like a figure
    before = tree(box)
    assert run_into("res")[0] == 0
    assert {k: v for k, v in tree(box).items() if not k.startswith("res/") and k != "res"} == before


def test_a_user_tmp_folder_beside_compare_out_survives(box):
    (box / "cmpx.tmp-mine").mkdir()
    (box / "cmpx.tmp-mine" / "budget.csv").write_text("1,2\n")
    before = tree(box)
    code, _o, err = cli("compare", "s.yaml", "--seeds", "1", "--out", "cmpx")
    assert code == 0, err
    assert {k: v for k, v in tree(box).items() if not k.startswith("cmpx/")} == {
        **before,
        "cmpx": "dir",
    }


def test_a_user_old_folder_is_neither_deleted_nor_moved(box):
    # res.old-v1/res/data.csv present: run --out res, first with res absent, then present
    (box / "res.old-v1" / "res").mkdir(parents=True)
    (box / "res.old-v1" / "res" / "data.csv").write_text("precious\n")
    before = tree(box)
    for _ in range(2):
        assert run_into("res")[0] == 0
        assert (box / "res" / "moves.csv").is_file()
        assert not (box / "res" / "data.csv").exists()
        assert {k: v for k, v in tree(box).items() if not k.startswith("res/")} == {
            **before,
            "res": "dir",
        }


def test_a_user_old_folder_beside_a_sweep_is_not_moved_into_it(box):
    (box / "w.yaml").write_text(SWEEP)
    (box / "swx.old-keep" / "swx").mkdir(parents=True)
    (box / "swx.old-keep" / "swx" / "data.csv").write_text("precious\n")
    before = tree(box)
    code, _o, err = cli("sweep", "w.yaml", "--out", "swx", "--jobs", "1")
    assert code == 0, err
    assert sorted(os.listdir(box / "swx")) == sorted(
        [MARKER, "results.csv", "run.json", "summary.csv", "sweep.png"]
    )
    assert {k: v for k, v in tree(box).items() if not k.startswith("swx/")} == {
        **before,
        "swx": "dir",
    }


def test_a_forged_leftover_with_a_marker_and_our_name_shape_survives(box):
    assert run_into("r")[0] == 0
    fake = box / "r.tmp-deadbeef"  # exactly the shape of ours, and even holding a marker
    fake.mkdir()
    write_marker(fake, [], "writing", "run")
    (fake / PROOF).write_text('{"workshop_sim": "scratch", "name": "r.tmp-deadbeef"}\n')
    before = tree(box, skip=box / "r")
    assert run_into("r")[0] == 0
    assert tree(box, skip=box / "r") == before


# -- what a dead writer leaves is cleaned, because it carries the proof ---------------


def test_a_writer_killed_while_writing_is_cleaned_up_by_the_next(box):
    (box / "r.tmp-2024").mkdir()
    (box / "r.tmp-2024" / "notes.md").write_text("mine\n")
    dies_while(box, KILLED_WHILE_WRITING)
    left = [e for e in entries(box) if e.startswith(("r.tmp-", ".r.lock"))]
    assert ".r.lock" in left and len(left) == 3, left  # the lock, ours, the user's
    assert run_into("r")[0] == 0
    assert entries(box) == ["m.map", "r", "r.tmp-2024", "s.yaml"]
    assert (box / "r.tmp-2024" / "notes.md").read_text() == "mine\n"


def test_a_writer_killed_while_swapping_gets_its_earlier_results_back(box):
    assert run_into("r", "--seed", "3")[0] == 0
    earlier = tree(box / "r")
    dies_while(box, KILLED_WHILE_SWAPPING)
    assert not (box / "r").exists()  # the earlier results are aside
    with reserve_output(box / "r"):  # whoever takes the lock next puts them back first
        assert tree(box / "r") == earlier
    assert entries(box) == ["m.map", "r", "s.yaml"]
    dies_while(box, KILLED_WHILE_SWAPPING)
    assert run_into("r", "--seed", "4")[0] == 0
    assert json.loads((box / "r" / "metrics.json").read_text())["seed"] == 4
    assert entries(box) == ["m.map", "r", "s.yaml"]


# -- locks -------------------------------------------------------------------------


def test_a_user_file_named_like_the_lock_is_refused_and_kept(box):
    (box / ".res.lock").write_text("my shopping list\n")
    err = refused(box, "run", "s.yaml", "--out", "res")
    assert ".res.lock" in err and "not a lock of workshop-sim" in err


def test_a_symlink_named_like_the_lock_is_never_followed(box):
    # ln -s victim.txt .res.lock
    (box / "victim.txt").write_text("victim\n")
    (box / ".res.lock").symlink_to("victim.txt")
    err = refused(box, "run", "s.yaml", "--out", "res")
    assert "symbolic link" in err
    assert (box / "victim.txt").read_text() == "victim\n"


def test_a_dangling_symlink_or_a_folder_as_the_lock_is_refused(box):
    (box / ".a.lock").symlink_to("nowhere.txt")
    (box / ".b.lock").mkdir()
    assert "symbolic link" in refused(box, "run", "s.yaml", "--out", "a")
    refused(box, "run", "s.yaml", "--out", "b")
    assert not (box / "nowhere.txt").exists()


def test_a_lock_from_an_older_version_is_refused_not_taken(box):
    (box / ".r.lock").write_text("12345\n")  # no proof that it is ours
    assert "not a lock of workshop-sim" in refused(box, "run", "s.yaml", "--out", "r")


# -- every kind of results folder is refused as the --out of another kind -------------


def test_run_out_at_a_finished_sweep_folder_is_refused_before_simulating(box, monkeypatch):
    (box / "w.yaml").write_text(SWEEP)
    assert cli("sweep", "w.yaml", "--out", "swx", "--jobs", "1")[0] == 0
    import workshop_sim.run.simulation as simulation

    def never(*a, **k):
        raise AssertionError("simulated")

    monkeypatch.setattr(simulation, "simulate", never)
    err = refused(box, "run", "s.yaml", "--out", "swx")
    assert "is a sweep folder" in err


COMMANDS = {
    "run": ["run", "s.yaml", "--no-plots"],
    "compare": ["compare", "s.yaml", "--seeds", "1"],
    "sweep": ["sweep", "w.yaml", "--jobs", "1"],
    "reproduce": ["reproduce", "example"],
    "mapf": ["mapf", "m.map", "x.scen", "--agents", "1", "--policy", "none"],
}


@pytest.mark.parametrize("theirs", KINDS)
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_results_folder_is_refused_by_every_other_kind(box, command, theirs):
    if command == theirs:
        return
    (box / "w.yaml").write_text(SWEEP)
    (box / "x.scen").write_text("version 1\n0\tm.map\t3\t2\t0\t0\t2\t1\t2.0\n")
    out = box / "o"
    out.mkdir()
    (out / "data.csv").write_text("ours\n")
    write_marker(out, ["data.csv"], "complete", theirs)
    err = refused(box, *COMMANDS[command], "--out", "o")
    assert f"is a {theirs} folder" in err


def test_markers_without_a_kind_are_read_by_their_files(box):
    assert run_into("r")[0] == 0
    marker = json.loads((box / "r" / MARKER).read_text())
    marker["workshop_sim"]["kind"] = "results"
    (box / "r" / MARKER).write_text(json.dumps(marker))
    assert run_into("r")[0] == 0  # an earlier run folder: replaced
    marker["workshop_sim"]["kind"] = "results"
    (box / "r" / MARKER).write_text(json.dumps(marker))
    assert "is a run folder" in refused(box, "compare", "s.yaml", "--seeds", "1", "--out", "r")


# -- replay never overwrites a user's page -------------------------------------------


def test_replay_never_overwrites_a_page_that_copies_its_marker(box):
    assert run_into("r")[0] == 0
    page = (
        '<html><head><meta name="generator" content="workshop-sim replay"></head>'
        "<body>my own notes</body></html>\n"
    )
    (box / "mine.html").write_text(page)
    err = refused(box, "replay", "r", "--out", "mine.html")
    assert "mine.html" in err and "not overwritten" in err


def test_replay_keeps_an_edited_page_and_replaces_its_own(box):
    assert run_into("r")[0] == 0
    assert cli("replay", "r", "--out", "p.html")[0] == 0
    assert cli("replay", "r", "--out", "p.html")[0] == 0  # ours, unchanged: replaced
    (box / "p.html").write_text((box / "p.html").read_text().replace("<body", "<body id=me", 1))
    refused(box, "replay", "r", "--out", "p.html")


def test_replay_into_a_missing_folder_names_the_users_path(box):
    assert run_into("r")[0] == 0
    err = refused(box, "replay", "r", "--out", "missing/dir/x.html")
    assert err.startswith("missing/dir/x.html: ") and ".tmp" not in err


# -- plot: the folder's lock, and names of its own ------------------------------------


def test_three_concurrent_plots_into_one_folder_never_crash(box):
    assert run_into("r")[0] == 0
    script = "import sys; from workshop_sim.cli import main; sys.exit(main(['plot', 'r']))"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", script],
            cwd=box,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(3)
    ]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    for code, err in results:
        assert code in (0, 2), err
        if code == 2:
            assert_clean(err)
            assert "another workshop-sim" in err and "--out" not in err  # plot has none
    assert any(code == 0 for code, _ in results)
    assert not [e for e in os.listdir(box / "r") if ".tmp" in e]
    assert entries(box) == ["m.map", "r", "s.yaml"]


def test_plot_in_threads_of_one_process_uses_names_of_its_own(box):
    from workshop_sim.plots import render_results

    assert run_into("r")[0] == 0
    failures = []

    def draw():
        try:
            render_results(box / "r")
        except Exception as exc:
            failures.append(exc)

    threads = [threading.Thread(target=draw) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert failures == []
    assert not [e for e in os.listdir(box / "r") if ".tmp" in e]


# -- files follow the umask ------------------------------------------------------------


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o002, 0o664)])
def test_sweep_files_follow_the_umask(box, umask, mode):
    (box / "w.yaml").write_text(SWEEP)
    old = os.umask(umask)
    try:
        assert cli("sweep", "w.yaml", "--out", "swx", "--jobs", "1")[0] == 0
    finally:
        os.umask(old)
    for name in ("results.csv", "summary.csv", "run.json", "sweep.png", MARKER):
        assert stat.S_IMODE((box / "swx" / name).stat().st_mode) == mode, name


# -- the generalisation: nothing beside --out that this tool did not create ----------

LOOKALIKES = st.tuples(
    st.sampled_from(["r.tmp-", "r.old-", ".r.lock", "r.tmp-deadbeef", "r.old-0123abcd", "r."]),
    st.text("abcdef0123456789_-v", max_size=8),
    st.sampled_from(["file", "empty", "results", "marker", "nested", "link"]),
)


def _plant(box: Path, prefix: str, suffix: str, shape: str) -> None:
    path = box / (prefix if prefix == ".r.lock" else prefix + suffix)
    if os.path.lexists(path):
        return
    if shape == "file" or (prefix == ".r.lock" and shape != "link"):
        path.write_text(f"mine {suffix}\n")
    elif shape == "link":
        path.symlink_to("s.yaml")
    else:
        path.mkdir()
        if shape == "results":
            for name in ("moves.csv", "metrics.json", "photos.png"):
                (path / name).write_text("x\n")
        elif shape == "marker":
            write_marker(path, [], "complete", "run")
        elif shape == "nested":
            (path / "r").mkdir()
            write_marker(path / "r", [], "complete", "run")


@HYPOTHESIS
@given(st.lists(LOOKALIKES, min_size=1, max_size=4), st.sampled_from(["run", "plot", "compare"]))
def test_nothing_beside_out_that_the_tool_did_not_create_is_touched(
    tmp_path_factory, planted, command
):
    box = tmp_path_factory.mktemp("beside")
    (box / "s.yaml").write_text(SCENARIO)
    cwd = Path.cwd()
    os.chdir(box)
    try:
        if command == "plot":
            assert run_into("r")[0] == 0
        for prefix, suffix, shape in planted:
            _plant(box, prefix, suffix, shape)
        before = tree(box, skip=box / "r")
        argv = {
            "run": ["run", "s.yaml", "--out", "r", "--no-plots"],
            "plot": ["plot", "r"],
            "compare": ["compare", "s.yaml", "--seeds", "1", "--out", "r"],
        }[command]
        code, _o, err = cli(*argv)
        assert code in (0, 2), err
        assert_clean(err, None)
        assert tree(box, skip=box / "r") == before
        if code == 0:
            assert read_marker(box / "r") is not None
    finally:
        os.chdir(cwd)


# -- 2. a sweep's name is an identifier ------------------------------------------------


@pytest.mark.parametrize("name", ["../../escape", "/tmp/workshop-sim-absolute", "=cmd|calc", ".x"])
def test_a_sweep_name_that_is_not_an_identifier_is_refused_at_its_line(box, name):
    (box / "w.yaml").write_text(f"name: {json.dumps(name)}\n{SWEEP}")
    before_parent = sorted(os.listdir(box.parent))
    err = refused(box, "sweep", "w.yaml", "--jobs", "1")
    assert err.startswith("w.yaml:1:7: name: must be an identifier"), err
    assert "--out" not in err
    assert sorted(os.listdir(box.parent)) == before_parent
    assert not Path("/tmp/workshop-sim-absolute").exists()


def test_a_sweep_named_after_a_file_that_is_not_an_identifier_is_refused(box):
    (box / "=cmd.yaml").write_text(SWEEP)
    err = refused(box, "sweep", "=cmd.yaml", "--jobs", "1")
    assert err.startswith("=cmd.yaml:1:1: name: the sweep is named after its file"), err
    assert "--out" not in err


@HYPOTHESIS
@given(st.text(st.characters(codec="utf-8", exclude_categories=["Cs"]), min_size=1, max_size=70))
def test_a_sweep_name_is_accepted_exactly_when_it_is_an_identifier(tmp_path_factory, name):
    from workshop_sim.core.errors import UserError
    from workshop_sim.core.limits import is_identifier
    from workshop_sim.sweep.design import load_sweep

    box = tmp_path_factory.mktemp("name")
    (box / "s.yaml").write_text(SCENARIO)
    (box / "w.yaml").write_text(f"name: {json.dumps(name)}\n{SWEEP}")
    try:
        sweep = load_sweep(box / "w.yaml")
    except UserError as exc:
        assert not is_identifier(name), exc
        assert all(m.startswith(f"{box / 'w.yaml'}:") for m in exc.messages), exc
    else:
        assert is_identifier(name) and sweep.name == name


# -- 8. factor levels reach the CSVs as data ---------------------------------------------

FORMULAS = ["=cmd|' /C calc'!A0", "+SUM(1,2)", "@A1", "-2+3", '=HYPERLINK("http://x")']


def _cells(path: Path, column: str) -> list[str]:
    import csv

    with path.open(newline="") as fh:
        return [row[column] for row in csv.DictReader(fh)]


def test_formula_levels_reach_results_and_summary_guarded(box):
    from workshop_sim.io.results import FORMULA_CHARS

    levels = json.dumps(FORMULAS)
    (box / "w.yaml").write_text(f"scenario: s.yaml\nfactors:\n  description: {levels}\n")
    code, _o, err = cli("sweep", "w.yaml", "--out", "swx", "--jobs", "1")
    assert code == 0, err
    for name in ("results.csv", "summary.csv"):
        cells = _cells(box / "swx" / name, "description")
        assert cells == ["'" + f for f in FORMULAS], name
        assert not [c for c in cells if c.startswith(FORMULA_CHARS)]
    before = tree(box)
    code, _o, err = cli("sweep", "w.yaml", "--out", "swx", "--jobs", "1", "--resume")
    assert code == 0, err  # the guarded text is the level's text: resume agrees with it
    assert {k: v for k, v in tree(box).items() if k != "swx/run.json"} == {
        k: v for k, v in before.items() if k != "swx/run.json"
    }


@HYPOTHESIS
@given(st.text(st.characters(codec="utf-8", exclude_categories=["Cs"]), min_size=1, max_size=20))
def test_any_level_string_reaches_the_csv_files_guarded(tmp_path_factory, level):
    from workshop_sim.core.errors import UserError
    from workshop_sim.io.results import FORMULA_CHARS
    from workshop_sim.sweep.design import load_sweep
    from workshop_sim.sweep.results_file import ResultsFile, run_row
    from workshop_sim.sweep.summary import summarise, write_summary

    box = tmp_path_factory.mktemp("level")
    (box / "s.yaml").write_text(SCENARIO)
    quoted = json.dumps(level, ensure_ascii=False)
    (box / "w.yaml").write_text(f"scenario: s.yaml\nfactors:\n  description: [{quoted}]\n")
    try:
        sweep = load_sweep(box / "w.yaml")
    except UserError:
        return  # a character YAML does not allow: refused as input, nothing to write
    ((_key, (level,)),) = sweep.factors  # as YAML read it (it folds some line breaks)
    results = ResultsFile.create(box / "results.csv", sweep)
    for run in sweep.runs:
        results.add(run_row(sweep, run, {"makespan": 1.0}))
    write_summary(box / "summary.csv", summarise(sweep, results.rows, ["makespan"]))
    for name in ("results.csv", "summary.csv"):
        (cell,) = _cells(box / name, "description")
        assert not cell.startswith(FORMULA_CHARS)
        assert cell in (level, "'" + level)
    assert ResultsFile.resume(box / "results.csv", sweep).finished == {0}


# -- 9. a row edited to status=error runs again on --resume -----------------------------


def test_a_row_edited_to_error_runs_again_on_resume(box):
    (box / "w.yaml").write_text(SWEEP)
    assert cli("sweep", "w.yaml", "--out", "swx", "--jobs", "1")[0] == 0
    path = box / "swx" / "results.csv"
    good = path.read_bytes()
    lines = path.read_text().splitlines(keepends=True)
    lines[1] = lines[1].replace(",ok,", ",error,", 1)
    path.write_text("".join(lines))
    code, out, err = cli("sweep", "w.yaml", "--out", "swx", "--jobs", "1", "--resume")
    assert code == 0, err
    assert "2 of 2 runs finished (1 this time, 0 errors)" in out
    assert path.read_bytes() == good


def test_a_row_with_an_unknown_status_is_refused_on_resume(box):
    (box / "w.yaml").write_text(SWEEP)
    assert cli("sweep", "w.yaml", "--out", "swx", "--jobs", "1")[0] == 0
    path = box / "swx" / "results.csv"
    path.write_text(path.read_text().replace(",ok,", ",done,", 1))
    err = refused(box, "sweep", "w.yaml", "--out", "swx", "--jobs", "1", "--resume")
    assert err.startswith(f"{path}:2:1: status: expected ok or error, got 'done'"), err


def test_a_level_that_no_csv_file_can_hold_is_refused_at_its_place(box):
    (box / "w.yaml").write_text('scenario: s.yaml\nfactors:\n  description: ["ok", "\\ud800"]\n')
    err = refused(box, "sweep", "w.yaml", "--out", "swx", "--jobs", "1")
    assert err.startswith("w.yaml:3:23: factors.description.1: is not valid text"), err


@HYPOTHESIS
@given(
    st.one_of(
        st.binary(max_size=200),
        st.sampled_from(
            [
                b'{"workshop_sim": "workshop-sim lock", "dest": "other", "pid": 1, "scratch": {}}',
                b'{"workshop_sim": "workshop-sim lock", "dest": "r", "pid": 1, "scratch": []}',
                b'{"workshop_sim": "lock", "dest": "r", "pid": 1, "scratch": {}}',
                b"12345\n",
            ]
        ),
    )
)
def test_any_file_at_the_lock_path_that_is_not_our_record_is_refused_and_kept(
    tmp_path_factory, content
):
    box = tmp_path_factory.mktemp("lock")
    (box / "s.yaml").write_text(SCENARIO)
    (box / ".r.lock").write_bytes(content)
    cwd = Path.cwd()
    os.chdir(box)
    try:
        before = tree(box)
        code, _o, err = run_into("r")
        assert code == 2, err
        assert_clean(err)
        assert "not a lock of workshop-sim" in err
        assert tree(box) == before
    finally:
        os.chdir(cwd)


def test_a_dead_writers_lock_is_taken_over_and_removed(box):
    dies_while(box, KILLED_WHILE_WRITING)
    record = json.loads((box / ".r.lock").read_text())
    assert record["dest"] == "r" and len(record["scratch"]) == 1
    assert run_into("r")[0] == 0
    assert entries(box) == ["m.map", "r", "s.yaml"]


def test_a_level_with_a_carriage_return_stays_one_cell(box):
    (box / "w.yaml").write_text('scenario: s.yaml\nfactors:\n  description: ["a\\rb", "\\r"]\n')
    code, _o, err = cli("sweep", "w.yaml", "--out", "swx", "--jobs", "1")
    assert code == 0, err
    for name in ("results.csv", "summary.csv"):
        assert _cells(box / "swx" / name, "description") == ["a\rb", "'\r"], name
    code, _o, err = cli("sweep", "w.yaml", "--out", "swx", "--jobs", "1", "--resume")
    assert code == 0, err
