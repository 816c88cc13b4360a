import importlib.util
import math
import sys
from pathlib import Path
from unittest import mock

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workshop_sim.core.grid import GridMap, random_grid
from workshop_sim.core.seeding import derive_rng
from workshop_sim.io.movingai import read_map
from workshop_sim.planning import PLANNERS, aco, aco_kernels, path_length, path_problems, plan
from workshop_sim.planning.aco import VARIANTS, ColonyTables, _convergence, colony
from workshop_sim.planning.rho import rho_schedule, rho_values

ACO = [name for name in PLANNERS if name.startswith("aco")]
SMALL = {"ants": 20, "iterations": 25}


@pytest.fixture(scope="module")
def small_map(data_dir=None):
    from pathlib import Path

    return read_map(Path(__file__).parent / "data" / "random-8-8-20.map").to_graph()


@pytest.mark.parametrize("planner", ACO)
def test_every_variant_reaches_the_optimum_on_a_small_map(small_map, planner):
    start, goal = (0, 0), (7, 7)
    best = nx.dijkstra_path_length(small_map, start, goal, weight="length")
    r = plan(small_map, start, goal, planner, rng=derive_rng(1, planner), **SMALL)
    assert r.success and not path_problems(small_map, r.path)
    assert r.path[0] == start and r.path[-1] == goal
    assert r.length == pytest.approx(best)
    assert r.length == pytest.approx(path_length(small_map, r.path))
    assert len(r.history) == SMALL["iterations"]


@pytest.mark.parametrize("planner", ACO)
def test_same_seed_same_result(small_map, planner):
    runs = [
        plan(small_map, (0, 0), (7, 7), planner, rng=derive_rng(5, "x"), ants=8, iterations=6)
        for _ in range(2)
    ]
    for r in runs:
        r.stats.pop("ms_per_iteration")
    assert runs[0] == runs[1]


def test_default_rng_is_seeded(small_map):
    a = plan(small_map, (0, 0), (7, 7), "aco", ants=5, iterations=3)
    b = plan(small_map, (0, 0), (7, 7), "aco", ants=5, iterations=3)
    assert a.path == b.path and a.history == b.history


def test_variants_are_one_colony_configured_differently():
    assert {n: (v.simplify, v.double_step, v.schedule) for n, v in VARIANTS.items()} == {
        "aco": (False, False, "constant"),
        "aco-simplify": (True, False, "constant"),
        "aco-step": (False, True, "constant"),
        "aco-adaptive": (False, False, "falling"),
        "aco-improved": (True, True, "falling"),
    }
    graph = GridMap(np.zeros((6, 6), dtype=bool)).to_graph()
    stats = {
        name: plan(graph, (0, 0), (5, 3), name, rng=derive_rng(0), ants=4, iterations=3).stats
        for name in ACO
    }
    assert stats["aco"]["double_steps"] == 0 and stats["aco-step"]["double_steps"] > 0
    assert stats["aco"]["rho_history"] == [0.4] * 3
    assert stats["aco-adaptive"]["rho_history"] == rho_values(rho_schedule("falling"), 3)


def test_rho_schedule_can_be_overridden():
    graph = GridMap(np.zeros((3, 3), dtype=bool)).to_graph()
    r = plan(graph, (0, 0), (2, 2), "aco-improved", ants=2, iterations=4, rho_schedule="constant")
    assert r.stats["rho_history"] == [0.4] * 4
    r = plan(graph, (0, 0), (2, 2), "aco", ants=2, iterations=4, rho_schedule="literal")
    assert r.stats["rho_history"] == rho_values(rho_schedule("literal"), 4)


def test_double_step_moves_twice_along_a_straight_corridor():
    corridor = GridMap(np.zeros((1, 7), dtype=bool)).to_graph()
    r = plan(
        corridor, (0, 0), (0, 6), "aco-step", rng=derive_rng(0), ants=1, iterations=1,
        step_guard="paper",
    )  # fmt: skip
    # Steps 0->1 (+2), 2->3 (+4), 4->5 (+6): three single steps, each followed by a double step.
    assert r.stats["double_steps"] == 3
    assert r.path == [(0, c) for c in range(7)]


