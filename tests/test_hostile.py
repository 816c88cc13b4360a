"""Hostile input: the CLI never loses a file, never shows a traceback, never hangs (issue 12).

Every case asserts its exit code, that the message is one line (per problem),
and that nothing outside the intended output changed: the sandbox folder the
command runs in is hashed before and after.  Most cases call ``cli.main``
in-process; signals, locks between processes and ``--debug`` use subprocesses.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import io
import json
import os
import signal
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workshop_sim.cli import main
from workshop_sim.core import limits
from workshop_sim.io.results import MARKER, OutputRefusedError, reserve_output, spreadsheet_safe

ROOT = Path(__file__).resolve().parents[1]

SCENARIO = """\
name: tiny
map: {grid: "....."}
agvs: [{id: A, start: [0, 0]}]
tasks: [{id: J1, dropoff: [0, 4]}]
"""

MAP = "type octile\nheight 2\nwidth 3\nmap\n...\n...\n"

HYPOTHESIS = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


# -- helpers -------------------------------------------------------------------


#: Files larger than this are told apart by size and modification time instead of a hash.
HASHED_UP_TO = 1 << 24


def tree(root: Path, skip: Path | None = None) -> dict[str, str]:
    """Every entry below ``root`` -> a hash of its content (or its kind), ``skip`` left out."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        if skip is not None and (here == skip or skip in here.parents):
            dirnames[:] = []
            continue
        for name in dirnames + filenames:
            path = here / name
            if skip is not None and path == skip:
                continue
            rel = str(path.relative_to(root))
            st = path.lstat()
            mode = st.st_mode
            if stat.S_ISLNK(mode):
                out[rel] = "link:" + os.readlink(path)
            elif stat.S_ISREG(mode) and st.st_size > HASHED_UP_TO:
                # Not read: the limit tests' sparse files of gigabytes would be read whole.
                out[rel] = f"size:{st.st_size} mtime:{st.st_mtime_ns}"
            elif stat.S_ISREG(mode):
                out[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
            elif stat.S_ISDIR(mode):
                out[rel] = "dir"
            else:
                out[rel] = "special"
    return out


def cli(*argv: str) -> tuple[int, str, str]:
    """``main(argv)`` in-process: exit code, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def assert_clean(err: str, lines: int | None = 1) -> None:
    """No traceback, no internal error, and ``lines`` lines (``None``: any number, each one)."""
    assert "Traceback" not in err and "internal error" not in err, err
    got = err.strip().splitlines()
    if lines is not None:
        assert len(got) == lines, err
    assert all(line.strip() for line in got), err


@pytest.fixture
def box(tmp_path, monkeypatch):
    """A sandbox folder, made the current folder, holding ``s.yaml`` and ``m.map``."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.yaml").write_text(SCENARIO)
    (tmp_path / "m.map").write_text(MAP)
    return tmp_path


def refused(box: Path, *argv: str, lines: int | None = 1, code: int = 2) -> str:
    """Run a command that must fail with ``code``, change nothing, and say why in one line."""
    before = tree(box)
    got, _out, err = cli(*argv)
    assert got == code, err
    assert_clean(err, lines)
    assert tree(box) == before
    return err


def run_ok(box: Path, out: Path, *extra: str) -> None:
    before = tree(box, skip=out)
    code, _o, err = cli("run", box / "s.yaml", "--out", out, "--no-plots", *extra)
    assert code == 0, err
    assert (out / MARKER).is_file()
    after = tree(box, skip=out)
    assert {k: v for k, v in after.items() if k in before} == before
    assert not [k for k in after if k not in before and not out.is_relative_to(box / k)]


# -- 1. outputs that never destroy ------------------------------------------------


def test_out_the_scenario_folder_is_refused(box):
    d = box / "d"
    d.mkdir()
    (d / "x.yaml").write_text(SCENARIO)
    (d / "notes.txt").write_text("mine")
    err = refused(box, "run", d / "x.yaml", "--out", d)
    assert "choose another --out" in err


def test_out_the_scenario_folder_is_refused_even_when_marked(box):
    run_ok(box, box / "r")
    (box / "r" / "x.yaml").write_text(SCENARIO)
    assert "x.yaml" in refused(box, "run", box / "r" / "x.yaml", "--out", box / "r")


def test_out_a_file_is_refused(box):
    (box / "somefile").write_text("precious")
    assert "is a file" in refused(box, "run", "s.yaml", "--out", "somefile")


def test_compare_out_an_existing_folder_is_refused(box):
    (box / "existing").mkdir()
    (box / "existing" / "data.csv").write_text("1,2\n")
    err = refused(box, "compare", "s.yaml", "--seeds", "1", "--out", "existing")
    assert "did not write" in err


def test_reproduce_out_a_foreign_folder_is_refused(box):
    (box / "t").mkdir()
    (box / "t" / "keep.txt").write_text("x")
    refused(box, "reproduce", "example", "--out", "t")


