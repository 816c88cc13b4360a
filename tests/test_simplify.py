import pytest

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