def test_double_step_respects_the_corner_rule():
    # From (1, 0) the diagonal move to (0, 1) is legal, the one beyond to (-1, 2) is off the map;
    # on the second row the far cell would cut a blocked corner, so the ant must not jump there.
    grid = GridMap.from_text("....\n.#..\n....")
    graph = grid.to_graph()
    for seed in range(10):
        r = plan(graph, (2, 0), (0, 3), "aco-step", rng=derive_rng(seed), ants=5, iterations=3)
        assert not path_problems(graph, r.path)


def test_stuck_ants_die_and_deposit_nothing():
    # A dead-end pocket to the right of the start lures greedy ants away from the goal.
    grid = GridMap.from_text(
        """
        ..........
        .########.
        ........#.
        #########.
        """
    )
    graph = grid.to_graph()
    r = plan(graph, (2, 3), (3, 9), "aco", rng=derive_rng(3), ants=10, iterations=10)
    assert r.success and not path_problems(graph, r.path)
    assert r.stats["dead_ants"] > 0
    assert r.stats["dead_ants"] + r.stats["ants_arrived"] == 100


def test_an_unreachable_goal_kills_every_ant_without_breaking():
    graph = GridMap.from_text("..#..").to_graph()
    r = colony(graph, (0, 0), (0, 4), "aco-improved", ants=6, iterations=4)
    assert not r.success and r.path == [] and math.isinf(r.length)
    assert r.history == [math.inf] * 4
    assert r.stats["dead_ants"] == 24 and r.stats["ants_arrived"] == 0
    assert r.stats["convergence_iteration_first_best"] is None


def test_start_equals_goal():
    graph = GridMap(np.zeros((2, 2), dtype=bool)).to_graph()
    r = plan(graph, (1, 1), (1, 1), "aco-improved")
    assert r.success and r.path == [(1, 1)] and r.length == 0.0


def test_missing_cells_fail_cleanly():
    graph = GridMap.from_text("..#").to_graph()
    assert not plan(graph, (0, 0), (0, 2), "aco").success


def test_rewritten_weights_steer_the_ants():
    # Three parallel lanes; the middle (straight) lane is made expensive.
    graph = GridMap(np.zeros((3, 8), dtype=bool)).to_graph()
    for u, v, data in graph.edges(data=True):
        data["balanced_length"] = data["length"] * (6.0 if u[0] == 1 or v[0] == 1 else 1.0)
    start, goal = (1, 0), (1, 7)
    plain = plan(graph, start, goal, "aco-simplify", rng=derive_rng(2), **SMALL)
    # A weak heuristic (beta = 1) lets the pheromone, i.e. the weights, decide.
    steered = plan(
        graph, start, goal, "aco-simplify", "balanced_length", rng=derive_rng(2), beta=1, **SMALL
    )
    assert plain.path == [(1, c) for c in range(8)]
    assert sum(1 for r, _ in steered.path if r == 1) == 2  # only start and goal
    assert steered.length == pytest.approx(path_length(graph, steered.path, "balanced_length"))
    assert steered.length < path_length(graph, plain.path, "balanced_length")


def test_a_callable_weight_can_hide_segments():
    graph = GridMap(np.zeros((2, 3), dtype=bool)).to_graph()

    def weight(u, v, data):
        return None if (0, 1) in (u, v) else data["length"]

    r = plan(graph, (0, 0), (0, 2), "aco-improved", weight=weight, ants=5, iterations=5)
    assert r.success and (0, 1) not in r.path
    assert r.length == pytest.approx(path_length(graph, r.path, weight))