@pytest.mark.parametrize("out", [".", "sub/..", "./", "/", ".."])
def test_out_the_current_folder_or_above_is_refused(box, out):
    (box / "sub").mkdir()
    refused(box, "run", "s.yaml", "--out", out)


@pytest.mark.parametrize("out", ["", " ", "a\x00b"])
def test_out_an_empty_or_nul_path_is_a_usage_error(box, out):
    refused(box, "run", "s.yaml", "--out", out)


def test_out_under_proc_fails_before_simulating(box):
    err = refused(box, "run", "s.yaml", "--out", "/proc/x/y")
    assert "cannot write results" in err or "choose another" in err


def test_out_below_a_file_is_refused(box):
    (box / "f").write_text("x")
    assert "is a file" in refused(box, "run", "s.yaml", "--out", "f/out")


def test_out_a_symlink_is_refused(box):
    (box / "real").mkdir()
    (box / "link").symlink_to(box / "real")
    assert "symbolic link" in refused(box, "run", "s.yaml", "--out", "link")


def test_an_earlier_results_folder_is_replaced(box):
    run_ok(box, box / "r")
    first = (box / "r" / "metrics.json").read_text()
    run_ok(box, box / "r", "--seed", "3")
    assert json.loads((box / "r" / "metrics.json").read_text())["seed"] == 3
    assert first != (box / "r" / "metrics.json").read_text()
    assert sorted(p.name for p in box.iterdir()) == ["m.map", "r", "s.yaml"]


def test_an_empty_folder_may_be_used(box):
    (box / "empty").mkdir()
    run_ok(box, box / "empty")


def test_a_results_folder_with_a_foreign_file_is_refused(box):
    run_ok(box, box / "r")
    (box / "r" / "my-notes.md").write_text("keep me")
    assert "my-notes.md" in refused(box, "run", "s.yaml", "--out", "r")


def test_a_forged_marker_does_not_make_a_folder_ours(box):
    (box / "r").mkdir()
    (box / "r" / MARKER).write_text("not json")
    (box / "r" / "data.csv").write_text("1")
    refused(box, "run", "s.yaml", "--out", "r")


def test_default_output_stays_in_results(box):
    code, out, err = cli("run", "s.yaml", "--no-plots")
    assert code == 0, err
    assert (box / "results" / "tiny" / MARKER).is_file()
    assert "results/tiny" in out


def test_plot_records_its_figures_so_the_folder_stays_replaceable(box):
    run_ok(box, box / "r")
    code, _o, err = cli("plot", "r")
    assert code == 0, err
    marker = json.loads((box / "r" / MARKER).read_text())
    assert "gantt.png" in marker["files"]
    run_ok(box, box / "r")


def test_a_second_writer_is_refused_while_the_first_holds_the_lock(box):
    with reserve_output(box / "r"):
        fd = os.open(box / ".r.lock", os.O_RDWR)
        try:  # the lock is really taken, for another process too
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
    assert not (box / ".r.lock").exists()


def test_a_concurrent_run_into_the_same_out_fails_cleanly(box):
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from workshop_sim.io.results import reserve_output\n"
            "with reserve_output(sys.argv[1]):\n"
            "    print('held', flush=True); time.sleep(60)\n",
            str(box / "r"),
        ],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        err = refused(box, "run", "s.yaml", "--out", "r")
        assert f"pid {holder.pid}" in err and "another workshop-sim" in err
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o755), (0o077, 0o700), (0o002, 0o775)])
def test_folders_follow_the_umask(box, umask, mode):
    old = os.umask(umask)
    try:
        run_ok(box, box / "deep" / "r")
    finally:
        os.umask(old)
    assert stat.S_IMODE((box / "deep" / "r").stat().st_mode) == mode
    assert stat.S_IMODE((box / "deep").stat().st_mode) == mode


def test_a_full_disk_is_one_line_and_keeps_the_earlier_results(box, monkeypatch):
    run_ok(box, box / "r")
    before = tree(box)
    import workshop_sim.run.folder as run_module

    def full(path, records):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(run_module, "write_moves", full)
    code, _o, err = cli("run", "s.yaml", "--out", "r", "--no-plots")
    assert code == 2 and "the disk is full" in err
    assert_clean(err)
    assert tree(box) == before


def test_a_failed_run_removes_the_parents_it_created(box, monkeypatch):
    import workshop_sim.run.folder as run_module

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "write_moves", boom)
    before = tree(box)
    code, _o, err = cli("run", "s.yaml", "--out", "a/b/c", "--no-plots")
    assert code == 130 and err.strip() == "interrupted"
    assert tree(box) == before


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _slow_run_script(flag: Path, out: Path, scenario: Path) -> str:
    return textwrap.dedent(
        f"""
        import sys, time
        import workshop_sim.run.folder as r
        def slow(*a, **k):
            open({str(flag)!r}, "w").close()
            time.sleep(60)
        r.render_results = slow
        from workshop_sim.cli import main
        sys.exit(main(["run", {str(scenario)!r}, "--out", {str(out)!r}]))
        """
    )


