"""Batches of the ``reservation`` policy: planned together, refined, never double-booked."""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from workshop_sim.analysis.check import check_trace
from workshop_sim.core.grid import GridMap
from workshop_sim.mapf.instance import MapfInstance
from workshop_sim.mapf.solve import solve_instance
from workshop_sim.policies.registry import make_policy
from workshop_sim.policies.reservation.batch import Request, plan_batch
from workshop_sim.policies.reservation.planner import ReservationPlanner
from workshop_sim.policies.reservation.policy import ReservationPolicy
from workshop_sim.policies.reservation.reservation_table import CLEARANCE, ReservationTable
from workshop_sim.policies.reservation.schedule import PlannedMove, Schedule
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import event_lines, move_lines, random_workshops, tiny_scenario
from workshop_sim.scenario.model import CoordinationSpec


def _batch_planner(text, agents, connectivity=4):
    planner = ReservationPlanner(GridMap.from_text(text, connectivity=connectivity).to_graph())
    for owner, cell in agents:
        planner.add(owner, cell)
    return planner


def test_the_batch_plans_the_shorter_tour_first_and_moves_nobody_aside():
    # A's goal is where B stands; alone, A would push B aside first.  In a batch
    # B (the shorter tour) plans first and leaves; A follows it down the corridor.
    planner = _batch_planner("....", [("A", (0, 0)), ("B", (0, 2))])
    out = plan_batch(planner, [Request("A", ((0, 2),)), Request("B", ((0, 3),))], 0.0)
    assert list(out) == ["B", "A"]
    assert [o.asides for o in out.values()] == [[], []]
    assert [(m.dst, m.t_depart) for m in out["B"].schedule.moves] == [((0, 3), 0.0)]
    assert [(m.dst, round(m.t_depart, 6)) for m in out["A"].schedule.moves] == [
        ((0, 1), 0.0),
        ((0, 2), 1.0),
    ]
    assert planner.ready("A") == ((0, 2), out["A"].schedule.t_end)


def test_agvs_that_block_each_other_fall_back_to_moving_aside():
    # A and B swap the ends of a corridor with a bay: neither can go first
    # without the other moving, so the fallback moves B into the bay.
    planner = _batch_planner(".#..\n....", [("A", (1, 0)), ("B", (1, 3))])
    out = plan_batch(planner, [Request("A", ((1, 3),)), Request("B", ((1, 0),))], 0.0)
    assert [(c.owner, c.reason, c.schedule.end) for c in out["A"].asides] == [
        ("B", "aside-for-A", (0, 3))
    ]
    assert out["B"].schedule.start == (0, 3) and out["B"].schedule.end == (1, 0)


def test_the_fallback_steps_off_a_dead_end_to_let_its_parked_agv_out():
    # A1 is parked in the dead end (0, 1) behind A0, on A0's goal: A0 drives down to (3, 0),
    # A1 comes out to (2, 1), then A0 drives back in, all booked in the fallback.
    planner = _batch_planner("..#.\n.#..\n....\n....", [("A0", (0, 0)), ("A1", (0, 1))])
    out = plan_batch(planner, [Request("A0", ((0, 1),))], 0.0, refine=5)["A0"]
    assert [(c.owner, c.reason, c.schedule.end, c.schedule.t_start) for c in out.asides] == [
        ("A0", "aside-for-A1", (3, 0), 0.0),
        ("A1", "aside-for-A0", (2, 1), 0.0),
    ]
    assert out.failure == "" and out.schedule.start == (3, 0)
    assert [(m.dst, round(m.t_depart, 6)) for m in out.schedule.moves] == [
        ((2, 0), 5.0),
        ((1, 0), 6.0),
        ((0, 0), 7.0),
        ((0, 1), 8.0),
    ]


def test_withdraw_and_reinstate_leave_the_table_as_it_was():
    table = ReservationTable()
    s = Schedule(
        (0, 0),
        0.0,
        (PlannedMove((0, 0), (1, 1), 0.0, 2**0.5), PlannedMove((1, 1), (1, 2), 2**0.5, 2.5)),
    )
    table.reserve("A", s, 0.0)
    before = sorted(table)
    booking = table.withdraw("A", s, 0.0)
    assert list(table) == [] and table.tail("A") is None
    table.reinstate(booking)
    assert sorted(table) == before and table.tail("A") == ((1, 2), before[-1][2])


