"""Hypothesis properties shared by every planner: valid routes with honest lengths."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workshop_sim.core.grid import GridMap
from workshop_sim.core.seeding import derive_rng
from workshop_sim.planning import DETERMINISTIC_PLANNERS, PLANNERS, path_length, path_problems, plan
from workshop_sim.planning.simplify import simplify_path


@st.composite
def grid_and_ends(draw):
    rows = draw(st.integers(2, 7))
    cols = draw(st.integers(2, 7))
    cells = draw(st.lists(st.booleans(), min_size=rows * cols, max_size=rows * cols))
    blocked = np.array(cells, dtype=bool).reshape(rows, cols)
    start = (draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1)))
    goal = (draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1)))
    blocked[start] = blocked[goal] = False
    grid = GridMap(
        blocked,
        connectivity=draw(st.sampled_from([4, 8])),
        corner_cutting=draw(st.booleans()),
        cell_size=draw(st.sampled_from([1.0, 0.5])),
    )
    return grid, start, goal


def _balanced(graph, seed):
    rng = derive_rng(seed, "weights")
    for _, _, data in graph.edges(data=True):
        data["balanced_length"] = data["length"] * (1.0 + 3.0 * rng.random())


@pytest.mark.parametrize("planner", list(PLANNERS))
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=grid_and_ends(), seed=st.integers(0, 2**16), weighted=st.booleans())
def test_every_returned_path_is_valid_and_honestly_measured(planner, case, seed, weighted):
    grid, start, goal = case
    graph = grid.to_graph()
    weight = "length"
    if weighted:
        _balanced(graph, seed)
        weight = "balanced_length"
    r = plan(graph, start, goal, planner, weight=weight, rng=derive_rng(seed), ants=6, iterations=4)
    reachable = plan(graph, start, goal, "astar").success
    if planner in DETERMINISTIC_PLANNERS:
        assert r.success == reachable
    if not r.success:
        assert r.path == []
        return
    assert reachable
    assert path_problems(graph, r.path) == []
    assert r.path[0] == start and r.path[-1] == goal
    assert r.length == pytest.approx(path_length(graph, r.path, weight))
    assert len(set(r.path)) == len(r.path)
    if planner in ("aco-simplify", "aco-improved"):
        # The returned route is already a fixpoint of Algorithm 2 under the same weight.
        assert simplify_path(graph, r.path, weight) == r.path


@settings(max_examples=60, deadline=None)
@given(case=grid_and_ends(), seed=st.integers(0, 2**16))
def test_simplification_keeps_routes_valid_and_never_longer(case, seed):
    grid, start, goal = case
    graph = grid.to_graph()
    walk = plan(graph, start, goal, "aco", rng=derive_rng(seed), ants=1, iterations=1)
    if not walk.success:
        return
    out = simplify_path(graph, walk.path)
    assert path_problems(graph, out) == []
    assert out[0] == start and out[-1] == goal
    assert path_length(graph, out) <= path_length(graph, walk.path) + 1e-9
    assert simplify_path(graph, out) == out


@pytest.mark.parametrize("planner", [p for p in PLANNERS if p not in DETERMINISTIC_PLANNERS])
@settings(max_examples=20, deadline=None)
@given(case=grid_and_ends(), seed=st.integers(0, 2**16))
def test_same_seed_same_colony(planner, case, seed):
    grid, start, goal = case
    graph = grid.to_graph()
    a, b = (
        plan(graph, start, goal, planner, rng=derive_rng(seed), ants=5, iterations=3)
        for _ in range(2)
    )
    a.stats.pop("ms_per_iteration"), b.stats.pop("ms_per_iteration")
    assert a == b


@pytest.mark.parametrize("planner", ["aco-step", "aco-improved"])
@settings(max_examples=40, deadline=None)
@given(
    case=grid_and_ends(),
    seed=st.integers(0, 2**16),
    guard=st.sampled_from(
        ["paper", "reinforced", "lookahead", "closer", "reinforced+lookahead+closer"]
    ),
)
def test_every_step_guard_gives_valid_routes(planner, case, seed, guard):
    grid, start, goal = case
    graph = grid.to_graph()
    r = plan(
        graph, start, goal, planner, rng=derive_rng(seed), ants=6, iterations=4, step_guard=guard
    )
    if not r.success:
        assert r.path == [] and r.stats["ants_arrived"] == 0
        return
    assert path_problems(graph, r.path) == []
    assert r.path[0] == start and r.path[-1] == goal
    assert r.length == pytest.approx(path_length(graph, r.path))