@pytest.mark.parametrize(
    ("sig", "code", "word"),
    [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")],
)
def test_a_signal_while_plotting_leaves_no_debris(box, sig, code, word):
    run_ok(box, box / "r")
    before = tree(box)
    flag = box.parent / f"{box.name}-flag"
    proc = subprocess.Popen(
        [sys.executable, "-c", _slow_run_script(flag, box / "r", box / "s.yaml")],
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        # A shell starts background jobs with SIGINT ignored, and Python keeps an ignored
        # SIGINT ignored; the child must see the signal as a user at a terminal would.
        preexec_fn=_default_sigint,
    )
    deadline = time.monotonic() + 60
    while not flag.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(sig)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert err.strip() == word
    assert tree(box) == before


def test_spreadsheet_formulas_in_free_text_stay_data():
    for text in ("=1+1", "+1", "-cmd", "@SUM(A1)", "\tx", "\rx"):
        assert spreadsheet_safe(text) == "'" + text
    assert spreadsheet_safe("plain") == "plain"


def test_compare_errors_in_runs_csv_cannot_be_formulas(box, monkeypatch):
    import workshop_sim.experiments.compare as cmp

    def evil(*a, **k):
        raise RuntimeError("x")

    monkeypatch.setattr(cmp, "simulate", evil, raising=False)
    row = {"policy": "none", "seed": 1, "error": "=HYPERLINK(1)"}
    path = box / "t.csv"
    cmp._write_csv(path, [row], ["policy", "seed", "error"])
    assert path.read_text().splitlines()[1] == "none,1,'=HYPERLINK(1)"


# -- 2. names and ids are identifiers ---------------------------------------------

BAD_NAMES = [".", "..", "/some/dir", "a/b", "a\\nb", "-x", "=cmd|' /C calc'!A0", "", "x" * 65, "é"]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_bad_scenario_names_are_refused_at_their_line(box, name):
    (box / "n.yaml").write_text(SCENARIO.replace("name: tiny", f"name: {json.dumps(name)}"))
    err = refused(box, "validate", "n.yaml")
    assert err.startswith("n.yaml:1:7: name: must be an identifier"), err
    refused(box, "run", "n.yaml", "--no-plots")


@pytest.mark.parametrize(
    ("old", "new", "where"),
    [
        ("id: A,", 'id: "=cmd|x",', "agvs.0.id"),
        ("id: J1,", 'id: "@SUM(1)",', "tasks.0.id"),
        ("id: J1,", 'id: "a\\nb",', "tasks.0.id"),
        ("id: A,", 'id: "-1",', "agvs.0.id"),
        ("id: A,", 'id: "A B",', "agvs.0.id"),
    ],
)
def test_bad_ids_are_refused_at_their_line(box, old, new, where):
    (box / "i.yaml").write_text(SCENARIO.replace(old, new))
    assert f": {where}: must be an identifier" in refused(box, "validate", "i.yaml")


@HYPOTHESIS
@given(st.text(min_size=1, max_size=70))
def test_ids_are_accepted_exactly_when_they_match_the_pattern(tmp_path_factory, name):
    box = tmp_path_factory.mktemp("ids")
    (box / "i.yaml").write_text(SCENARIO.replace("id: A,", f"id: {json.dumps(name)},"))
    before = tree(box)
    code, _o, err = cli("validate", box / "i.yaml")
    assert tree(box) == before
    assert code == (0 if limits.is_identifier(name) else 2), err
    if code:
        assert_clean(err, None)


# -- 3. documented limits -----------------------------------------------------------


def bomb(levels: int = 9) -> str:
    text = 'a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    for i in range(1, levels + 1):
        text += f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]\n"
    return text


def test_a_yaml_bomb_is_refused(box):
    (box / "bomb.yaml").write_text(bomb())
    err = refused(box, "validate", "bomb.yaml")
    assert "once aliases are expanded" in err


def test_a_recursive_alias_is_refused(box):
    (box / "r.yaml").write_text("name: &n [*n]\n")
    assert "refers to itself" in refused(box, "validate", "r.yaml")


@pytest.mark.parametrize(
    "text",
    [
        "a: " + "[" * 200 + "]" * 200,
        "a:\n" + "".join("  " * i + f"k{i}:\n" for i in range(1, 60)) + "  " * 60 + "v: 1\n",
        "a: &a [[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]]\nb: &b [[[[[[[[[[[[[[[*a]]]]]]]]]]]]]]]\n",
    ],
)
def test_deep_nesting_is_refused(box, text):
    (box / "d.yaml").write_text(text)
    assert "nested deeper" in refused(box, "validate", "d.yaml")


def test_an_oversized_file_is_refused_unread(box):
    with open(box / "big.yaml", "wb") as fh:
        fh.truncate(limits.MAX_FILE_BYTES + 1)  # sparse: nothing to read if it is unopened
    assert "documented limit" in refused(box, "validate", "big.yaml")


@pytest.mark.parametrize("path", ["/dev/zero", "/dev/null", "/dev/urandom"])
def test_devices_are_refused_unopened(box, path):
    assert "not a regular file" in refused(box, "validate", path)


