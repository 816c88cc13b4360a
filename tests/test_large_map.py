"""Large maps: the graph built as it is read equals the eager one, its arrays equal the
graph's, and ``validate`` and an A* run on a moderate map build no networkx graph."""

import dataclasses

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workshop_sim.core.errors import UserError
from workshop_sim.core.grid import GridMap
from workshop_sim.core.grid_graph import lazy_graph, untouched_grid
from workshop_sim.core.traffic import DIRECTIONS
from workshop_sim.io.movingai import MapFormatError, read_map
from workshop_sim.planning.graph_arrays import GraphArrays, graph_arrays
from workshop_sim.run import simulation
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import event_lines, move_lines, random_workshops
from workshop_sim.scenario.load import load_scenario_text
from workshop_sim.scenario.model import CoordinationSpec
from workshop_sim.scenario.traffic_checks import DirectedReach


@st.composite
def grids(draw):
    """Small grids with blocked cells, either connectivity, corner cutting or not, and
    one-way cells (one or two random directions each) on some of them."""
    rows = draw(st.integers(1, 6))
    cols = draw(st.integers(1, 6))
    blocked = np.array(
        draw(st.lists(st.booleans(), min_size=rows * cols, max_size=rows * cols)), dtype=bool
    ).reshape(rows, cols)
    free = [(r, c) for r in range(rows) for c in range(cols) if not blocked[r, c]]
    directions = {}
    if free and draw(st.booleans()):
        for cell in draw(st.lists(st.sampled_from(free), max_size=4, unique=True)):
            dirs = draw(st.lists(st.sampled_from(DIRECTIONS), min_size=1, max_size=2))
            directions[cell] = dirs
    return GridMap(
        blocked,
        connectivity=draw(st.sampled_from([4, 8])),
        corner_cutting=draw(st.booleans()),
        directions=directions,
    )


@settings(max_examples=150, deadline=None)
@given(grids())
def test_lazy_graph_is_the_eager_graph(grid):
    eager, lazy = grid.to_graph(), lazy_graph(grid)
    assert lazy.is_directed() == eager.is_directed()
    assert list(lazy.graph.items()) == list(eager.graph.items())
    assert list(lazy.nodes) == list(eager.nodes)
    assert lazy.number_of_edges() == eager.number_of_edges()
    for u in eager.nodes:
        # Same neighbours in the same order, same attributes (orders decide tie-breaks).
        assert list(lazy.adj[u].items()) == list(eager.adj[u].items())
        if eager.is_directed():
            assert list(lazy.pred[u].items()) == list(eager.pred[u].items())
    assert list(lazy.edges(data=True)) == list(eager.edges(data=True))
    for u, v in lazy.edges():  # one attribute dict per edge (per arc when directed)
        assert (lazy.pred[v][u] if lazy.is_directed() else lazy.adj[v][u]) is lazy.adj[u][v]
    for outside in [(-1, 0), grid.shape, (0.5, 0), "ab", None, [0, 0], (0, 0, 0)]:
        assert (outside in lazy) == (outside in eager)


@settings(max_examples=150, deadline=None)
@given(grids())
def test_arrays_from_the_grid_are_the_graphs_arrays(grid):
    eager = GraphArrays(grid.to_graph())
    lazy = graph_arrays(lazy_graph(grid))
    assert untouched_grid(lazy.graph) is not None  # numbered without reading the graph
    for name in ("n", "size", "directed", "cells", "index", "edges", "edge_id", "segments"):
        assert getattr(lazy, name) == getattr(eager, name), name
    for name in ("nbr", "nbr_edge", "tails", "heads", "arc_edge", "_code", "_slots"):
        mine, theirs = getattr(lazy, name), getattr(eager, name)
        assert mine.dtype == theirs.dtype and np.array_equal(mine, theirs), name
    for mine, theirs in zip(lazy.into, eager.into, strict=True):
        assert np.array_equal(mine, theirs)
    assert np.array_equal(lazy.lengths, eager.lengths)  # bit for bit
    assert np.array_equal(lazy.read("length"), eager.read("length"))
    assert lazy.incident == eager.incident
    assert lazy.matches(lazy.graph)


@settings(max_examples=100, deadline=None)
@given(grids())
def test_directed_reach_matches_networkx(grid):
    graph = grid.to_graph()
    reach = DirectedReach(grid)
    cells = list(graph.nodes)
    for a in cells[:4]:
        closure = sorted(nx.descendants(graph, a) | {a})
        assert reach.closure(a) == closure
        assert all(reach.reaches(a, b) == (b in closure) for b in cells)


def test_a_change_of_structure_builds_the_whole_graph():
    grid = GridMap.from_text("...\n.#.")
    lazy = lazy_graph(grid)
    arrays = graph_arrays(lazy)
    lazy.edges[(0, 0), (0, 1)]["w"] = 2.0  # an attribute: still the grid's structure
    assert graph_arrays(lazy) is arrays
    lazy.remove_edge((0, 0), (0, 1))
    assert untouched_grid(lazy) is None and type(lazy._adj) is dict
    again = graph_arrays(lazy)
    assert again is not arrays and again.size == arrays.size - 1
    assert lazy.edges[(0, 1), (0, 2)] == {"length": 1.0}


