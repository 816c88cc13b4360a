"""Properties of random small workshops: every run terminates, is collision-free,
completes its tasks, and is deterministic."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings

from workshop_sim.analysis.check import check_trace
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import random_workshops


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_workshops())
def test_random_workshops_terminate_clean_and_complete(scenario):
    result = simulate(scenario)
    starts = {a.id: a.start for a in scenario.agvs}
    assert check_trace(result.moves, scenario.grid, starts) == []
    assert result.metrics["unfinished_tasks"] == []
    assert result.metrics["end_time"] < scenario.simulation.until
    completed = [e.task for e in result.events if e.event == "completed"]
    assert sorted(completed) == sorted(t.id for t in scenario.tasks)


@settings(max_examples=15, deadline=None)
@given(random_workshops())
def test_same_seed_same_trace(scenario):
    a, b = simulate(scenario), simulate(scenario)
    assert a.moves == b.moves and a.events == b.events and a.metrics == b.metrics