def test_a_fifo_is_refused_without_blocking(box):
    os.mkfifo(box / "p.yaml")
    assert "not a regular file" in refused(box, "run", "p.yaml")


def test_a_folder_as_scenario_is_refused(box):
    (box / "dir.yaml").mkdir()
    assert "is a folder" in refused(box, "validate", "dir.yaml")


def test_a_binary_file_is_refused(box):
    (box / "b.yaml").write_bytes(b"\xff\xfe\x00garbage")
    refused(box, "validate", "b.yaml")


LIMIT_CASES = [
    (
        "agvs: [{id: A, start: [0, 0]}]",
        "fleet: {count: 1000000000000, homes: [[0, 0]]}",
        "fleet.count",
    ),
    (
        "tasks: [{id: J1, dropoff: [0, 4]}]",
        "generated_tasks: {rate: 1, count: 100000000, to: [[0, 4]]}",
        "generated_tasks.count",
    ),
    (
        "tasks: [{id: J1, dropoff: [0, 4]}]",
        "generated_tasks: {rate: 1000, horizon: 1000000, to: [[0, 4]]}",
        "generated_tasks.horizon",
    ),
    (
        "name: tiny",
        "name: tiny\nplanner: {algorithm: aco, ants: 1000000000, iterations: 1000000000}",
        "planner.ants",
    ),
    ('map: {grid: "....."}', "map: {random: {rows: 5000, cols: 5000}}", "map.random"),
    ("name: tiny", "name: tiny\nsimulation: {until: 1e300}", "simulation.until"),
    ("name: tiny", "name: tiny\nsimulation: {until: .inf}", "simulation.until"),
    ("name: tiny", "name: tiny\nsimulation: {until: .nan}", "simulation.until"),
    ("name: tiny", "name: tiny\nsimulation: {until: 0}", "simulation.until"),
    ("name: tiny", "name: tiny\nsimulation: {until: -5}", "simulation.until"),
    ("name: tiny", "name: tiny\nseed: -1", "seed"),
    ("name: tiny", "name: tiny\ncoordination: {window: 0}", "coordination.window"),
    ("start: [0, 0]}", "start: [0, 0], speed: .nan}", "agvs.0.speed"),
    ("start: [0, 0]}", "start: [0, 0], speed: -1}", "agvs.0.speed"),
    ("dropoff: [0, 4]}", "dropoff: [0, 4], release: .inf}", "tasks.0.release"),
    ("dropoff: [0, 4]}", "dropoff: [0, 4], priority: .nan}", "tasks.0.priority"),
]


@pytest.mark.parametrize(("old", "new", "key"), LIMIT_CASES, ids=[c[2] for c in LIMIT_CASES])
def test_limits_and_bad_numbers_are_refused_at_their_key(box, old, new, key):
    assert old in SCENARIO
    (box / "l.yaml").write_text(SCENARIO.replace(old, new))
    err = refused(box, "validate", "l.yaml", lines=None)
    assert f": {key}: " in err, err
    refused(box, "run", "l.yaml", "--no-plots", lines=None)


def test_too_many_tasks_together_are_refused(box, monkeypatch):
    # The limit lowered, so that the case stays small: listed and generated count together.
    monkeypatch.setattr(limits, "MAX_TASKS", 3)
    text = SCENARIO + "generated_tasks: {rate: 1, count: 3, to: [[0, 4]]}\n"
    (box / "t.yaml").write_text(text)
    assert "4 tasks; at most 3" in refused(box, "validate", "t.yaml")


def test_too_many_values_are_refused(box, monkeypatch):
    monkeypatch.setattr(limits, "MAX_NODES", 100)
    items = ", ".join(["1"] * 50)
    (box / "v.yaml").write_text(f"a: [{items}]\nb: [{items}]\n")
    assert "more than" in refused(box, "validate", "v.yaml")


def test_a_map_file_too_large_is_refused(box):
    (box / "huge.map").write_text("type octile\nheight 2000\nwidth 2000\nmap\n")
    err = refused(box, "plan", "--map", "huge.map", "--start", "0,0", "--goal", "0,1")
    assert "documented limit" in err


# -- 4. arguments checked before any work -------------------------------------------

