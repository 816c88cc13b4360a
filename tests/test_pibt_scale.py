"""PIBT's compiled step at scale: the same moves as NumPy's tie-breaking, tables shared and dropped.

The step runs on flat arrays and draws its tie-breaking words itself; these tests pin that it
draws them as ``Generator.shuffle`` would, that a step which runs out of words is taken again
with the same outcome, and that the distance tables stay exact when unused ones are dropped.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from workshop_sim.core.grid import GridMap
from workshop_sim.planning.distances import GoalDistances
from workshop_sim.policies.pibt import planner
from workshop_sim.policies.pibt.planner import Pibt

#: A crowded 4 x 5 floor: eight agents, a pillar in the middle.
FLOOR = GridMap.from_text(".....\n..#..\n.....\n.....", connectivity=4)
STARTS = [(0, 0), (0, 2), (0, 4), (1, 1), (2, 0), (2, 4), (3, 1), (3, 3)]
GOALS = [(3, 4), (3, 2), (3, 0), (2, 3), (0, 4), (0, 0), (0, 3), (1, 0)]


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1), st.lists(st.integers(1, 5), min_size=1, max_size=40))
def test_the_compiled_shuffle_draws_as_numpy_shuffles_a_list(seed, lengths):
    expected = np.random.default_rng(seed)
    words = planner._uint32_stream(np.random.default_rng(seed), 8 * len(lengths))
    pos = 0
    for m in lengths:
        want = list(range(m))
        expected.shuffle(want)
        got = np.arange(m, dtype=np.int64)
        pos = planner._shuffle(got, m, words, pos)
        assert pos > 0 or m == 1
        assert got.tolist() == want


def _run(steps: int = 18, **kwargs) -> list[list[tuple[int, int]]]:
    p = Pibt(FLOOR, STARTS, GOALS, following=False, seed=3, **kwargs)
    return [p.step() for _ in range(steps)]


def test_the_crowded_floor_moves_exactly_so():
    # Seed 3's tie-breaks (Generator.shuffle's of every candidate list): every agent at its
    # goal after 16 steps, and there it stays.
    configs = _run()
    assert configs[0] == [(1, 0), (0, 1), (0, 3), (1, 1), (2, 1), (2, 3), (3, 2), (3, 3)]
    assert configs[14] == [(3, 4), (3, 3), (3, 0), (2, 2), (0, 4), (0, 0), (0, 3), (1, 0)]
    assert configs[15] == configs[-1] == GOALS


def test_a_step_that_runs_out_of_draws_is_taken_again_with_the_same_moves(monkeypatch):
    expected = _run()
    # No words spare before a step and one 64-bit output an agent drawn at a time:
    # every step runs out at least once.
    monkeypatch.setattr(planner, "DRAWS_SPARE", 0)
    monkeypatch.setattr(planner, "DRAWS_MORE", 1)
    assert _run() == expected


def test_unused_tables_are_dropped_and_rebuilt_exactly(monkeypatch):
    monkeypatch.setattr(planner, "TABLES_KEPT", 1)
    grid = GridMap.from_text("....\n.#..\n....", connectivity=4)
    distances = GoalDistances.on_grid(grid)
    p = Pibt(grid, [(0, 0), (2, 3)], [(0, 0), (2, 3)], distances=distances)
    for goal in [(0, 3), (2, 0), (1, 2), (0, 1), (2, 2), (0, 3), (1, 0)]:
        p.set_goal(0, goal)
        assert p._tables.shape[0] <= 4  # twice the agents
        assert p.distance(0) == distances.between((0, 0), goal)
        assert p.distance(1) == 0
