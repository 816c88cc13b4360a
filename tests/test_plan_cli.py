import json
import subprocess
import sys

import pytest

from workshop_sim.cli import main

FAST = ["--ants", "50", "--iterations", "8"]


@pytest.fixture
def paper_map():
    from importlib.resources import files

    return str(files("workshop_sim") / "data" / "paper-20x20.map")


def run_json(capsys, *argv):
    code = main(["plan", *argv, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


@pytest.mark.parametrize("planner", ["astar", "astar-networkx", "aco", "aco-improved"])
def test_json_keys(capsys, paper_map, planner):
    code, report = run_json(
        capsys, "--map", paper_map, "--start", "17,2", "--goal", "2,16", "--planner", planner, *FAST
    )
    assert code == 0
    always = {"path", "length", "optimal_length", "success", "planner", "seed", "runtime_s"}
    aco = {
        "convergence_iteration_first_best",
        "convergence_iteration_last_change",
        "best_length_per_iteration",
        "dead_ants",
    }
    exact = planner.startswith("astar")
    assert set(report) == (always if exact else always | aco)
    assert report["planner"] == planner and report["success"] is True and report["seed"] == 0
    assert report["path"][0] == [17, 2] and report["path"][-1] == [2, 16]
    assert report["length"] >= report["optimal_length"] - 1e-9
    if exact:
        assert report["length"] == pytest.approx(report["optimal_length"], abs=1e-9)
    else:
        assert len(report["best_length_per_iteration"]) == 8


def test_same_seed_same_json(capsys, paper_map):
    argv = ["--map", paper_map, "--start", "17,2", "--goal", "2,16", "--seed", "4", *FAST]
    _, a = run_json(capsys, *argv)
    _, b = run_json(capsys, *argv)
    a.pop("runtime_s"), b.pop("runtime_s")
    assert a == b


def test_readable_summary(capsys, paper_map):
    code = main(["plan", "--map", paper_map, "--start", "17,2", "--goal", "2,16", *FAST])
    out = capsys.readouterr().out
    assert code == 0
    assert "optimal length" in out and "dead ants" in out and "17,2" in out


def _write(tmp_path, text):
    p = tmp_path / "m.map"
    p.write_text(text)
    return str(p)


WALLED = "type octile\nheight 3\nwidth 3\nmap\n..@\n.@@\n@@.\n"


@pytest.mark.parametrize(
    ("start", "goal", "needle"),
    [
        ("5,0", "0,0", "start cell 5,0 is off the 3x3 map"),
        ("0,0", "0,2", "goal cell 0,2 is an obstacle"),
        ("0,0", "2,2", "goal 2,2 is unreachable from start 0,0"),
    ],
)
def test_bad_cells_exit_2_with_one_line(capsys, tmp_path, start, goal, needle):
    path = _write(tmp_path, WALLED)
    code = main(["plan", "--map", path, "--start", start, "--goal", goal])
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip().splitlines() == [f"{path}: {needle}"]


def test_unreadable_map_exits_2(capsys, tmp_path):
    code = main(["plan", "--map", str(tmp_path / "missing.map"), "--start", "0,0", "--goal", "0,1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "missing.map" in err[0]
    path = _write(tmp_path, "garbage\n")
    assert main(["plan", "--map", path, "--start", "0,0", "--goal", "0,1"]) == 2
    assert path in capsys.readouterr().err


def test_bad_planner_parameters_exit_2(capsys, paper_map):
    code = main(["plan", "--map", paper_map, "--start", "17,2", "--goal", "2,16", "--ants", "0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "ants" in err[0]


def test_subprocess_has_no_traceback(tmp_path):
    path = _write(tmp_path, WALLED)
    proc = subprocess.run(
        [sys.executable, "-m", "workshop_sim", "plan", "--map", path, "--start", "0,0", "--goal",
         "2,2", "--json"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stdout == ""


POCKET = "type octile\nheight 4\nwidth 10\nmap\n..........\n.@@@@@@@@.\n........@.\n@@@@@@@@@.\n"


def test_a_colony_that_finds_nothing_reports_it(capsys, tmp_path):
    # One ant, one iteration: the greedy ant runs into the dead end on the right and dies.
    path = _write(tmp_path, POCKET)
    argv = ["--map", path, "--start", "2,3", "--goal", "3,9", "--planner", "aco"]
    code, report = run_json(capsys, *argv, "--ants", "1", "--iterations", "1")
    assert code == 1
    assert report["success"] is False and report["path"] == [] and report["length"] is None
    assert report["dead_ants"] == 1 and report["best_length_per_iteration"] == [None]
    assert report["optimal_length"] == 17.0
    assert main(["plan", *argv, "--ants", "1", "--iterations", "1"]) == 1
    assert "none found" in capsys.readouterr().out