ARGUMENTS = [
    ("run", "s.yaml", "--seed", "-1"),
    ("run", "s.yaml", "--seed", "abc"),
    ("run", "s.yaml", "--seed", str(2**64)),
    ("run", "s.yaml", "--seed", "1.5"),
    ("run", "s.yaml", "--set", "noequals"),
    ("run", "s.yaml", "--set", "=5"),
    ("run", "s.yaml", "--set", "x=" + "y" * limits.MAX_SET_CHARS),
    ("run", "s.yaml", "--window", "nan,5"),
    ("run", "s.yaml", "--window", "5,1"),
    ("run", "s.yaml", "--window", "0,inf"),
    ("compare", "s.yaml", "--seeds", "0"),
    ("compare", "s.yaml", "--seeds", "-3"),
    ("compare", "s.yaml", "--policies", ","),
    ("reproduce", "table1", "--maps", "0"),
    ("reproduce", "table1", "--iterations", str(10**9)),
    ("reproduce", "table1", "--seed", "-1"),
    ("reproduce", "table1", "--jobs", "0"),
    ("plot", "r", "--max-rows", "-1"),
    ("plot", "r", "--window", "-1,2"),
    ("nosuchcommand",),
    ("run",),
]
PLAN = ("plan", "--map", "m.map", "--start", "0,0", "--goal", "1,2")
PLAN_BAD = [
    ("--cell-size", "0"),
    ("--cell-size", "-1"),
    ("--cell-size", "nan"),
    ("--cell-size", "inf"),
    ("--beta", "nan"),
    ("--beta", "-1"),
    ("--alpha", "inf"),
    ("--ants", "0"),
    ("--ants", str(limits.MAX_ANTS + 1)),
    ("--iterations", "0"),
    ("--iterations", "1e9"),
    ("--rho", "1.5"),
    ("--rho", "nan"),
    ("--rho-max", "-0.1"),
    ("--rho-min", "2"),
    ("--q", "0"),
    ("--tau0", "-1"),
    ("--rho-schedule", "sideways"),
    ("--step-guard", "paper+closer"),
    ("--step-guard", ""),
    ("--seed", "-1"),
    ("--start", "-1,0"),
    ("--start", "a,b"),
    ("--connectivity", "6"),
]


@pytest.mark.parametrize("argv", ARGUMENTS, ids=[" ".join(a)[:40] for a in ARGUMENTS])
def test_bad_arguments_are_usage_errors(box, argv):
    refused(box, *argv)


@pytest.mark.parametrize(("flag", "value"), PLAN_BAD, ids=[" ".join(a) for a in PLAN_BAD])
def test_bad_plan_options_are_usage_errors(box, flag, value):
    refused(box, *PLAN, flag, value)


def test_plan_off_map_and_too_much_work_are_input_errors(box):
    refused(box, "plan", "--map", "m.map", "--start", "0,0", "--goal", "5,5")
    (box / "big.map").write_text(
        "type octile\nheight 100\nwidth 100\nmap\n"
        + "." * 100
        + "\n" * 0
        + ("\n" + "." * 100) * 99
        + "\n"
    )
    err = refused(
        box,
        "plan",
        "--map",
        "big.map",
        "--start",
        "0,0",
        "--goal",
        "1,1",
        "--planner",
        "aco",
        "--ants",
        "10000",
        "--iterations",
        "100000",
    )
    assert "ants x iterations x cells" in err


@HYPOTHESIS
@given(
    st.sampled_from([f for f, _ in PLAN_BAD if f not in ("--start", "--connectivity")]),
    st.one_of(
        st.sampled_from(["nan", "inf", "-inf", "0", "-0", "-1", "1e999", "", " ", "0x10", "1_0"]),
        st.text(max_size=8),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
    ),
)
def test_any_plan_option_value_is_a_clean_answer(tmp_path_factory, flag, value):
    box = tmp_path_factory.mktemp("plan")
    (box / "m.map").write_text(MAP)
    before = tree(box)
    code, _o, err = cli(
        "plan",
        "--map",
        box / "m.map",
        "--start",
        "0,0",
        "--goal",
        "1,2",
        "--planner",
        "aco",
        "--iterations",
        "2",
        "--ants",
        "2",
        flag,
        value,
    )
    assert code in (0, 1, 2), err
    if code == 2:
        assert_clean(err)
    assert tree(box) == before


@HYPOTHESIS
@given(
    st.lists(
        st.sampled_from(["a", "b", ".", "..", "/", " ", "results", "s.yaml", "~"]),
        min_size=1,
        max_size=5,
    ).map("".join)
)
def test_any_out_path_writes_only_there(tmp_path_factory, out):
    box = tmp_path_factory.mktemp("out")
    (box / "s.yaml").write_text(SCENARIO)
    (box / "a").mkdir()
    (box / "a" / "keep.txt").write_text("keep")
    cwd = Path.cwd()
    os.chdir(box)
    try:
        before = tree(box)
        code, _o, err = cli("run", "s.yaml", "--out", out, "--no-plots")
        assert code in (0, 2), err
        if code == 2:
            assert_clean(err)
            assert tree(box) == before
        else:
            dest = Path(os.path.abspath(out))
            assert (dest / MARKER).is_file()
            after = tree(box, skip=dest)
            for key, value in before.items():
                if not (box / key == dest or dest in (box / key).parents):
                    assert after.get(key) == value, key
    finally:
        os.chdir(cwd)


# -- 5. maps read strictly ----------------------------------------------------------

