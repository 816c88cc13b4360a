"""SIPP over (cell, heading): the heading-aware heuristic keeps every schedule the earliest.

With a turn time the search's heuristic is the table of least lengths plus turn penalties
over ``(cell, heading)`` (:meth:`GoalDistances.with_turns`).  On an empty table the earliest
arrival is that table's entry itself; with other AGVs booked it is what a search without any
heuristic (uniform cost, earliest first) finds.
"""

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.test_planner_properties import grid_and_ends
from workshop_sim.core.grid import GridMap
from workshop_sim.planning.turns import turn_penalty
from workshop_sim.policies.reservation.reservation_table import ReservationTable
from workshop_sim.policies.reservation.sipp import (
    Motion,
    Roads,
    Target,
    _search,
    plan_schedule,
)
from workshop_sim.vehicle.model import VehicleModel

turn_times = st.sampled_from([1.0, 2.07])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=grid_and_ends(), heading=st.integers(0, 7), turn_time=turn_times)
def test_alone_the_earliest_arrival_is_the_table_over_headings(case, heading, turn_time):
    grid, start, goal = case
    roads = Roads(grid.to_graph())
    model = VehicleModel(turn_time=turn_time)
    motion = Motion(model, heading)
    s = plan_schedule(ReservationTable(), roads, "A", start, 0.0, [goal], motion=motion)
    table = roads.distances.with_turns(goal, turn_penalty(model, 1.0))
    exact = table[9 * roads.distances.index[start] + heading]
    if s is None:
        assert exact == math.inf
    else:
        assert s.t_end == pytest.approx(exact)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    case=grid_and_ends(),
    other=grid_and_ends(),
    heading=st.integers(0, 7),
    turn_time=turn_times,
)
def test_with_traffic_the_heuristic_changes_no_arrival(case, other, heading, turn_time):
    grid, start, goal = case
    _, b_start, b_goal = other
    roads = Roads(grid.to_graph())
    motion = Motion(VehicleModel(turn_time=turn_time), heading)
    table = ReservationTable()
    free = [c for c in (b_start, b_goal) if c in roads.adjacent and c not in (start, goal)]
    if len(free) == 2:
        b = plan_schedule(table, roads, "B", free[0], 0.0, [free[1]], motion=motion)
        if b is not None:
            table.reserve("B", b, since=0.0)
    found = plan_schedule(table, roads, "A", start, 0.0, [goal], motion=motion)
    plain = _search(
        table,
        roads,
        "A",
        start,
        0.0,
        1.0,
        Target(lambda cell, leg, hi: cell == goal and hi == math.inf),
        motion=motion,
    )
    if plain is None:
        assert found is None
    else:
        assert found is not None
        assert found.t_end == pytest.approx(plain[0].t_end)


def test_a_turn_ahead_is_foreseen():
    # Facing east with the goal behind: the table says two quarter turns and three moves.
    grid = GridMap.from_text("....", connectivity=4)
    roads = Roads(grid.to_graph())
    motion = Motion(VehicleModel(turn_time=1.0), heading=2)
    s = plan_schedule(ReservationTable(), roads, "A", (0, 3), 0.0, [(0, 0)], motion=motion)
    assert [(m.dst, m.t_depart, m.t_arrive) for m in s.moves] == [
        ((0, 2), 2.0, 3.0),
        ((0, 1), 3.0, 4.0),
        ((0, 0), 4.0, 5.0),
    ]
