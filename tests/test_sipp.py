"""SIPP on tiny maps with exact schedules, and schedules replayed through the collision check."""

from __future__ import annotations

import math

import networkx as nx
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workshop_sim.analysis.check import check_trace
from workshop_sim.core.grid import GridMap, random_grid
from workshop_sim.core.seeding import derive_rng
from workshop_sim.policies.reservation.planner import ReservationPlanner
from workshop_sim.policies.reservation.reservation_table import ReservationTable
from workshop_sim.policies.reservation.schedule import PlannedMove, Schedule
from workshop_sim.policies.reservation.sipp import Roads, plan_aside, plan_schedule

R2 = math.sqrt(2)


def rows(schedule):
    return [(m.src, m.dst, round(m.t_depart, 6), round(m.t_arrive, 6)) for m in schedule.moves]


def roads(text, **kw):
    return Roads(GridMap.from_text(text, **kw).to_graph())


def test_free_map_is_the_shortest_route():
    s = plan_schedule(ReservationTable(), roads("...\n..."), "A", (0, 0), 0.0, [(1, 2)])
    assert len(s.moves) == 2 and round(s.t_end, 9) == round(1 + R2, 9)
    assert s.planned_wait == 0.0


def test_four_connected_and_corner_rule():
    four = plan_schedule(
        ReservationTable(), roads("..\n..", connectivity=4), "A", (0, 0), 0.0, [(1, 1)]
    )
    assert [m.dst for m in four.moves] == [(0, 1), (1, 1)]
    # (0,1) is blocked: no diagonal past its corner, unless corner cutting is on.
    plain = plan_schedule(ReservationTable(), roads(".#\n.."), "A", (0, 0), 0.0, [(1, 1)])
    assert [m.dst for m in plain.moves] == [(1, 0), (1, 1)]
    cut = plan_schedule(
        ReservationTable(), roads(".#\n..", corner_cutting=True), "A", (0, 0), 0.0, [(1, 1)]
    )
    assert [m.dst for m in cut.moves] == [(1, 1)]


def crossing_table():
    """B drives west to east through the centre of a plus-shaped crossing, from 0 to 2 T."""
    table = ReservationTable()
    b = Schedule(
        (1, 0), 0.0, (PlannedMove((1, 0), (1, 1), 0.0, 1.0), PlannedMove((1, 1), (1, 2), 1.0, 2.0))
    )
    table.reserve("B", b, 0.0)
    return table


PLUS = "#.#\n...\n#.#"


def test_waits_for_a_crossing_agv():
    s = plan_schedule(crossing_table(), roads(PLUS), "A", (0, 1), 0.0, [(2, 1)])
    assert rows(s) == [((0, 1), (1, 1), 2.0, 3.0), ((1, 1), (2, 1), 3.0, 4.0)]
    assert list((c, round(t0, 6), round(t1, 6)) for c, t0, t1 in s.waits()) == [((0, 1), 0.0, 2.0)]


def test_weighted_search_stays_within_its_bound():
    table = crossing_table()
    exact = plan_schedule(table, roads(PLUS), "A", (0, 1), 0.0, [(2, 1)])
    weighted = plan_schedule(table, roads(PLUS), "A", (0, 1), 0.0, [(2, 1)], suboptimality=1.3)
    assert exact.t_end <= weighted.t_end <= 1.3 * exact.t_end


def test_pickup_then_dropoff():
    s = plan_schedule(ReservationTable(), roads("...."), "A", (0, 1), 0.0, [(0, 3), (0, 0)])
    assert [m.dst for m in s.moves] == [(0, 2), (0, 3), (0, 2), (0, 1), (0, 0)]
    assert s.reached == (2, 5)


def test_a_parked_agv_makes_the_goal_unreachable_until_it_moves():
    table = ReservationTable()
    table.park("P", (0, 2), 0.0)
    r = roads("...")
    assert plan_schedule(table, r, "A", (0, 0), 0.0, [(0, 2)]) is None
    soft = plan_schedule(table, r, "A", (0, 0), 0.0, [(0, 2)], soft_tails=True)
    assert [m.dst for m in soft.moves] == [(0, 1), (0, 2)]


def test_aside_goes_to_the_nearest_free_cell():
    r = roads("....\n#.##")
    s = plan_aside(ReservationTable(), r, "P", (0, 1), 0.0, {(0, 0), (0, 1), (0, 2), (0, 3)})
    assert rows(s) == [((0, 1), (1, 1), 0.0, 1.0)]


def test_planner_moves_a_parked_agv_off_a_corridor():
    planner = ReservationPlanner(GridMap.from_text("....\n#.##").to_graph())
    planner.add("A", (0, 0))
    planner.add("P", (0, 2))
    out = planner.plan("A", [(0, 3)], now=0.0)
    assert [(c.owner, c.reason, c.schedule.end) for c in out.asides] == [
        ("P", "aside-for-A", (1, 1))
    ]
    # P leaves (0,2) for (1,1) diagonally: A can enter (0,1) only once P has left (0,2)'s block.
    assert rows(out.schedule)[-1][1] == (0, 3)
    trace = [m for o in "AP" for c in planner.timeline[o] for m in c.schedule.as_trace(o)]
    assert check_trace(trace, planner.roads.graph.graph["grid"], {"A": (0, 0), "P": (0, 2)}) == []


def fleet_trace(planner, starts):
    return [m for o in starts for c in planner.timeline[o] for m in c.schedule.as_trace(o)]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.integers(0, 10_000), st.sampled_from([4, 8]), st.integers(2, 6), st.sampled_from([1.0, 1.3])
)
def test_every_schedule_replays_clean(seed, connectivity, agvs, w):
    """Random small workshops: every booked schedule visits its stops and the trace is clean."""
    rng = derive_rng(seed, "sipp-property")
    grid = random_grid(6, 7, 0.2, rng, connectivity=connectivity)
    graph = grid.to_graph()
    free = sorted(max(nx.connected_components(graph), key=len))
    if len(free) < agvs + 2:
        return
    picks = rng.choice(len(free), size=agvs, replace=False)
    starts = {f"A{i}": free[k] for i, k in enumerate(picks)}
    planner = ReservationPlanner(graph, max_expansions=5_000, suboptimality=w)
    for o, c in starts.items():
        planner.add(o, c)
    now = 0.0
    for _ in range(3 * agvs):
        owner = f"A{int(rng.integers(agvs))}"
        stops = [free[int(rng.integers(len(free)))] for _ in range(int(rng.integers(1, 3)))]
        out = planner.plan(owner, stops, now)
        if out.schedule is not None:
            s = out.schedule
            assert [s.cells[i] for i in s.reached] == stops
            assert s.t_start == max(now, s.t_start)
        now += float(rng.integers(0, 3))
    assert check_trace(fleet_trace(planner, starts), grid, starts) == []


def test_max_cost_gives_up_instead_of_returning_a_later_schedule():
    from workshop_sim.core.grid import GridMap
    from workshop_sim.policies.reservation.reservation_table import ReservationTable
    from workshop_sim.policies.reservation.sipp import Roads, plan_schedule

    roads = Roads(GridMap.from_text("....", connectivity=4).to_graph())
    table = ReservationTable()
    assert plan_schedule(table, roads, "A", (0, 0), 2.0, [(0, 3)], max_cost=3.0).t_end == 5.0
    assert plan_schedule(table, roads, "A", (0, 0), 2.0, [(0, 3)], max_cost=2.999) is None
