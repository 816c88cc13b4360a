"""Every shipped scenario runs, completes all its tasks and passes the collision check."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from workshop_sim.analysis.check import check_results_dir
from workshop_sim.scenario.load import load_scenario

SCENARIOS = sorted((Path(__file__).parent.parent / "scenarios").glob("*.yaml"))


def test_scenarios_are_shipped():
    assert len(SCENARIOS) >= 4


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_shipped_scenario_completes_and_is_clean(path, shipped_run):
    scenario = load_scenario(path)
    out = shipped_run(path.stem)  # run_scenario(scenario, out, plots=False), once per session
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["unfinished_tasks"] == []
    assert metrics["tasks_completed"] == len(scenario.tasks)
    assert check_results_dir(out) == []
