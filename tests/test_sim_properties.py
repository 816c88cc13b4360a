"""Properties of random small workshops: every run terminates, is collision-free,
completes its tasks, and is deterministic."""

from __future__ import annotations

import networkx as nx
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workshop_sim.check import check_trace
from workshop_sim.grid import GridMap
from workshop_sim.scenario.model import AgvSpec, Scenario, SimulationSpec, TaskSpec
from workshop_sim.sim import simulate


@st.composite
def workshops(draw):
    """A small open floor (few obstacles, so every instance is solvable) with 1-4 AGVs."""
    rows = draw(st.integers(4, 7))
    cols = draw(st.integers(4, 7))
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    blocked = draw(st.sets(st.sampled_from(cells), max_size=rows * cols // 6))
    connectivity = draw(st.sampled_from([4, 8]))
    text = "\n".join(
        "".join("#" if (r, c) in blocked else "." for c in range(cols)) for r in range(rows)
    )
    grid = GridMap.from_text(text, connectivity=connectivity)
    free = sorted(max(nx.connected_components(grid.to_graph()), key=len))
    n_agvs = draw(st.integers(1, max(1, min(4, len(free) // 4))))
    starts = draw(st.lists(st.sampled_from(free), min_size=n_agvs, max_size=n_agvs, unique=True))
    agvs = tuple(AgvSpec(f"A{i}", s) for i, s in enumerate(starts))
    n_tasks = draw(st.integers(1, 5))
    tasks = []
    for j in range(n_tasks):
        tasks.append(
            TaskSpec(
                f"J{j}",
                dropoff=draw(st.sampled_from(free)),
                pickup=draw(st.none() | st.sampled_from(free)),
                priority=draw(st.integers(0, 2)),
                release=float(draw(st.integers(0, 6))),
                agv=draw(st.none() | st.sampled_from([a.id for a in agvs])),
            )
        )
    return Scenario(
        "random",
        grid,
        agvs,
        tuple(tasks),
        seed=draw(st.integers(0, 2**16)),
        simulation=SimulationSpec(until=400.0, replan_after=draw(st.sampled_from([1.0, 3.0]))),
    )


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(workshops())
def test_random_workshops_terminate_clean_and_complete(scenario):
    result = simulate(scenario)
    starts = {a.id: a.start for a in scenario.agvs}
    assert check_trace(result.moves, scenario.grid, starts) == []
    assert result.metrics["unfinished_tasks"] == []
    assert result.metrics["end_time"] < scenario.simulation.until
    completed = [e.task for e in result.events if e.event == "completed"]
    assert sorted(completed) == sorted(t.id for t in scenario.tasks)


@settings(max_examples=15, deadline=None)
@given(workshops())
def test_same_seed_same_trace(scenario):
    a, b = simulate(scenario), simulate(scenario)
    assert a.moves == b.moves and a.events == b.events and a.metrics == b.metrics
