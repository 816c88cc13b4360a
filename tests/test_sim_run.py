"""Results folders, determinism, the run CLI and its error handling."""

from __future__ import annotations

import json
from pathlib import Path

from workshop_sim.cli import main
from workshop_sim.core.trace import EVENT_KINDS, MOVE_COLUMNS, read_events
from workshop_sim.run import run_scenario
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import tiny_scenario
from workshop_sim.scenario.load import load_scenario

SCENARIOS = Path(__file__).parent.parent / "scenarios"


def test_same_seed_gives_byte_identical_files(tmp_path):
    scenario = load_scenario(SCENARIOS / "workshop_6agv.yaml")
    run_scenario(scenario, tmp_path / "a", plots=False)
    run_scenario(scenario, tmp_path / "b", plots=False)
    for name in ("moves.csv", "events.csv", "metrics.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_results_folder_contents(tmp_path):
    s = tiny_scenario("....", [("A", (0, 0))], [dict(id="J", dropoff=(0, 3))], seed=5)
    run_scenario(s, tmp_path / "out", plots=False)
    out = tmp_path / "out"
    assert (out / "moves.csv").read_text().splitlines()[0] == ",".join(MOVE_COLUMNS)
    assert {e.event for e in read_events(out / "events.csv")} <= EVENT_KINDS
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["seed"] == 5 and metrics["scenario"]["name"] == "test"
    assert metrics["makespan"] == 3.0 and metrics["tasks_completed"] == 1
    assert "wall_time_s" not in json.dumps(metrics)
    run = json.loads((out / "run.json").read_text())
    assert run["planner"]["plans"] == 1 and run["wall_time_s"] >= 0
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_time_cap_reports_unfinished_tasks():
    # Head-on in a corridor without a bay cannot be solved: the cap ends it.
    s = tiny_scenario(
        "....",
        [("A", (0, 0)), ("B", (0, 3))],
        [dict(id="J1", dropoff=(0, 3), agv="A"), dict(id="J2", dropoff=(0, 0), agv="B")],
        until=30,
    )
    r = simulate(s)
    assert r.metrics["end_time"] == 30.0 and r.metrics["makespan"] == 30.0
    assert r.metrics["unfinished_tasks"] == ["J1", "J2"]
    assert r.metrics["deadlocks"] > 0


def test_run_cli_writes_results_and_check_passes(tmp_path, capsys):
    out = tmp_path / "bay"
    code = main(
        ["run", str(SCENARIOS / "corridor_passing_bay.yaml"), "--out", str(out), "--no-plots"]
    )
    assert code == 0
    assert "tasks completed   2 / 2" in capsys.readouterr().out
    assert main(["check", str(out)]) == 0


def test_run_cli_set_and_seed(tmp_path):
    out = tmp_path / "o"
    args = ["run", str(SCENARIOS / "corridor_passing_bay.yaml"), "--out", str(out), "--no-plots"]
    assert main([*args, "--seed", "3", "--set", "simulation.until=50"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["seed"] == 3 and metrics["scenario"]["simulation"]["until"] == 50


def test_invalid_scenario_exits_2_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nmap: {grid: '...'}\nagvs: [{id: A, start: [0, 7]}]\n")
    out = tmp_path / "out"
    assert main(["run", str(bad), "--out", str(out)]) == 2
    assert "bad.yaml:3:" in capsys.readouterr().err
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_run_draws_the_pictures_into_the_results_folder(tmp_path):
    scenario = load_scenario(SCENARIOS / "corridor_passing_bay.yaml")
    run_scenario(scenario, tmp_path / "out", window=(0.0, 10.0))
    assert (tmp_path / "out" / "gantt.png").is_file()
    assert (tmp_path / "out" / "agv_gantt.png").is_file()