MAPS = [
    ("type octile\nheight 0\nwidth 0\nmap\n", ":2: height must be a positive integer"),
    ("type octile\nheight 2\nwidth 3\nmap\n...\n...\n...\n", ":7: the header says height 2"),
    ("type octile\nheight 3\nwidth 3\nmap\n...\n...\n", ":7: the header says height 3"),
    ("type hexagonal\nheight 2\nwidth 3\nmap\n...\n...\n", ":1: map type 'hexagonal'"),
    ("height 2\nwidth 3\nmap\n...\n...\n", "no 'type octile'"),
    ("type octile\nwidth 3\nmap\n...\n...\n", "no 'height'"),
    ("type octile\nheight 2\nheight 2\nwidth 3\nmap\n...\n...\n", ":3: height given twice"),
    ("type octile\nheight 2\nwidth 3\ncolour blue\nmap\n...\n...\n", ":4: bad header line"),
    ("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", ":6: row has 2 cells"),
    ("type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n", ":6:2: unknown terrain"),
    ("type octile\nheight two\nwidth 3\nmap\n...\n...\n", ":2: height must be a positive"),
    ("type octile\nheight -2\nwidth 3\nmap\n...\n...\n", ":2: height must be a positive"),
    ("type octile\nheight 2\nwidth 3\n", "no 'map' line"),
    ("", "no 'map' line"),
]


@pytest.mark.parametrize(("text", "fragment"), MAPS, ids=[f[1] for f in MAPS])
def test_maps_are_read_strictly(box, text, fragment):
    (box / "bad.map").write_text(text)
    err = refused(box, "plan", "--map", "bad.map", "--start", "0,0", "--goal", "0,1")
    assert fragment in err, err
    (box / "ms.yaml").write_text(SCENARIO.replace('map: {grid: "....."}', "map: {file: bad.map}"))
    err = refused(box, "validate", "ms.yaml")
    assert err.startswith("ms.yaml:2:") and fragment in err, err


@HYPOTHESIS
@given(
    st.lists(
        st.one_of(
            st.sampled_from(
                [
                    "type octile",
                    "height 2",
                    "width 3",
                    "map",
                    "...",
                    "@.@",
                    "height 0",
                    "width 99999999",
                    "type x",
                    "",
                    "T..",
                    "height 2 3",
                ]
            ),
            st.text(alphabet=".@TGx \t", max_size=5),
        ),
        max_size=8,
    ).map("\n".join)
)
def test_any_map_text_is_a_clean_answer(tmp_path_factory, text):
    box = tmp_path_factory.mktemp("maps")
    (box / "x.map").write_text(text)
    before = tree(box)
    code, _o, err = cli(
        "plan", "--map", box / "x.map", "--start", "0,0", "--goal", "0,1", "--planner", "astar"
    )
    assert code in (0, 1, 2), err
    if code == 2:
        assert_clean(err)
    assert tree(box) == before


# -- 6. YAML numbers as people write them ------------------------------------------


def test_exponent_numbers_are_floats(box):
    text = SCENARIO + "simulation: {until: 1e2, replan_after: 5e-1}\n"
    text = text.replace('map: {grid: "....."}', 'map: {grid: ".....", cell_size: 1e0}')
    (box / "e.yaml").write_text(text)
    code, _out, err = cli(
        "run", "e.yaml", "--out", "r", "--no-plots", "--set", "coordination.window=2E0"
    )
    assert code == 0, err
    scenario = json.loads((box / "r" / "metrics.json").read_text())["scenario"]
    assert scenario["simulation"] == {"until": 100.0, "replan_after": 0.5}


def test_an_exponent_is_not_an_integer(box):
    (box / "e.yaml").write_text(SCENARIO + "seed: 1e2\n")
    assert ":5:7: seed:" in refused(box, "validate", "e.yaml")


# -- 7. hostile scenario text -------------------------------------------------------

HOSTILE_VALUES = [
    ".nan",
    ".inf",
    "-.inf",
    "-1",
    "0",
    "1e999",
    "99999999999999999999",
    "'=1+1'",
    "'@x'",
    "'a\\nb'",
    "[]",
    "{}",
    "null",
    "~",
    "true",
    "*undefined",
    "&a",
    "!!python/object:os.system",
    "[[[[]]]]",
    "'..'",
    "'/'",
    "!!binary aGk=",
    "2001-01-01",
    "0x10",
    "0o7",
    "1_000",
    "'\\x00'",
]
KEYS = [
    "name",
    "map.grid",
    "map.cell_size",
    "map.connectivity",
    "agvs.0.id",
    "agvs.0.start",
    "agvs.0.speed",
    "tasks.0.id",
    "tasks.0.dropoff",
    "tasks.0.release",
    "tasks.0.priority",
    "seed",
    "simulation.until",
    "planner.algorithm",
    "coordination.policy",
    "map.file",
    "fleet",
    "generated_tasks",
]


@HYPOTHESIS
@given(st.sampled_from(KEYS), st.sampled_from(HOSTILE_VALUES))
def test_any_hostile_override_is_a_clean_answer(tmp_path_factory, key, value):
    box = tmp_path_factory.mktemp("set")
    (box / "s.yaml").write_text(SCENARIO)
    before = tree(box)
    code, _o, err = cli("validate", box / "s.yaml", "--set", f"{key}={value}")
    assert code in (0, 2), err
    assert_clean(err, None) if code else None
    assert tree(box) == before


