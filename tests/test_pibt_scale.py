"""PIBT's compiled step at scale: the same moves as NumPy's tie-breaking, tables shared and dropped.

The step runs on flat arrays and draws its tie-breaking words itself; these tests pin that it
draws them as ``Generator.shuffle`` would, that a step which runs out of words is taken again
with the same outcome, and that the distance tables stay exact when unused ones are dropped.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workshop_sim.core.errors import UserError
from workshop_sim.core.grid import GridMap
from workshop_sim.planning.distances import GoalDistances
from workshop_sim.policies.pibt import planner
from workshop_sim.policies.pibt.planner import Pibt
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import move_lines
from workshop_sim.scenario.load import load_scenario_text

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


def test_unused_tables_are_dropped_between_steps_and_rebuilt_exactly(monkeypatch):
    monkeypatch.setattr(planner, "TABLES_KEPT", 1)
    grid = GridMap.from_text("....\n.#..\n....", connectivity=4)
    distances = GoalDistances.on_grid(grid)
    p = Pibt(grid, [(0, 0), (2, 3)], [(0, 0), (2, 3)], distances=distances)
    for goal in [(0, 3), (2, 0), (1, 2), (0, 1), (2, 2), (0, 3), (1, 0), (0, 0)]:
        p.step([0])
        p.set_goal(0, goal)
        assert len(p._row) <= 5  # twice the agents, and the new goal's
        assert p.distance(0) == distances.between((0, 0), goal)
        assert p.distance(1) == 0


def test_a_guided_agent_goes_round_the_closed_cells_until_its_next_goal():
    grid = GridMap.from_text("...\n...", connectivity=4)
    p = Pibt(grid, [(0, 0)], [(0, 2)], following=False)
    around = p.table((0, 2), [(0, 1)])
    assert around.tolist() == [4, planner.FAR, 0, 3, 2, 1]
    p.guide(0, around)
    assert [p.step() for _ in range(4)] == [[(1, 0)], [(1, 1)], [(1, 2)], [(0, 2)]]
    p.set_goal(0, (0, 0))
    assert p._guided == {} and p.distance(0) == 2


def test_highways_make_a_move_against_them_cost_more():
    # Row 0 runs east, row 1 west; column 4 runs south, column 1 north.  Westwards along row
    # 0 costs 10 a move, so from (0, 4) the way to (0, 0) drops to row 1 and comes back up.
    grid = GridMap.from_text(".....\n.....", connectivity=4)
    p = Pibt(grid, [(0, 4)], [(0, 0)], following=False, highways=10)
    index = p.distances.index
    assert p.table((0, 0))[index[(0, 4)]] == 1 + 3 + 1 + 10
    assert p.table((0, 4))[index[(0, 0)]] == 4
    cells = [p.step()[0] for _ in range(6)]
    assert cells[0] == (1, 4) and cells[-1] == (0, 0)
    assert Pibt(grid, [(0, 4)], [(0, 0)]).distance(0) == 4


HIGHWAYS = """
name: highways
map:
  connectivity: 4
  grid: |
    .....
    .....
agvs: [{id: A, start: [0, 4]}]
tasks: [{id: J, dropoff: [0, 0], agv: A}]
coordination: {policy: pibt, pibt: {weights: highways}}
"""


def test_a_scenario_asks_for_highways_under_the_pibt_key():
    # Row 0 runs east, so A goes west along row 1 and comes up at column 1 (north there).
    scenario = load_scenario_text(HIGHWAYS)
    result = simulate(scenario)
    assert move_lines(result) == [
        "A 0,4->1,4 0-1",
        "A 1,4->1,3 1-2",
        "A 1,3->1,2 2-3",
        "A 1,2->1,1 3-4",
        "A 1,1->0,1 4-5",
        "A 0,1->0,0 5-6",
    ]
    shortest = simulate(load_scenario_text(HIGHWAYS.replace("highways}}", "length}}")))
    assert move_lines(shortest)[0] == "A 0,4->0,3 0-1"
    expected = "<string>:10:46: coordination.pibt.weights: input should be 'length' or 'highways'"
    with pytest.raises(UserError, match=re.escape(expected)):
        load_scenario_text(HIGHWAYS.replace("highways}}", "lanes}}"))
