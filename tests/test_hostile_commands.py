"""Hostile input to the newer commands: sweep, replay, mapf, plot and the coordination policies.

The same rules as tests/test_hostile.py, whose helpers are reused: exit code,
a one-line message (per problem), no traceback or ``internal error``, and no
file outside the intended output changed (the sandbox is hashed before and
after).  Everything runs in-process; a sweep that must be refused before it
runs gets an executor that fails the test if it is ever opened.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from pathlib import Path
from unittest import mock

import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.test_hostile import HYPOTHESIS, MARKER, SCENARIO, assert_clean, box, cli, refused, tree
from workshop_sim.sweep.design import MAX_RUNS

__all__ = ["box"]  # the fixture, imported for the tests below

DATA = Path(__file__).parent / "data"

SWEEP = "scenario: s.yaml\nfactors:\n  simulation.until: [50, 60]\n"


@contextlib.contextmanager
def no_executor():
    """Fail loudly (exit 3) if the sweep gets as far as starting workers."""

    def refuse(*_a, **_k):
        raise AssertionError("the sweep started running")

    with mock.patch("workshop_sim.sweep.engine.open_executor", refuse):
        yield


def sweep_refused(box: Path, body: str | None, *argv: str, lines: int | None = 1) -> str:
    if body is not None:
        (box / "w.yaml").write_text(body)
    with no_executor():
        return refused(box, "sweep", "w.yaml", *argv, lines=lines)


# -- sweep: the sweep file -------------------------------------------------------------

BAD_SWEEPS = [
    ("unknown factor key", "scenario: s.yaml\nfactors:\n  bogus.key: [1]\n"),
    ("unknown nested key", "scenario: s.yaml\nfactors:\n  simulation.nope: [1]\n"),
    ("bad factor value", "scenario: s.yaml\nfactors:\n  simulation.until: [-5]\n"),
    ("nan factor value", "scenario: s.yaml\nfactors:\n  simulation.until: [.nan]\n"),
    ("string factor value", "scenario: s.yaml\nfactors:\n  simulation.until: [soon]\n"),
    ("non-list factor", "scenario: s.yaml\nfactors:\n  simulation.until: 5\n"),
    ("mapping factor", "scenario: s.yaml\nfactors:\n  simulation.until: {a: 1}\n"),
    ("empty factor", "scenario: s.yaml\nfactors:\n  simulation.until: []\n"),
    ("factors a list", "scenario: s.yaml\nfactors: [simulation.until]\n"),
    ("seed as a factor", "scenario: s.yaml\nfactors:\n  seed: [1, 2]\n"),
    ("empty key part", "scenario: s.yaml\nfactors:\n  simulation..until: [5]\n"),
    (
        "overlapping keys",
        "scenario: s.yaml\nfactors:\n  simulation: [{}]\n  simulation.until: [5]\n",
    ),
    (
        "set and factor",
        "scenario: s.yaml\nset:\n  simulation.until: 5\nfactors:\n  simulation.until: [6]\n",
    ),
    ("duplicate level", "scenario: s.yaml\nfactors:\n  simulation.until: [5, 5]\n"),
    ("list index not int", "scenario: s.yaml\nfactors:\n  agvs.x.speed: [1]\n"),
    ("missing scenario", "factors:\n  simulation.until: [5]\n"),
    ("empty scenario", "scenario: ''\n"),
    ("scenario not found", "scenario: nowhere.yaml\n"),
    ("scenario escaping", "scenario: ../../../../../../no/such/file.yaml\n"),
    ("scenario a folder", "scenario: .\n"),
    ("scenario /dev/zero", "scenario: /dev/zero\n"),
    ("scenario not a scenario", "scenario: w.yaml\n"),
    ("replications 0", "scenario: s.yaml\nreplications: 0\n"),
    ("replications -1", "scenario: s.yaml\nreplications: -1\n"),
    ("replications text", "scenario: s.yaml\nreplications: many\n"),
    ("replications 1e9", "scenario: s.yaml\nreplications: 1000000000\n"),
    ("seed -1", "scenario: s.yaml\nseed: -1\n"),
    ("unknown top key", "scenario: s.yaml\nfactor: {}\n"),
    ("top-level list", "- scenario: s.yaml\n"),
    ("empty file", ""),
    ("yaml syntax", "scenario: [s.yaml\n"),
    ("binary", "\xff\xfe\x00"),
    ("recursive alias", "a: &a [*a]\nscenario: s.yaml\n"),
]


@pytest.mark.parametrize("body", [b for _, b in BAD_SWEEPS], ids=[n for n, _ in BAD_SWEEPS])
def test_bad_sweep_files_are_refused_before_running(box, body):
    err = sweep_refused(box, body, "--out", "o", "--jobs", "1", lines=None)
    assert len(err.strip().splitlines()) <= 3, err


def test_a_sweep_bomb_is_refused_in_well_under_a_second(box):
    from tests.test_hostile import bomb

    sweep_refused(box, bomb() + "scenario: s.yaml\n", "--out", "o")


@pytest.mark.parametrize(
    ("levels", "replications"), [(101, 100), (10_001, 1), (30, 30 * 30)], ids=str
)
def test_a_huge_product_is_refused_at_the_documented_cap(box, levels, replications):
    values = ", ".join(str(10 + i) for i in range(levels))
    body = f"scenario: s.yaml\nreplications: {replications}\n"
    body += f"factors:\n  simulation.until: [{values}]\n"
    err = sweep_refused(box, body, "--out", "o")
    assert f"at most {MAX_RUNS}" in err
    assert "10,000 runs" in (Path(__file__).parents[1] / "docs" / "scaling.md").read_text()


def test_a_product_of_several_factors_over_the_cap_is_refused(box):
    ten = "[" + ", ".join(str(50 + i) for i in range(25)) + "]"
    body = (
        "scenario: s.yaml\nreplications: 20\nfactors:\n"
        f"  simulation.until: {ten}\n"
        f"  agvs.0.speed: [{', '.join(str(v) for v in range(1, 22))}]\n"
    )
    assert f"at most {MAX_RUNS}" in sweep_refused(box, body, "--out", "o")


SWEEP_ARGS = [
    ["--jobs", "0"],
    ["--jobs", "-1"],
    ["--jobs", "nan"],
    ["--jobs", "1e9"],
    ["--jobs", ""],
    ["--jobs", "2.5"],
    ["--scheduler", "localhost"],
    ["--scheduler", "tcp://host"],
    ["--scheduler", "tcp://host:port"],
    ["--scheduler", "tcp://:8786"],
    ["--scheduler", ""],
    ["--scheduler", "tcp://h:1", "--jobs", "2"],
    ["--scheduler", "tcp://h:1", "--dask"],
    ["--resume", "--out", "nothing-here"],
    ["--progress", "maybe"],
]


@pytest.mark.parametrize("argv", SWEEP_ARGS, ids=[" ".join(a) or "empty" for a in SWEEP_ARGS])
def test_bad_sweep_arguments_are_usage_errors(box, argv):
    if "--out" not in argv:
        argv = [*argv, "--out", "o"]
    sweep_refused(box, SWEEP, *argv)


def test_sweep_out_a_file_is_refused(box):
    (box / "f").write_text("precious")
    sweep_refused(box, SWEEP, "--out", "f", "--jobs", "1")


def test_sweep_out_below_a_file_is_refused(box):
    (box / "f").write_text("precious")
    sweep_refused(box, SWEEP, "--out", "f/o", "--jobs", "1")


@pytest.mark.parametrize(
    "out", ["user", ".", "sub/..", ""], ids=["user-folder", "dot", "sub-dotdot", "empty"]
)
def test_sweep_out_a_users_folder_is_refused_before_running(box, out):
    (box / "user").mkdir()
    (box / "user" / "thesis.tex").write_text("mine")
    (box / "sub").mkdir()
    sweep_refused(box, SWEEP, "--out", out, "--jobs", "1")


def test_sweep_resume_into_a_users_results_csv_is_refused(box):
    (box / "user").mkdir()
    (box / "user" / "results.csv").write_text("run_id,x\n0,mine\n")
    sweep_refused(box, SWEEP, "--out", "user", "--resume", "--jobs", "1")


SWEEP_KEYS = [
    "simulation.until",
    "agvs.0.speed",
    "fleet.count",
    "coordination.policy",
    "map.grid",
    "tasks.0.dropoff",
    "planner.ants",
    "name",
]
SWEEP_VALUES = [
    "[1]",
    "[0]",
    "[-1]",
    "[.nan]",
    "[.inf]",
    "[1e999]",
    "['']",
    "[null]",
    "[[]]",
    "[{}]",
    "[pibt]",
    "[reservation]",
    "[x, y]",
    "[1000000000000]",
    "['../..']",
    "[true]",
    "[[0, 99]]",
]


@HYPOTHESIS
@given(st.sampled_from(SWEEP_KEYS), st.sampled_from(SWEEP_VALUES))
def test_any_factor_level_is_a_clean_answer_before_running(tmp_path_factory, key, levels):
    sandbox = tmp_path_factory.mktemp("sweep")
    (sandbox / "s.yaml").write_text(SCENARIO)
    (sandbox / "w.yaml").write_text(f"scenario: s.yaml\nfactors:\n  {key}: {levels}\n")
    before = tree(sandbox)
    seen = []
    with mock.patch("workshop_sim.sweep.engine.run_sweep", lambda *a, **k: seen.append(a) or 1 / 0):
        code, _o, err = cli("sweep", sandbox / "w.yaml", "--out", sandbox / "o")
    if seen:  # a valid sweep reached the engine (stubbed, so exit 3): nothing written
        assert code == 3
    else:
        assert code == 2, err
        assert_clean(err, None)
    assert tree(sandbox) == before


# -- replay ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tiny_results(tmp_path_factory):
    """One marked results folder of a tiny run, copied by the tests that tamper with it."""
    sandbox = tmp_path_factory.mktemp("tiny")
    (sandbox / "s.yaml").write_text(SCENARIO)
    code, _o, err = cli("run", sandbox / "s.yaml", "--out", sandbox / "r", "--no-plots")
    assert code == 0, err
    return sandbox / "r"


def copy_results(tiny_results: Path, box: Path, name: str = "r") -> Path:
    dest = box / name
    shutil.copytree(tiny_results, dest)
    return dest


def test_replay_of_a_missing_folder_is_one_line(box):
    refused(box, "replay", "nope")


def test_replay_of_a_file_is_one_line(box):
    refused(box, "replay", "s.yaml")


def test_replay_of_a_users_folder_writes_nothing(box):
    (box / "plain").mkdir()
    (box / "plain" / "notes.txt").write_text("mine")
    assert "not a results folder" in refused(box, "replay", "plain")


TAMPER = [
    ("moves.csv", "garbage\n\x00\x01"),
    ("moves.csv", ""),
    ("moves.csv", "agv,task,from_row,from_col,to_row,to_col,t_depart,t_arrive\nA,J1,x,0,0,1,0,1\n"),
    ("moves.csv", "agv,task,from_row,from_col,to_row,to_col,t_depart,t_arrive\nA,J1,0,0\n"),
    (
        "moves.csv",
        "agv,task,from_row,from_col,to_row,to_col,t_depart,t_arrive\nA,J1,0,0,0,1,0,"
        + "9" * 400_000
        + "\n",
    ),
    ("moves.csv", "\xff\xfe"),
    ("events.csv", "nonsense\n1,2,3\n"),
    ("metrics.json", "{"),
    ("metrics.json", "[]"),
    ("metrics.json", "null"),
    ("metrics.json", "\xff"),
    ("metrics.json", "[" * 100_000 + "]" * 100_000),
    ("metrics.json", '{"map": {"grid": 5}}'),
    ("metrics.json", '{"map": "x", "stations": 3, "per_agv": [1]}'),
]


@pytest.mark.parametrize(("name", "text"), TAMPER, ids=[f"{n}:{t[:12]!r}" for n, t in TAMPER])
def test_replay_of_tampered_files_is_clean_and_writes_only_the_page(tiny_results, box, name, text):
    r = copy_results(tiny_results, box)
    (r / "replay.html").unlink()
    (r / name).write_text(text, encoding="utf-8", errors="surrogateescape")
    before = tree(box)
    code, _o, err = cli("replay", "r")
    assert code in (0, 2), err
    after = tree(box)
    if code == 2:
        assert_clean(err)
        assert after == before
    else:  # accepted: only the page and the marker may differ
        changed = {k for k in set(before) | set(after) if before.get(k) != after.get(k)}
        assert changed <= {"r/replay.html", f"r/{MARKER}"}, changed


def test_replay_of_a_moves_csv_that_is_a_device_is_refused(tiny_results, box):
    r = copy_results(tiny_results, box)
    (r / "moves.csv").unlink()
    (r / "moves.csv").symlink_to("/dev/zero")
    refused(box, "replay", "r")


@pytest.mark.parametrize(
    "out", ["mine.html", "plain", "link.html", "", "nodir/x.html", "/proc/x.html"]
)
def test_replay_out_never_overwrites_a_users_file(tiny_results, box, out):
    copy_results(tiny_results, box)
    (box / "mine.html").write_text("mine")
    (box / "plain").mkdir()
    (box / "link.html").symlink_to(box / "mine.html")
    refused(box, "replay", "r", "--out", out)


def test_replay_never_touches_a_users_temporary_file(tiny_results, box):
    r = copy_results(tiny_results, box)
    (r / ".replay.html.tmp").write_text("the user's")
    before = tree(box)
    code, _o, err = cli("replay", "r")
    assert code == 0, err
    assert (r / ".replay.html.tmp").read_text() == "the user's"
    after = tree(box)
    changed = {k for k in set(before) | set(after) if before.get(k) != after.get(k)}
    assert changed <= {"r/replay.html", f"r/{MARKER}"}, changed


@HYPOTHESIS
@given(st.binary(max_size=200))
def test_any_moves_csv_gives_a_clean_replay(tiny_results, tmp_path_factory, junk):
    sandbox = tmp_path_factory.mktemp("replay")
    r = copy_results(tiny_results, sandbox)
    header = b"agv,task,from_row,from_col,to_row,to_col,t_depart,t_arrive\n"
    (r / "moves.csv").write_bytes(header + junk)
    before = tree(sandbox)
    code, _o, err = cli("replay", r)
    assert code in (0, 2), err
    after = tree(sandbox)
    if code == 2:
        assert_clean(err)
        assert after == before
    changed = {k for k in set(before) | set(after) if before.get(k) != after.get(k)}
    assert changed <= {"r/replay.html", f"r/{MARKER}"}, changed


# -- plot ----------------------------------------------------------------------------------


def test_plot_of_a_users_folder_is_one_line(box):
    (box / "plain").mkdir()
    (box / "plain" / "gantt.png").write_text("my own chart")
    refused(box, "plot", "plain")


def test_plot_never_overwrites_a_users_figure_in_an_unmarked_folder(tiny_results, box):
    r = copy_results(tiny_results, box)
    (r / MARKER).unlink()
    (r / "gantt.png").write_text("my own chart")
    assert "gantt.png" in refused(box, "plot", "r")


def test_plot_of_an_unmarked_trace_writes_only_its_figures(tiny_results, box):
    r = copy_results(tiny_results, box)
    (r / MARKER).unlink()
    before = tree(box)
    code, _o, err = cli("plot", "r")
    assert code == 0, err
    after = tree(box)
    assert {k: v for k, v in after.items() if k in before} == before
    assert {k for k in after if k not in before} <= {
        f"r/{n}"
        for n in ("gantt.png", "agv_gantt.png", "layout.png", "heatmap.png", "deadlocks.png")
    }


@pytest.mark.parametrize(
    "argv",
    [
        ["--window", "5,1"],
        ["--window", "nan,1"],
        ["--max-rows", "-1"],
        ["--heatmap", "x"],
        ["--gantt-rows", "agv"],
    ],
    ids=str,
)
def test_bad_plot_options_are_usage_errors(tiny_results, box, argv):
    copy_results(tiny_results, box)
    refused(box, "plot", "r", *argv)


@pytest.mark.parametrize(
    ("name", "text"), [("metrics.json", "{"), ("moves.csv", "x\n"), ("events.csv", "\xff")]
)
def test_plot_of_tampered_files_is_one_line(tiny_results, box, name, text):
    r = copy_results(tiny_results, box)
    (r / name).write_text(text, encoding="utf-8", errors="surrogateescape")
    refused(box, "plot", "r")


# -- mapf ------------------------------------------------------------------------------------


@pytest.fixture
def mapf_box(box):
    shutil.copy(DATA / "tunnel.map", box)
    shutil.copy(DATA / "tunnel.scen", box)
    return box


def mapf(*extra: str, policy: str = "none", agents: str = "1") -> list[str]:
    return ["mapf", "tunnel.map", "tunnel.scen", "--agents", agents, "--policy", policy, *extra]


@pytest.mark.parametrize("agents", ["0", "-1", "nan", "inf", "1e9", "100000", "2.5", "", "5"])
def test_mapf_bad_agent_counts_are_clean(mapf_box, agents):
    refused(mapf_box, *mapf(agents=agents))


@pytest.mark.parametrize(
    "argv",
    [
        ["--connectivity", "5"],
        ["--connectivity", "0"],
        ["--connectivity", "x"],
        ["--until", "nan"],
        ["--until", "0"],
        ["--until", "-1"],
        ["--seed", "-1"],
        ["--following"],
        ["--following", "--out", "o"],
        ["--out", ""],
    ],
    ids=str,
)
def test_mapf_bad_options_are_clean(mapf_box, argv):
    refused(mapf_box, *mapf(*argv))


def test_mapf_pibt_on_an_8_connected_map_is_a_clear_error(mapf_box):
    err = refused(mapf_box, *mapf(policy="pibt"))
    assert "4-connected" in err


MAPF_FILES = [
    ("tunnel.map", "type octile\nheight 2\nwidth 2\nmap\n..\n"),
    ("tunnel.map", ""),
    ("tunnel.map", "type hexagonal\nheight 1\nwidth 1\nmap\n.\n"),
    ("tunnel.map", "type octile\nheight 0\nwidth 0\nmap\n"),
    ("tunnel.scen", "version 1\n0\tx\t3\t3\tfoo\n"),
    ("tunnel.scen", "version 1\n0\ttunnel.map\t8\t8\t99\t99\t0\t0\t1.0\n"),
    ("tunnel.scen", "version 1\n0\ttunnel.map\t6\t4\tx\t0\t0\t0\t1.0\n"),
    ("tunnel.scen", ""),
    ("tunnel.scen", "\xff\xfe\x00"),
]


@pytest.mark.parametrize(
    ("name", "text"), MAPF_FILES, ids=[f"{n}:{t[:16]!r}" for n, t in MAPF_FILES]
)
def test_mapf_bad_maps_and_scens_are_clean(mapf_box, name, text):
    (mapf_box / name).write_text(text, encoding="utf-8", errors="surrogateescape")
    refused(mapf_box, *mapf())


@pytest.mark.parametrize("which", [0, 1])
@pytest.mark.parametrize("path", ["/dev/zero", "missing", "."])
def test_mapf_devices_folders_and_missing_files_are_refused(mapf_box, which, path):
    argv = mapf()
    argv[1 + which] = path
    refused(mapf_box, *argv)


@pytest.mark.parametrize("out", ["user", "tunnel.scen", ".", "sub/.."])
def test_mapf_out_onto_a_users_file_or_folder_is_refused(mapf_box, out):
    (mapf_box / "user").mkdir()
    (mapf_box / "user" / "notes.txt").write_text("mine")
    (mapf_box / "sub").mkdir()
    with mock.patch("workshop_sim.mapf.solve.solve_instance", side_effect=AssertionError("solved")):
        refused(mapf_box, *mapf("--out", out))


def test_mapf_out_writes_only_there(mapf_box):
    before = tree(mapf_box)
    code, _o, err = cli(*mapf("--out", "o"))
    assert code in (0, 1), err
    assert (mapf_box / "o" / MARKER).is_file()
    assert tree(mapf_box, skip=mapf_box / "o") == before


# -- coordination policies -----------------------------------------------------------------------


def test_pibt_on_an_8_connected_scenario_fails_before_simulating(box):
    with mock.patch(
        "workshop_sim.run.simulation.simulate", side_effect=AssertionError("simulated")
    ):
        err = refused(box, "run", "s.yaml", "--set", "coordination.policy=pibt", "--no-plots")
    assert "4-connected" in err


def test_validate_agrees_with_run_on_pibt_8_connected(box):
    assert "4-connected" in refused(box, "validate", "s.yaml", "--set", "coordination.policy=pibt")


POLICY_SETS = [
    ["coordination.policy=bogus"],
    ["coordination.policy=PIBT"],
    ["coordination.policy=[pibt]"],
    ["coordination.policy=1"],
    ["coordination.policy="],
    ["coordination.policy=none", "coordination.weights=load-balancing"],
    ["coordination.policy=pibt", "map.connectivity=4", "coordination.weights=load-balancing"],
    ["coordination.policy=reservation", "coordination.weights=bogus"],
    ["coordination.policy=pibt", "map.connectivity=6"],
]


@pytest.mark.parametrize("sets", POLICY_SETS, ids=[" ".join(s) for s in POLICY_SETS])
@pytest.mark.parametrize("command", ["validate", "run"])
def test_wrong_policy_combinations_are_refused_at_their_key(box, command, sets):
    argv = [command, "s.yaml"] + [a for s in sets for a in ("--set", s)]
    if command == "run":
        argv += ["--no-plots", "--out", "o"]
    refused(box, *argv)


def test_check_of_a_deeply_nested_metrics_json_is_one_line(tiny_results, box):
    r = copy_results(tiny_results, box)
    (r / "metrics.json").write_text('{"a":' * 100_000 + "1" + "}" * 100_000)
    refused(box, "check", "r")


@pytest.mark.parametrize("policy", ["reservation", "pibt"])
def test_the_new_policies_write_only_their_output(box, policy):
    extra = ["--set", "map.connectivity=4"] if policy == "pibt" else []
    before = tree(box)
    code, _o, err = cli(
        "run",
        "s.yaml",
        "--set",
        f"coordination.policy={policy}",
        *extra,
        "--no-plots",
        "--out",
        "o",
    )
    assert code == 0, err
    assert tree(box, skip=box / "o") == before
    assert cli("check", "o")[0] == 0
    assert json.loads((box / "o" / "metrics.json").read_text())["scenario"]["name"] == "tiny"


def test_sweep_of_pibt_on_8_connected_is_refused_before_running(box):
    body = "scenario: s.yaml\nfactors:\n  coordination.policy: [none, pibt]\n"
    err = sweep_refused(box, body, "--out", "o", lines=None)
    assert "pibt" in err


def test_no_sandbox_debris_after_all(box):
    # The helpers leave the sandbox as they found it, even after refusals.
    refused(box, *mapf(agents="0"))
    assert sorted(os.listdir(box)) == ["m.map", "s.yaml"]