@st.composite
def _batches(draw):
    rows, cols = draw(st.integers(3, 5)), draw(st.integers(3, 5))
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    n = draw(st.integers(2, min(5, len(cells) // 2)))
    starts = draw(st.lists(st.sampled_from(cells), min_size=n, max_size=n, unique=True))
    goals = draw(st.lists(st.sampled_from(cells), min_size=n, max_size=n, unique=True))
    connectivity = draw(st.sampled_from([4, 8]))
    grid = GridMap.from_text("\n".join("." * cols for _ in range(rows)), connectivity=connectivity)
    return grid, starts, goals


def _batch_planned(grid, starts, goals, refine, seed):
    """A planner with one AGV per start, its batch to ``goals`` planned at 0; and the ids."""
    planner = ReservationPlanner(grid.to_graph())
    ids = [f"a{i}" for i in range(len(starts))]
    for a, s in zip(ids, starts, strict=True):
        planner.add(a, s)
    requests = [Request(a, (g,)) for a, g in zip(ids, goals, strict=True)]
    plan_batch(planner, requests, 0.0, refine, np.random.default_rng(seed))
    return planner, ids


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_batches(), st.integers(0, 2**16))
# a0 finds (0, 0) walled in by two AGVs parked on their goals: its plan fails.
@example(
    (
        GridMap.from_text("...\n...\n...", connectivity=4),
        [(2, 2), (0, 0), (0, 1), (0, 2)],
        [(0, 0), (0, 1), (1, 0), (0, 2)],
    ),
    0,
)
def test_refinement_never_raises_the_sum_and_never_double_books(case, seed):
    grid, starts, goals = case
    totals = []
    for refine in (0, 20):
        planner, ids = _batch_planned(grid, starts, goals, refine, seed)
        # The table refuses double bookings as they are made; the trace of every
        # commitment, read back, must also pass the collision check.
        moves = [m for a in ids for c in planner.timeline[a] for m in c.schedule.as_trace(a)]
        assert check_trace(moves, grid, dict(zip(ids, starts, strict=True))) == []
        # Refinement only ever re-plans AGVs of the prioritised pass (whose first
        # commitment is their task): their sum can only go down.
        # An AGV whose plan failed has no commitment at all.
        first = {a: planner.timeline[a][0] for a in ids if planner.timeline[a]}
        totals.append({a: c.schedule.t_end for a, c in first.items() if c.reason == "task"})
    unrefined, refined = totals
    if unrefined.keys() == refined.keys():
        # A re-planned schedule may start each hand-over of a cell CLEARANCE later than
        # the one it replaces (an equal sum then reads 11.000000003 against 11.0).
        slack = CLEARANCE * sum(len(c.schedule.moves) for c in first.values())
        assert sum(refined.values()) <= sum(unrefined.values()) + slack + 1e-9


def test_refinement_that_trades_equal_sums_stays_within_the_clearances():
    # Refinement trades 3 + 6 + 2 for 4 + 4 + 3: equal sums, the new bookings each a
    # CLEARANCE or two later at their hand-overs.
    grid = GridMap.from_text("\n".join("....." for _ in range(5)), connectivity=4)
    starts = [(1, 4), (2, 0), (3, 3), (4, 1), (2, 2)]
    goals = [(3, 3), (1, 4), (2, 0), (3, 4), (4, 2)]
    ends = []
    for refine in (0, 20):
        planner, ids = _batch_planned(grid, starts, goals, refine, 0)
        ends.append([round(planner.timeline[a][0].schedule.t_end, 6) for a in ids])
    assert ends == [[3.0, 1.0, 1.0, 6.0, 2.0], [4.0, 1.0, 2.0, 4.0, 3.0]]


def _refined(refine):
    return CoordinationSpec(policy="reservation", options={"refine": refine})


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_workshops())
def test_random_workshops_with_batches(scenario):
    """Terminate, complete, check clean, zero conflicts and no table miss, with batches."""
    scenario = dataclasses.replace(scenario, coordination=_refined(20))
    policy = make_policy(scenario.coordination)
    assert isinstance(policy, ReservationPolicy) and policy.refine == 20
    r = simulate(scenario, policy=policy)
    starts = {a.id: a.start for a in scenario.agvs}
    assert check_trace(r.moves, scenario.grid, starts) == []
    assert policy.misses == 0 and r.metrics["conflicts"] == 0
    assert r.metrics["unfinished_tasks"] == []


def test_a_batch_in_the_workshop_exact_log():
    # Both jobs are released at 0, so A and B are planned as one batch: B's
    # shorter tour first, and A follows it instead of pushing it aside.  Each
    # AGV logs its plan when it resumes, in assignment order.
    s = dataclasses.replace(
        tiny_scenario(
            "....",
            [("A", (0, 0)), ("B", (0, 2))],
            [dict(id="J1", dropoff=(0, 2), agv="A"), dict(id="J2", dropoff=(0, 3), agv="B")],
        ),
        coordination=_refined(10),
    )
    r = simulate(s, seed=3)
    assert event_lines(r) == [
        "0.000  J1 released priority=0",
        "0.000  J2 released priority=0",
        "0.000 A J1 assigned from=0,0 distance=2.000000 eta=2.000000",
        "0.000 B J2 assigned from=0,2 distance=1.000000 eta=1.000000",
        "0.000 A J1 planned reason=dropoff to=0,2 cells=3 length=2.000000 wait=0.000000",
        "0.000 B J2 planned reason=dropoff to=0,3 cells=2 length=1.000000 wait=0.000000",
        "1.000 B J2 completed at=0,3",
        "2.000 A J1 completed at=0,2",
    ]
    assert move_lines(r) == ["A 0,0->0,1 0-1", "B 0,2->0,3 0-1", "A 0,1->0,2 1-2"]
    assert r.metrics["scenario"]["coordination"]["reservation"] == {"refine": 10}


def test_the_same_seed_gives_the_same_refined_plan():
    grid = GridMap.from_text("\n".join(["......"] * 5), connectivity=4)
    starts = ((0, 0), (0, 5), (4, 0), (4, 5), (2, 2))
    goals = ((4, 5), (4, 0), (0, 5), (0, 0), (2, 3))
    inst = MapfInstance("x", grid, starts, goals)
    a, b, c = (solve_instance(inst, "reservation", seed=s, refine=50) for s in (1, 1, 2))
    assert move_lines_of(a) == move_lines_of(b)
    assert a.summary()["soc"] >= a.summary()["soc_lb"]
    assert c.success and a.success


def move_lines_of(result):
    return [(m.agv, m.src, m.dst, round(m.t_depart, 9)) for m in result.moves]


def test_mapf_refine_default_comes_from_the_registry():
    from workshop_sim.mapf.solve import mapf_options
    from workshop_sim.policies.registry import POLICIES

    assert mapf_options("reservation") == dict(POLICIES["reservation"].mapf.options)
    assert mapf_options("reservation") == {"refine": 2000}


def test_refine_with_another_policy_is_refused(capsys):
    from workshop_sim.cli import main

    code = main(
        [
            "mapf",
            "tests/data/tunnel.map",
            "tests/data/tunnel.scen",
            "--agents",
            "2",
            "--policy",
            "pibt",
            "--connectivity",
            "4",
            "--refine",
            "5",
        ]
    )
    assert code == 2
    assert (
        capsys.readouterr()
        .err.strip()
        .endswith("--refine: policy 'pibt' has no refinement rounds to set")
    )


@st.composite
def _crowded_instances(draw):
    rows, cols = draw(st.integers(3, 5)), draw(st.integers(3, 6))
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    blocked = draw(st.sets(st.sampled_from(cells), max_size=len(cells) // 5))
    text = "\n".join(
        "".join("#" if (r, c) in blocked else "." for c in range(cols)) for r in range(rows)
    )
    grid = GridMap.from_text(text, connectivity=draw(st.sampled_from([4, 8])))
    import networkx as nx

    free = sorted(max(nx.connected_components(grid.to_graph()), key=len))
    n = draw(st.integers(2, max(2, min(12, 2 * len(free) // 3))))
    starts = draw(st.lists(st.sampled_from(free), min_size=n, max_size=n, unique=True))
    goals = draw(st.lists(st.sampled_from(free), min_size=n, max_size=n, unique=True))
    return MapfInstance("crowded", grid, tuple(starts), tuple(goals))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_crowded_instances(), st.integers(0, 3))
def test_crowded_one_shot_batches_execute_as_booked(inst, seed):
    """Dense one-shot instances exercise the fallback: still no miss, every trace clean."""
    r = solve_instance(inst, "reservation", until=300.0, seed=seed, refine=10)
    assert [e for e in r.events if e.event == "reservation_miss"] == []
    starts = dict(zip(inst.agent_ids, inst.starts, strict=True))
    assert check_trace(r.moves, inst.grid, starts) == []