def test_tables_share_one_edge_id_per_segment():
    graph = GridMap.from_text("...\n.#.").to_graph()
    t = ColonyTables.build(graph, (1, 2))
    assert t.n == graph.number_of_nodes() and t.n_edges == graph.number_of_edges()
    for (a, b), (e, w) in t.segments.items():
        assert t.segments[(b, a)] == (e, w)
        assert w == graph.edges[a, b]["length"]
    assert t.eta[t.index[(1, 2)]] > t.eta[t.index[(0, 2)]] == pytest.approx(1.0)
    assert t.eta[t.n] == 0.0


def test_convergence_definitions():
    assert _convergence([math.inf, 9.0, 8.0, 8.0, 8.5, 8.5]) == (3, 5)
    assert _convergence([7.0, 7.0, 7.0]) == (1, 1)
    assert _convergence([9.0, 7.0, 9.0, 7.0]) == (2, 4)
    assert _convergence([math.inf] * 3) == (None, None)


def test_final_path_is_the_best_of_the_run(small_map):
    r = plan(small_map, (0, 0), (7, 7), "aco", rng=derive_rng(9), ants=3, iterations=15)
    assert r.length == pytest.approx(min(r.history))
    first = r.stats["convergence_iteration_first_best"]
    assert r.history[first - 1] == pytest.approx(r.length)
    assert all(h > r.length + 1e-9 for h in r.history[: first - 1])


@pytest.mark.parametrize(
    "params", [{"ants": 0}, {"iterations": 0}, {"tau0": 0.0}, {"rho_schedule": "up"}]
)
def test_bad_parameters_raise(params):
    graph = GridMap(np.zeros((2, 2), dtype=bool)).to_graph()
    with pytest.raises(ValueError):
        plan(graph, (0, 0), (1, 1), "aco", **params)


# Results of the literal Algorithm 1 computed before the step guards existed (commit cad687e) on
# the benchmark's maps: ``step_guard="paper"`` must keep reproducing them bit for bit.
BENCH_START, BENCH_GOAL = (17, 2), (2, 16)
PINNED_PAPER = {
    (0, "aco-improved"): (
        30.899494936611667,
        292,
        61014,
        "17,2 17,3 17,4 16,5 16,6 16,7 16,8 15,8 14,9 14,10 13,10 13,11 13,12 13,13 12,14 11,14 "
        "10,15 10,16 10,17 9,18 9,19 8,19 7,19 6,18 5,18 4,18 3,17 3,16 2,16",
    ),
    (1, "aco-improved"): (
        25.48528137423857,
        135,
        52296,
        "17,2 16,2 15,2 14,2 13,3 12,4 12,5 12,6 11,7 10,7 10,8 10,9 10,10 9,10 8,10 7,10 6,10 "
        "5,11 4,12 3,12 3,13 3,14 3,15 2,16",
    ),
    (1, "aco-step"): (
        26.656854249492383,
        558,
        51056,
        "17,2 16,2 15,2 14,2 13,2 13,3 12,3 11,3 10,3 9,3 8,3 7,4 7,5 7,6 6,6 5,6 5,7 5,8 5,9 "
        "5,10 4,11 3,12 3,13 3,14 3,15 2,16",
    ),
    # Every ant dies on this map under the literal rule: the run fails.
    (3, "aco-improved"): (math.inf, 7000, 40415, ""),
}


def _bench_graph(m):
    keep = [BENCH_START, BENCH_GOAL]
    return random_grid(20, 20, 0.3, derive_rng(0, "bench-map", m), keep_free=keep).to_graph()


@pytest.mark.parametrize("case", list(PINNED_PAPER))
def test_paper_step_guard_reproduces_the_pinned_results(case):
    m, planner = case
    length, dead, double, cells = PINNED_PAPER[case]
    r = plan(
        _bench_graph(m),
        BENCH_START,
        BENCH_GOAL,
        planner,
        rng=derive_rng(7, m, planner),
        step_guard="paper",
    )
    path = [tuple(int(x) for x in c.split(",")) for c in cells.split()]
    assert (r.path, r.length, r.success) == (path, length, bool(path))
    assert (r.stats["dead_ants"], r.stats["double_steps"]) == (dead, double)