@HYPOTHESIS
@given(st.data())
def test_any_mutated_scenario_is_a_clean_answer(tmp_path_factory, data):
    text = SCENARIO + "simulation: {until: 50}\n"
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(text)))
        j = data.draw(st.integers(i, min(len(text), i + 6)))
        junk = data.draw(
            st.sampled_from(
                [
                    "",
                    "[",
                    "]",
                    "{",
                    "&a ",
                    "*a",
                    ":",
                    "-",
                    "\t",
                    "\n  ",
                    "'",
                    '"',
                    "!!",
                    "1e9",
                    ".nan",
                    "#",
                    "<<: ",
                    "%",
                    "@",
                ]
            )
        )
        text = text[:i] + junk + text[j:]
    box = tmp_path_factory.mktemp("mut")
    (box / "m.yaml").write_text(text)
    before = tree(box)
    code, _o, err = cli("validate", box / "m.yaml")
    assert code in (0, 2), err
    if code:
        assert_clean(err, None)
        for line in err.strip().splitlines():
            assert line.startswith(str(box / "m.yaml") + ":"), line
    assert tree(box) == before


# -- 8. the last line of defence ---------------------------------------------------


def test_an_unexpected_exception_is_one_line_and_exit_3(box, monkeypatch):
    import workshop_sim.cli.validate as validate

    def broken(args):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(validate, "run", broken)
    monkeypatch.setattr("workshop_sim.cli.validate.run", broken)
    from workshop_sim import cli as cli_module

    parser = cli_module.build_parser()
    sub = next(a for a in parser._actions if hasattr(a, "choices") and a.choices)
    sub.choices["validate"].set_defaults(func=broken)
    monkeypatch.setattr(cli_module, "build_parser", lambda: parser)
    code, _o, err = cli("validate", "s.yaml")
    assert code == 3
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("internal error: RuntimeError: boom second line")
    assert "report" in lines[0] and "Traceback" not in err
    code, _o, err = cli("validate", "s.yaml", "--debug")
    assert code == 3 and "Traceback" in err


