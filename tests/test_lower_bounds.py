"""Lower bounds: hand-checked on a tiny workshop, and never above what any run achieves."""

from __future__ import annotations

import dataclasses

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workshop_sim.analysis.lower_bounds import lower_bounds
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import random_workshops, tiny_scenario

# The run's figures come from the trace as written (times at 6 decimals).
EPS = 1e-6


def test_two_agvs_queueing_for_one_corridor_by_hand():
    # A (0,0) -> (0,3) and B (1,0) -> pickup (0,1) -> (0,2), on a 2x4 floor, 4-connected.
    s = tiny_scenario(
        "....\n....",
        [("A", (0, 0)), ("B", (1, 0))],
        [
            dict(id="J", dropoff=(0, 3), agv="A"),
            dict(id="K", pickup=(0, 1), dropoff=(0, 2), agv="B"),
        ],
        connectivity=4,
    )
    r = simulate(s)
    lb = lower_bounds(s, r.events, r.metrics["end_time"])
    # J: 3 moves from (0,0); K: 2 moves to (0,1), 1 more to (0,2).
    assert lb["tasks"]["J"]["bound"] == 3.0 and lb["tasks"]["K"]["bound"] == 3.0
    assert (lb["soc_lb"], lb["makespan_lb"]) == (6.0, 3.0)
    done = {e.task: e.t for e in r.events if e.event == "completed"}
    assert lb["soc"] == done["J"] + done["K"]
    assert lb["total_delay"] == (done["J"] - 3.0) + (done["K"] - 3.0)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_workshops(), st.booleans())
def test_lower_bounds_are_never_above_the_achieved_values(scenario, at_zero):
    if at_zero:
        scenario = dataclasses.replace(
            scenario, tasks=tuple(dataclasses.replace(t, release=0.0) for t in scenario.tasks)
        )
    r = simulate(scenario)
    lb = lower_bounds(scenario, r.events, r.metrics["end_time"])
    for row in lb["tasks"].values():
        assert row["service"] is None or row["bound"] <= row["service"] + EPS
        assert row["delay"] is None or row["delay"] >= -EPS
    assert lb["total_delay"] >= -EPS
    if at_zero:
        assert lb["soc_lb"] <= lb["soc"] + EPS
        assert lb["makespan_lb"] <= r.metrics["makespan"] + EPS
    elif any(t.release for t in scenario.tasks):
        assert lb["soc_lb"] is None and lb["soc_gap"] is None