# From the start the only move is east to (0, 1); straight on, (0, 2) is a dead end (its diagonal
# to (1, 1) cuts the blocked corner (1, 2)), so the literal double step kills every ant there.
TRAP = "...#\n#.##\n#..."


def test_literal_double_step_jumps_into_a_dead_end():
    graph = GridMap.from_text(TRAP).to_graph()
    r = plan(
        graph,
        (0, 0),
        (2, 3),
        "aco-step",
        rng=derive_rng(0),
        ants=10,
        iterations=3,
        step_guard="paper",
    )
    assert not r.success
    assert r.stats["dead_ants"] == r.stats["double_steps"] == 30


@pytest.mark.parametrize("guard", ["reinforced", "lookahead", "reinforced+lookahead"])
def test_step_guards_keep_ants_out_of_the_dead_end(guard):
    graph = GridMap.from_text(TRAP).to_graph()
    r = plan(
        graph,
        (0, 0),
        (2, 3),
        "aco-step",
        rng=derive_rng(0),
        ants=10,
        iterations=3,
        step_guard=guard,
    )
    assert r.success and not path_problems(graph, r.path)
    assert r.path == [(0, 0), (0, 1), (1, 1), (2, 1), (2, 2), (2, 3)]
    if guard == "lookahead":
        # No jump ever lands on (0, 2): the ants that die there went by a single step.
        assert r.stats["double_steps"] > 0
        assert r.stats["dead_ants"] < 30


def _one_ant_per_guard(graph, start, goal, guards):
    """One ant, one iteration of ``aco-step`` under each guard, on the same random numbers."""
    return {
        guard: plan(
            graph,
            start,
            goal,
            "aco-step",
            rng=derive_rng(0),
            ants=1,
            iterations=1,
            step_guard=guard,
        )
        for guard in guards
    }


def test_reinforced_guard_needs_pheromone_evidence():
    # Uniform pheromone in the first iteration: the paper's ">=" test passes, the strict one not.
    corridor = GridMap(np.zeros((1, 7), dtype=bool)).to_graph()
    run = _one_ant_per_guard(corridor, (0, 0), (0, 6), ("paper", "reinforced"))
    assert run["paper"].stats["double_steps"] == 3
    assert run["reinforced"].stats["double_steps"] == 0
    assert run["paper"].path == run["reinforced"].path == [(0, c) for c in range(7)]


def test_closer_guard_never_jumps_away_from_the_goal():
    # A U-shaped corridor: the ants must first walk east, away from the goal, then back west.
    # Every move has one candidate, so the walk is the same whatever the random numbers.
    graph = GridMap.from_text("......\n#####.\n......").to_graph()
    route = [(0, c) for c in range(6)] + [(1, 5)] + [(2, c) for c in range(5, -1, -1)]
    run = _one_ant_per_guard(graph, (0, 0), (2, 0), ("paper", "closer"))
    assert run["paper"].path == run["closer"].path == route
    # paper: 2 jumps east, 1 south, 2 west; closer: only the 3 that approach the goal.
    assert run["paper"].stats["double_steps"] == 5
    assert run["closer"].stats["double_steps"] == 3


@pytest.mark.parametrize("guard", ["", "paper+closer", "sideways"])
def test_unknown_step_guard_raises(guard):
    graph = GridMap(np.zeros((2, 2), dtype=bool)).to_graph()
    with pytest.raises(ValueError, match="step_guard"):
        plan(graph, (0, 0), (1, 1), "aco-step", step_guard=guard)


# The compiled colony against the interpreted one (tests/aco_oracle.py): same routes, lengths,
# histories and counts, bit for bit, so the shipped scenarios keep their golden hashes.
_oracle_spec = importlib.util.spec_from_file_location(
    "aco_oracle", Path(__file__).with_name("aco_oracle.py")
)
aco_oracle = importlib.util.module_from_spec(_oracle_spec)
sys.modules["aco_oracle"] = aco_oracle  # dataclasses look their module up by name
_oracle_spec.loader.exec_module(aco_oracle)