def test_debug_shows_the_traceback_in_a_real_process(box):
    script = (
        "import sys, workshop_sim.cli.schema as s\n"
        "def boom(args): raise ValueError('planted')\n"
        "s.run = boom\n"
        "from workshop_sim.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    plain = subprocess.run(
        [sys.executable, "-c", script, "schema"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert plain.returncode == 3 and plain.stderr.count("\n") == 1
    assert plain.stderr.startswith("internal error: ValueError: planted")
    debug = subprocess.run(
        [sys.executable, "-c", script, "--debug", "schema"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert debug.returncode == 3 and "Traceback" in debug.stderr


def test_help_and_version_exit_0(box):
    assert cli("--version")[0] == 0
    assert cli("run", "--help")[0] == 0


def test_a_missing_scenario_is_one_line(box):
    assert "file not found" in refused(box, "run", "nope.yaml")


def test_check_of_a_non_results_folder_is_one_line(box):
    refused(box, "check", box)
    refused(box, "check", "nope")


def test_no_output_refusal_is_reported_as_an_internal_error():
    assert issubclass(OutputRefusedError, Exception)
    with pytest.raises(OutputRefusedError), reserve_output(""):
        pass


# -- 9. a check that cannot be fooled -----------------------------------------------

TWO = """\
name: two
map:
  grid: |
    ......
    ......
agvs: [{id: A, start: [0, 0]}, {id: B, start: [1, 5]}]
tasks: [{id: J1, dropoff: [1, 3], agv: A}, {id: J2, dropoff: [0, 1], agv: B}]
"""


@pytest.fixture
def results(tmp_path, monkeypatch):
    """A clean results folder of a two-AGV run (with diagonal moves), in a sandbox."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "two.yaml").write_text(TWO)
    code, _o, err = cli("run", "two.yaml", "--out", "r", "--no-plots")
    assert code == 0, err
    assert cli("check", "r")[0] == 0
    return tmp_path / "r"


def rows(results: Path) -> list[str]:
    return (results / "moves.csv").read_text().splitlines()


def tampered(results: Path, lines: list[str], code: int = 1, fragment: str = "") -> str:
    (results / "moves.csv").write_text("\n".join(lines) + "\n")
    before = tree(results.parent)
    got, out, err = cli("check", results)
    assert got == code, out + err
    assert tree(results.parent) == before
    if code == 2:
        assert_clean(err)
    else:
        assert "Traceback" not in out + err and "violation(s)" in out
    assert fragment in out + err, out + err
    return out


def _set_time(line: str, column: int, value: str) -> str:
    parts = line.split(",")
    parts[column] = value
    return ",".join(parts)


def test_a_nan_time_is_an_input_error_at_its_column(results):
    # Like any time that is not a number: the trace reader refuses it, naming line and column.
    lines = rows(results)
    lines[1] = _set_time(lines[1], 6, "nan")
    tampered(results, lines, code=2, fragment="moves.csv:2: t_depart: expected a finite number")


def test_an_inf_time_is_an_input_error_at_its_column(results):
    lines = rows(results)
    lines[-1] = _set_time(lines[-1], 7, "inf")
    tampered(
        results, lines, code=2, fragment=f"moves.csv:{len(lines)}: t_arrive: expected a finite"
    )


def test_a_diagonal_in_a_microsecond_is_a_violation(results):
    lines = rows(results)
    k = next(i for i, line in enumerate(lines[1:], 1) if _is_diagonal(line))
    t0 = float(lines[k].split(",")[6])
    lines[k] = _set_time(lines[k], 7, f"{t0 + 1e-6:.6f}")
    tampered(results, lines, fragment="faster than")


def _is_diagonal(line: str) -> bool:
    p = line.split(",")
    return p[2] != p[4] and p[3] != p[5]


def test_a_header_only_trace_is_a_violation(results):
    tampered(results, rows(results)[:1], fragment="moves in the trace")


def test_a_trace_truncated_at_a_line_is_a_violation(results):
    tampered(results, rows(results)[:-1], fragment="moves in the trace")


def test_deleting_one_agv_is_a_violation(results):
    lines = rows(results)
    tampered(
        results,
        [lines[0]] + [x for x in lines[1:] if not x.startswith("B,")],
        fragment="B: 0 moves",
    )


def test_an_unknown_agv_is_a_violation(results):
    lines = rows(results)
    tampered(results, [*lines, "Z," + lines[1].split(",", 1)[1]], fragment="Z: in the trace")


def test_an_edited_metrics_distance_is_a_violation(results):
    metrics = json.loads((results / "metrics.json").read_text())
    metrics["per_agv"]["A"]["distance"] += 1
    (results / "metrics.json").write_text(json.dumps(metrics))
    tampered(results, rows(results), fragment="drove")


def test_an_edited_final_cell_is_a_violation(results):
    metrics = json.loads((results / "metrics.json").read_text())
    metrics["per_agv"]["B"]["final_cell"] = [0, 0]
    (results / "metrics.json").write_text(json.dumps(metrics))
    tampered(results, rows(results), fragment="B: ends on")


def test_a_moved_completion_is_a_violation(results):
    metrics = json.loads((results / "metrics.json").read_text())
    metrics["tasks"]["J1"]["completed"] = 0.5
    (results / "metrics.json").write_text(json.dumps(metrics))
    tampered(results, rows(results), fragment="tasks.J1.completed: 0.5 in the file")


BAD_METRICS = [
    ("start", lambda m: m["scenario"]["agvs"][0].update(start=[0])),
    ("speed", lambda m: m["scenario"]["agvs"][0].update(speed="fast")),
    ("grid", lambda m: m["scenario"]["map"].update(grid=7)),
    ("per_agv", lambda m: m.pop("per_agv")),
    ("moves", lambda m: m["per_agv"]["A"].update(moves=-1)),
    ("tasks", lambda m: m.update(tasks=[1])),
    ("agvs", lambda m: m["scenario"].update(agvs={})),
    ("connectivity", lambda m: m["scenario"]["map"].update(connectivity=6)),
]


@pytest.mark.parametrize(("name", "edit"), BAD_METRICS, ids=[b[0] for b in BAD_METRICS])
def test_bad_metrics_shapes_are_input_errors(results, name, edit):
    metrics = json.loads((results / "metrics.json").read_text())
    edit(metrics)
    (results / "metrics.json").write_text(json.dumps(metrics))
    err = tampered(results, rows(results), code=2)
    assert err == ""


@pytest.mark.parametrize("text", ["", "{", "[]", "null", '"x"', '{"scenario": 1}', "\xff"])
def test_metrics_that_are_not_json_objects_are_input_errors(results, text):
    (results / "metrics.json").write_text(text, errors="surrogateescape")
    tampered(results, rows(results), code=2)


@pytest.mark.parametrize("row", ["A,J1,0,0", "A,J1,x,0,0,1,0.0,1.0", "A,J1,0,0,0,1,zero,1.0"])
def test_malformed_trace_rows_are_input_errors(results, row):
    tampered(results, [*rows(results), row], code=2)


@HYPOTHESIS
@given(st.data())
def test_deleting_any_rows_is_always_caught(tmp_path_factory, data):
    box = tmp_path_factory.mktemp("del")
    results = box / "r"
    if not hasattr(test_deleting_any_rows_is_always_caught, "template"):
        (box / "two.yaml").write_text(TWO)
        assert cli("run", box / "two.yaml", "--out", results, "--no-plots")[0] == 0
        test_deleting_any_rows_is_always_caught.template = {
            name: (results / name).read_bytes()
            for name in ("moves.csv", "events.csv", "metrics.json")
        }
    else:
        results.mkdir()
    for name, content in test_deleting_any_rows_is_always_caught.template.items():
        (results / name).write_bytes(content)
    lines = rows(results)
    drop = data.draw(st.sets(st.integers(1, len(lines) - 1), min_size=1))
    tampered(results, [x for i, x in enumerate(lines) if i not in drop])