def test_a_written_length_is_read_from_the_graph():
    lazy = lazy_graph(GridMap.from_text("..."))
    lazy.edges[(0, 0), (0, 1)]["length"] = 5.0
    assert graph_arrays(lazy).read("length").tolist() == [5.0, 1.0]


def _open_map(rows, cols, lanes=""):
    return (
        f"name: open\nseed: 1\n"
        f"map: {{random: {{rows: {rows}, cols: {cols}, obstacle_density: 0.0}}}}\n"
        f"agvs:\n  - {{id: A1, start: [0, 0]}}\n  - {{id: A2, start: [{rows - 1}, 0]}}\n"
        f"tasks:\n  - {{id: J1, pickup: [2, 2], dropoff: [{rows - 3}, {cols - 3}]}}\n"
        f"  - {{id: J2, pickup: [{rows - 3}, 2], dropoff: [2, {cols - 3}]}}\n"
        f"planner: {{algorithm: astar}}\ncoordination: {{policy: none}}\n{lanes}"
    )


@pytest.fixture
def no_eager_graph(monkeypatch):
    def refuse(self):
        raise AssertionError("the whole networkx graph was built")

    monkeypatch.setattr(GridMap, "to_graph", refuse)
    monkeypatch.setattr(GraphArrays, "__init__", refuse)


def test_validate_a_1000x1000_map_builds_no_graph(no_eager_graph):
    scenario = load_scenario_text(_open_map(1000, 1000))
    assert scenario.grid.shape == (1000, 1000)  # the largest map (limits.MAX_CELLS)
    lanes = "lanes:\n  - {from: [150, 0], to: [150, 299]}\n  - {from: [151, 299], to: [151, 0]}\n"
    assert load_scenario_text(_open_map(300, 300, lanes)).grid.directed


def test_an_astar_run_on_a_300x300_map_builds_no_graph(no_eager_graph):
    result = simulate(load_scenario_text(_open_map(300, 300)))
    metrics = result.metrics
    assert metrics["tasks_completed"] == 2
    # From (0, 0) by (2, 2) to (297, 297): 297 diagonal steps.
    assert metrics["lower_bounds"]["tasks"]["J1"]["bound"] == pytest.approx(297 * 2**0.5)


def _map_file(tmp_path, rows, height=None, width=None):
    height = len(rows) if height is None else height
    width = len(rows[0]) if width is None else width
    path = tmp_path / "m.map"
    path.write_text(f"type octile\nheight {height}\nwidth {width}\nmap\n" + "\n".join(rows) + "\n")
    return path


def test_a_1000x1000_map_file_reads_whole(tmp_path):
    rows = ["." * 1000] * 999 + ["." * 999 + "@"]
    grid = read_map(_map_file(tmp_path, rows))
    assert grid.shape == (1000, 1000) and grid.blocked.sum() == 1 and grid.blocked[999, 999]


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        (["..x", "...", ".."], "m.map:5:3: unknown terrain 'x'"),  # the first problem read
        (["...", "..", "x.."], "m.map:6: row has 2 cells, but the header says width 3"),
        (["...", ".é."], "m.map:6:2: unknown terrain 'é'"),
    ],
)
def test_a_map_file_reports_its_first_problem(tmp_path, rows, message):
    with pytest.raises(MapFormatError, match=message):
        read_map(_map_file(tmp_path, rows, width=3))


def _eager(grid):
    return grid.to_graph()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_workshops(), st.sampled_from(["none", "load-balancing", "reservation", "pibt"]))
def test_a_run_on_the_lazy_graph_is_the_run_on_the_eager_graph(scenario, policy):
    if policy == "pibt" and scenario.grid.connectivity != 4:
        policy = "none"  # pibt moves on 4-connected maps only
    scenario = dataclasses.replace(scenario, coordination=CoordinationSpec(policy))
    lazy = simulate(scenario)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(simulation, "lazy_graph", _eager)
        eager = simulate(scenario)
    assert move_lines(lazy) == move_lines(eager)
    assert event_lines(lazy) == event_lines(eager)
    assert lazy.metrics == eager.metrics


_ZONE = "zones: [{name: S, cells: [[1, 1]], speed_limit: 0.5}]\n"


@pytest.mark.parametrize(
    ("change", "where", "reader"),
    [
        (("policy: none", "policy: reservation"), "coordination.policy", "policy reservation"),
        (("astar}", "astar-networkx}"), "planner.algorithm", "planner astar-networkx"),
        (("none}\n", "none}\n" + _ZONE), "zones.0.speed_limit", "a speed zone"),
    ],
)
def test_what_reads_the_whole_graph_is_refused_a_large_map(change, where, reader):
    text = _open_map(300, 300).replace(*change)
    with pytest.raises(UserError) as refused:
        load_scenario_text(text, "s.yaml")
    (line,) = str(refused.value).splitlines()
    assert f": {where}: {reader}" in line
    assert line.endswith(
        "reads the whole road network: at most 65536 map cells, this 300x300 map has 90000 "
        "(a documented limit, see docs/scenarios.md)"
    )
    assert load_scenario_text(_open_map(256, 256).replace(*change))  # at the limit