def _both_colonies(graph, start, goal, variant, weight, seed, **params):
    """The colony's result compiled and interpreted, without the wall-clock timing."""
    runs = []
    for search in (aco._search, aco_oracle.search):
        with mock.patch.object(aco, "_search", search):
            r = colony(graph, start, goal, variant, weight, np.random.default_rng(seed), **params)
        r.stats.pop("ms_per_iteration")
        runs.append(r)
    return runs


@st.composite
def _colony_cases(draw):
    """A random map (1-9 x 2-9 cells, 0-50 % blocked, any corner rule) with two free ends."""
    rows, cols = draw(st.integers(1, 9)), draw(st.integers(2, 9))
    ends = [(draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))) for _ in "sg"]
    grid = random_grid(
        rows, cols, draw(st.sampled_from([0.0, 0.1, 0.25, 0.5])),
        np.random.default_rng(draw(st.integers(0, 2**32 - 1))), keep_free=ends,
        connectivity=draw(st.sampled_from([4, 8])), corner_cutting=draw(st.booleans()),
        cell_size=draw(st.sampled_from([1.0, 0.5])),
    )  # fmt: skip
    return grid.to_graph(), *ends


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    case=_colony_cases(),
    variant=st.sampled_from(list(VARIANTS)),
    guard=st.sampled_from(["reinforced", "paper", "lookahead", "closer", "reinforced+lookahead"]),
    alpha=st.sampled_from([0.0, 0.5, 1.0, 1.5, 2.0]),
    beta=st.sampled_from([0.0, 1.0, 7.0]),
    ants=st.integers(1, 12),
    iterations=st.integers(1, 10),
    weighted=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_compiled_colony_is_the_interpreted_one_bit_for_bit(
    case, variant, guard, alpha, beta, ants, iterations, weighted, seed
):
    graph, start, goal = case
    weight = "length"
    if weighted:
        rng = derive_rng(seed, "weights")
        for _, _, data in graph.edges(data=True):
            data["cost"] = data["length"] * (1.0 + 3.0 * rng.random())
        weight = "cost"
    compiled, interpreted = _both_colonies(
        graph, start, goal, variant, weight, seed, ants=ants, iterations=iterations,
        alpha=alpha, beta=beta, step_guard=guard,
    )  # fmt: skip
    assert compiled == interpreted


@pytest.mark.parametrize("m", range(4))
def test_the_compiled_colony_is_the_interpreted_one_with_the_papers_parameters(m):
    graph = _bench_graph(m)
    for variant in ("aco", "aco-improved"):
        compiled, interpreted = _both_colonies(graph, BENCH_START, BENCH_GOAL, variant, "length", m)
        assert compiled == interpreted


def test_a_walk_longer_than_the_first_moves_table_grows_it():
    # A serpentine corridor of 9 x 20 cells: every ant walks about 100 steps.
    text = "\n".join(
        "." * 20 if r % 2 == 0 else ("#" * 19 + "." if r % 4 == 1 else "." + "#" * 19)
        for r in range(9)
    )
    graph = GridMap.from_text(text).to_graph()
    compiled, interpreted = _both_colonies(
        graph, (0, 0), (8, 19), "aco-improved", "length", 3, ants=4, iterations=3
    )
    assert compiled == interpreted and compiled.success
    assert len(compiled.path) > aco_kernels.FIRST_ROWS  # a row per step, at least


@settings(max_examples=200, deadline=None)
@given(
    values=st.lists(st.floats(0, 1e6, allow_nan=False), max_size=600),
    zeros=st.integers(0, 300),
    lo=st.integers(0, 5),
)
def test_pairwise_sum_adds_as_numpy_does(values, zeros, lo):
    x = np.array([0.0] * lo + values + [0.0] * zeros)
    count = len(values) + zeros
    assert aco_kernels.pairwise_sum(x, lo, count) == np.add.reduce(x[lo:])
