import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workshop_sim.core.grid import GridMap
from workshop_sim.planning import path_length, path_problems
from workshop_sim.planning.simplify import graph_segment_length, simplify_cells, simplify_path

OPEN = GridMap.from_text("....\n....\n....\n....").to_graph()


def test_detour_at_45_degrees_becomes_an_orthogonal_step():
    assert simplify_path(OPEN, [(0, 0), (1, 1), (1, 0)]) == [(0, 0), (1, 0)]
    assert simplify_path(OPEN, [(0, 0), (0, 1), (1, 0)]) == [(0, 0), (1, 0)]


def test_orthogonal_corner_becomes_a_diagonal():
    assert simplify_path(OPEN, [(1, 1), (1, 2), (2, 2)]) == [(1, 1), (2, 2)]


def test_corner_rule_keeps_the_corner():
    graph = GridMap.from_text("..\n#.").to_graph()
    assert simplify_path(graph, [(0, 0), (0, 1), (1, 1)]) == [(0, 0), (0, 1), (1, 1)]
    cutting = GridMap.from_text("..\n#.", corner_cutting=True).to_graph()
    assert simplify_path(cutting, [(0, 0), (0, 1), (1, 1)]) == [(0, 0), (1, 1)]


def test_diagonal_kink_goes_through_the_free_midpoint():
    assert simplify_path(OPEN, [(0, 0), (1, 1), (2, 0)]) == [(0, 0), (1, 0), (2, 0)]


def test_diagonal_kink_stays_when_the_midpoint_is_blocked():
    graph = GridMap.from_text("..\n#.\n..", corner_cutting=True).to_graph()
    assert simplify_path(graph, [(0, 0), (1, 1), (2, 0)]) == [(0, 0), (1, 1), (2, 0)]


def test_kink_never_creates_a_loop():
    # (1, 0) starts the route; whatever fires, no cell may be visited twice.
    path = [(1, 0), (0, 0), (0, 1), (1, 1), (2, 0), (3, 0)]
    seg = graph_segment_length(OPEN)
    out = simplify_cells(path, seg)
    assert len(out) == len(set(out))
    assert not path_problems(OPEN, out)


def test_repeats_until_nothing_changes():
    staircase = [(0, 0), (0, 1), (1, 1), (1, 2), (2, 2), (2, 3), (3, 3)]
    assert simplify_path(OPEN, staircase) == [(0, 0), (1, 1), (2, 2), (3, 3)]
    zigzag = [(0, 0), (1, 1), (0, 2), (1, 3)]
    out = simplify_path(OPEN, zigzag)
    assert out == simplify_path(OPEN, out)
    assert path_length(OPEN, out) < path_length(OPEN, zigzag)


def test_a_case_fires_only_if_shorter_under_the_weight():
    graph = GridMap.from_text("...\n...").to_graph()
    graph.edges[(0, 0), (1, 1)]["cost"] = 5.0
    corner = [(0, 0), (0, 1), (1, 1)]
    assert simplify_path(graph, corner, weight="cost") == corner
    assert simplify_path(graph, corner) == [(0, 0), (1, 1)]


@pytest.mark.parametrize("path", [[(0, 0)], [(0, 0), (0, 1)], [(0, 0), (0, 1), (0, 2)]])
def test_short_and_straight_routes_are_unchanged(path):
    assert simplify_path(OPEN, path) == path


@settings(max_examples=200, deadline=None)
@given(
    rows=st.integers(2, 8),
    cols=st.integers(2, 8),
    density=st.sampled_from([0.0, 0.15, 0.3]),
    corner_cutting=st.booleans(),
    weighted=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_compiled_simplification_is_simplify_cells(
    rows, cols, density, corner_cutting, weighted, seed
):
    from workshop_sim.core.grid import OFFSETS_8, random_grid
    from workshop_sim.planning.aco import DIRECTION, ColonyTables
    from workshop_sim.planning.aco_kernels import simplify_route
    from workshop_sim.planning.simplify import case_tables

    rng = np.random.default_rng(seed)
    graph = random_grid(rows, cols, density, rng, corner_cutting=corner_cutting).to_graph()
    weight = "length"
    if weighted:
        for _, _, data in graph.edges(data=True):
            data["cost"] = data["length"] * float(rng.choice([0.5, 1.0, 3.0]))
        weight = "cost"
    cells = sorted(graph.nodes)
    if not cells:
        return
    # A random self-avoiding walk: the kind of route an ant brings back.
    walk = [cells[int(rng.integers(len(cells)))]]
    for _ in range(3 * (rows + cols)):
        options = [b for b in graph.adj[walk[-1]] if b not in walk]
        if not options:
            break
        walk.append(options[int(rng.integers(len(options)))])
    tables = ColonyTables.build(graph, walk[-1], weight)
    n = tables.n
    path = np.array([tables.index[c] for c in walk] + [0] * (n + 1 - len(walk)), dtype=np.int64)
    dirs = np.zeros(n + 1, dtype=np.int64)
    for i, (a, b) in enumerate(itertools.pairwise(walk)):
        dirs[i] = DIRECTION[(b[0] - a[0], b[1] - a[1])]
    on_path = np.zeros(n + 1, dtype=np.int64)
    kind, direction = case_tables(OFFSETS_8)
    size = simplify_route(path, dirs, len(walk), on_path, tables.nbr, tables.elen, kind, direction)
    expected = simplify_cells(walk, graph_segment_length(graph, weight))
    assert [tables.cells[i] for i in path[:size]] == expected
    assert not on_path.any()
