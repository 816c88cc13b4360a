import pytest

from workshop_sim.core.grid import GridMap
from workshop_sim.io.movingai import read_map, read_scen
from workshop_sim.planning import (
    DETERMINISTIC_PLANNERS,
    array_search,
    get_planner,
    path_length,
    path_problems,
    plan,
)
from workshop_sim.planning.grid_search import fast_astar, grid_search_for


@pytest.mark.parametrize("planner", ["astar", "astar-networkx"])
def test_astar_matches_every_benchmark_row(data_dir, planner):
    graph = read_map(data_dir / "random-32-32-10.map").to_graph()
    rows = read_scen(data_dir / "random-32-32-10-random-1.scen")
    mismatches = []
    for row in rows:
        result = plan(graph, row.start, row.goal, planner=planner)
        assert result.planner == planner
        assert result.success and not path_problems(graph, result.path)
        if abs(result.length - row.optimal_length) > 1e-6:
            mismatches.append((row, result.length))
    assert mismatches == []
    assert len(rows) == 461


def test_astar_is_the_array_search_and_the_networkx_search_has_its_own_name():
    graph = GridMap.from_text("...\n.#.\n...").to_graph()
    assert array_search("astar", graph) is grid_search_for(graph)
    assert array_search("astar-networkx", graph) is None
    assert get_planner("astar") is fast_astar
    fast, reference = (plan(graph, (0, 0), (2, 2), p) for p in ("astar", "astar-networkx"))
    assert fast.length == reference.length == 4.0
    assert {"astar", "astar-networkx"} <= DETERMINISTIC_PLANNERS


@pytest.mark.parametrize("planner", ["astar", "astar-networkx"])
def test_astar_stays_optimal_under_rewritten_weights(planner):
    grid = GridMap.from_text("....\n....\n....")
    graph = grid.to_graph()
    for u, v, d in graph.edges(data=True):
        d["balanced_length"] = d["length"] * (3.0 if u[0] == 1 or v[0] == 1 else 1.0)
    r = plan(graph, (0, 0), (2, 3), planner, weight="balanced_length")
    import networkx as nx

    best = nx.dijkstra_path_length(graph, (0, 0), (2, 3), weight="balanced_length")
    assert r.length == pytest.approx(best)
    assert r.length == pytest.approx(path_length(graph, r.path, "balanced_length"))


def test_astar_accepts_a_callable_weight():
    graph = GridMap.from_text("...\n...").to_graph()
    r = plan(graph, (0, 0), (0, 2), weight=lambda u, v, d: None if v == (0, 1) else d["length"])
    assert (0, 1) not in r.path and r.success


def test_unreachable_goal_fails_cleanly():
    graph = GridMap.from_text("..#..").to_graph()
    r = plan(graph, (0, 0), (0, 4))
    assert not r.success and r.path == []
