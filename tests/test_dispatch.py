"""Dispatching rules and the task pool (``dispatch:``): exact event logs and properties."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workshop_sim.analysis.check import check_trace
from workshop_sim.core.errors import UserError
from workshop_sim.policies.registry import POLICIES
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import event_lines, move_lines, random_workshops, tiny_scenario
from workshop_sim.scenario.load import load_scenario_text
from workshop_sim.scenario.model import DISPATCH_RULES, DispatchSpec

KINDS = {"assigned", "completed"}


def _run(scenario, rule, pool=None, policy=None):
    if policy is not None:
        scenario = replace(scenario, coordination=replace(scenario.coordination, policy=policy))
    return simulate(replace(scenario, dispatch=DispatchSpec(rule, pool)))


def test_nearest_task_serves_the_near_task_first_where_task_order_serves_the_first():
    s = tiny_scenario(
        "......",
        [("A", (0, 3))],
        [dict(id="J1", dropoff=(0, 0)), dict(id="J2", dropoff=(0, 4))],
        connectivity=4,
    )
    assert event_lines(_run(s, "task-order"), KINDS) == [
        "0.000 A J1 assigned from=0,3 distance=3.000000",
        "3.000 A J1 completed at=0,0",
        "3.000 A J2 assigned from=0,0 distance=4.000000",
        "7.000 A J2 completed at=0,4",
    ]
    assert event_lines(_run(s, "nearest-task"), KINDS) == [
        "0.000 A J2 assigned from=0,3 distance=1.000000 empty=1.000000",
        "1.000 A J2 completed at=0,4",
        "1.000 A J1 assigned from=0,4 distance=4.000000 empty=4.000000",
        "5.000 A J1 completed at=0,0",
    ]


def test_matching_minimises_the_empty_travel_of_the_instant_where_greedy_does_not():
    # Greedy in AGV order gives A the nearer J1 (1 + 4 cells empty); the assignment 2 + 1.
    s = tiny_scenario(
        "......\n......",
        [("A", (0, 2)), ("B", (0, 4))],
        [dict(id="J1", dropoff=(0, 3)), dict(id="J2", dropoff=(0, 0))],
        connectivity=4,
    )
    assert event_lines(_run(s, "nearest-task"), KINDS) == [
        "0.000 A J1 assigned from=0,2 distance=1.000000 empty=1.000000",
        "0.000 B J2 assigned from=0,4 distance=4.000000 empty=4.000000",
        "1.000 A J1 completed at=0,3",
        "9.000 B J2 completed at=0,0",
    ]
    assert event_lines(_run(s, "matching"), KINDS) == [
        "0.000 A J2 assigned from=0,2 distance=2.000000 empty=2.000000",
        "0.000 B J1 assigned from=0,4 distance=1.000000 empty=1.000000",
        "1.000 B J1 completed at=0,3",
        "2.000 A J2 completed at=0,0",
    ]


def test_under_reservation_matching_keeps_a_task_for_the_busy_agv_that_arrives_first():
    # At 1, A is busy until 6 at (0, 6), one cell from J2; free B is 8 cells away.
    s = tiny_scenario(
        "........\n........",
        [("A", (0, 0)), ("B", (1, 0))],
        [dict(id="J1", dropoff=(0, 6), agv="A"), dict(id="J2", dropoff=(0, 7), release=1.0)],
        connectivity=4,
    )
    assert event_lines(_run(s, "nearest-task", policy="reservation"), KINDS) == [
        "0.000 A J1 assigned from=0,0 distance=6.000000 empty=6.000000",
        "1.000 B J2 assigned from=1,0 distance=8.000000 empty=8.000000",
        "6.000 A J1 completed at=0,6",
        "9.000 B J2 completed at=0,7",
    ]
    assert event_lines(_run(s, "matching", policy="reservation"), KINDS) == [
        "0.000 A J1 assigned from=0,0 distance=6.000000 eta=6.000000",
        "6.000 A J1 completed at=0,6",
        "6.000 A J2 assigned from=0,6 distance=1.000000 eta=7.000000",
        "7.000 A J2 completed at=0,7",
    ]


def test_the_rules_serve_the_more_urgent_priority_first_and_fixed_tasks_to_their_agv():
    s = tiny_scenario(
        ".....",
        [("A", (0, 2)), ("B", (0, 4))],
        [
            dict(id="far", dropoff=(0, 0), priority=0),
            dict(id="near", dropoff=(0, 3), priority=1),
            dict(id="fixed", dropoff=(0, 4), agv="B"),
        ],
        connectivity=4,
    )
    # A takes the far task of the more urgent priority; B its own, then (free first) the near one.
    for rule in ("nearest-task", "matching"):
        lines = event_lines(_run(s, rule), {"assigned"})
        assert [ln.split()[1:3] for ln in lines] == [["A", "far"], ["B", "fixed"], ["B", "near"]]


def test_a_pool_of_one_releases_each_task_when_the_last_completes():
    s = tiny_scenario(
        "....", [("A", (0, 0))], [dict(id=f"J{i}", dropoff=(0, 3 * (i % 2))) for i in (1, 2, 3)]
    )
    assert event_lines(_run(s, "task-order", pool=1), {"released", *KINDS}) == [
        "0.000  J1 released priority=0",
        "0.000 A J1 assigned from=0,0 distance=3.000000",
        "3.000 A J1 completed at=0,3",
        "3.000  J2 released priority=0",
        "3.000 A J2 assigned from=0,3 distance=3.000000",
        "6.000 A J2 completed at=0,0",
        "6.000  J3 released priority=0",
        "6.000 A J3 assigned from=0,0 distance=3.000000",
        "9.000 A J3 completed at=0,3",
    ]


def _open_counts(result):
    open_now, counts = 0, []
    for e in result.events:
        if e.event == "released":
            open_now += 1
        elif e.event == "completed":
            open_now -= 1
        counts.append(open_now)
    return counts


@settings(
    max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    data=random_workshops(),
    rule=st.sampled_from(DISPATCH_RULES),
    pool=st.integers(1, 3),
    policy=st.sampled_from(sorted(POLICIES)),
    job_weight=st.sampled_from([0.0, 0.5, 2.0]),
    end_game=st.booleans(),
)
def test_a_pool_never_holds_more_than_its_size_and_every_rule_keeps_traces_clean(
    data, rule, pool, policy, job_weight, end_game
):
    scenario = replace(data, coordination=replace(data.coordination, policy=policy))
    if POLICIES[policy].problems(scenario):
        return  # a policy refusing this workshop (pibt: 8-connected maps)
    weighted = rule != DISPATCH_RULES[0]
    dispatch = DispatchSpec(rule, pool, job_weight * weighted, end_game and rule == "matching")
    result = simulate(replace(scenario, dispatch=dispatch))
    assert max(_open_counts(result), default=0) <= pool
    starts = {a.id: a.start for a in scenario.agvs}
    assert check_trace(result.moves, scenario.grid, starts) == []
    # pibt can leave a task undone when an AGV parked in a dead end at its own dropoff holds
    # the dropoff of another's task (it does not move aside: "#...\n....\n#...\n...." with
    # two tasks to (3, 0)), whatever the rule; its completion is not this test's subject.
    if policy != "pibt":
        assert result.metrics["tasks_completed"] == len(scenario.tasks)


def test_the_dispatch_section_loads_checks_and_is_saved_only_when_set():
    base = (
        "name: t\nmap: {grid: '...'}\nagvs: [{id: A, start: [0, 0]}]\n"
        "tasks: [{id: J, dropoff: [0, 2]}]\n"
    )
    assert "dispatch" not in load_scenario_text(base).to_dict()
    s = load_scenario_text(base + "dispatch: {rule: matching, pool: 4}\n")
    assert s.dispatch == DispatchSpec("matching", 4)
    assert s.to_dict()["dispatch"] == {"rule": "matching", "pool": 4}
    with pytest.raises(UserError) as err:
        load_scenario_text(base + "dispatch: {rule: fastest, pool: 0}\n", "s.yaml")
    lines = err.value.messages
    assert any(ln.startswith("s.yaml:5:") and "dispatch.rule" in ln for ln in lines), lines
    assert any("dispatch.pool" in ln for ln in lines), lines


# -- job_weight: the task's own route in the cost ----------------------------------------

# A is one cell from J1 (6 cells long) and two from J2 (1 cell long).
SHORT_AND_LONG = [
    dict(id="J1", pickup=(0, 1), dropoff=(0, 7)),
    dict(id="J2", pickup=(0, 4), dropoff=(0, 5)),
]


@pytest.mark.parametrize("rule", ["nearest-task", "matching"])
def test_a_job_weight_serves_the_short_task_first_and_lowers_the_mean_service_time(rule):
    s = tiny_scenario("........", [("A", (0, 2))], SHORT_AND_LONG, connectivity=4)
    plain = simulate(replace(s, dispatch=DispatchSpec(rule)))
    assert event_lines(plain, KINDS) == [
        "0.000 A J1 assigned from=0,2 distance=1.000000 empty=1.000000",
        "7.000 A J1 completed at=0,7",
        "7.000 A J2 assigned from=0,7 distance=3.000000 empty=3.000000",
        "11.000 A J2 completed at=0,5",
    ]
    # Costs 1 + 0.5 * 6 = 4 for J1 and 2 + 0.5 * 1 = 2.5 for J2.
    weighted = simulate(replace(s, dispatch=DispatchSpec(rule, job_weight=0.5)))
    assert event_lines(weighted, KINDS) == [
        "0.000 A J2 assigned from=0,2 distance=2.000000 empty=2.000000 job=1.000000",
        "3.000 A J2 completed at=0,5",
        "3.000 A J1 assigned from=0,5 distance=4.000000 empty=4.000000 job=6.000000",
        "13.000 A J1 completed at=0,7",
    ]
    assert (plain.metrics["lead_time_mean"], weighted.metrics["lead_time_mean"]) == (9.0, 8.0)


def test_under_reservation_a_job_weight_costs_the_planned_arrival_plus_the_weighted_route():
    s = tiny_scenario("........", [("A", (0, 2))], SHORT_AND_LONG, connectivity=4)
    s = replace(s, coordination=replace(s.coordination, policy="reservation"))
    result = simulate(replace(s, dispatch=DispatchSpec("matching", job_weight=0.5)))
    assert event_lines(result, KINDS) == [
        "0.000 A J2 assigned from=0,2 distance=2.000000 eta=2.000000 job=1.000000",
        "3.000 A J2 completed at=0,5",
        "3.000 A J1 assigned from=0,5 distance=4.000000 eta=7.000000 job=6.000000",
        "13.000 A J1 completed at=0,7",
    ]


def test_a_job_weight_loads_is_saved_only_when_set_and_is_refused_under_task_order():
    base = (
        "name: t\nmap: {grid: '...'}\nagvs: [{id: A, start: [0, 0]}]\n"
        "tasks: [{id: J, dropoff: [0, 2]}]\n"
    )
    s = load_scenario_text(base + "dispatch: {rule: matching, job_weight: 0.5}\n")
    assert s.dispatch == DispatchSpec("matching", None, 0.5)
    assert s.to_dict()["dispatch"] == {"rule": "matching", "job_weight": 0.5}
    assert (
        "job_weight"
        not in load_scenario_text(base + "dispatch: {rule: matching}\n").to_dict()["dispatch"]
    )
    with pytest.raises(UserError) as err:
        load_scenario_text(base + "dispatch: {job_weight: 1}\n", "s.yaml")
    assert err.value.messages == [
        "s.yaml:5:24: dispatch.job_weight: the task-order rule serves tasks in release order "
        "and has no cost to weigh; use nearest-task or matching"
    ]
    with pytest.raises(UserError) as err:
        load_scenario_text(base + "dispatch: {rule: matching, job_weight: -1}\n", "s.yaml")
    assert any(
        ln.startswith("s.yaml:5:") and "dispatch.job_weight" in ln for ln in err.value.messages
    )


# -- end_game: the last tasks by the earliest latest completion ---------------------------

# A is 3 cells from J1 (4 cells long) and 5 from J2; B is 1 from either.  The least total
# empty travel, A-J1 and B-J2 (4 cells), ends at 7; A-J2 and B-J1 (6 cells) end at 5.
LAST_TWO = [dict(id="J1", pickup=(2, 2), dropoff=(0, 4)), dict(id="J2", dropoff=(2, 4))]


@pytest.mark.parametrize("policy", ["none", "reservation"])
def test_the_end_game_pairs_the_last_tasks_for_the_earliest_makespan_exact_log(policy):
    s = tiny_scenario(".....\n.....\n.....", [("A", (0, 1)), ("B", (2, 3))], LAST_TWO, 4)
    s = replace(s, coordination=replace(s.coordination, policy=policy))
    field = "eta" if policy == "reservation" else "empty"
    plain = simulate(replace(s, dispatch=DispatchSpec("matching")))
    assert event_lines(plain, KINDS) == [
        f"0.000 A J1 assigned from=0,1 distance=3.000000 {field}=3.000000",
        f"0.000 B J2 assigned from=2,3 distance=1.000000 {field}=1.000000",
        "1.000 B J2 completed at=2,4",
        "7.000 A J1 completed at=0,4",
    ]
    final = simulate(replace(s, dispatch=DispatchSpec("matching", end_game=True)))
    assert event_lines(final, KINDS) == [
        f"0.000 A J2 assigned from=0,1 distance=5.000000 {field}=5.000000 job=0.000000",
        f"0.000 B J1 assigned from=2,3 distance=1.000000 {field}=1.000000 job=4.000000",
        "5.000 A J2 completed at=2,4",
        "5.000 B J1 completed at=0,4",
    ]
    assert (plain.metrics["makespan"], final.metrics["makespan"]) == (7.0, 5.0)


def test_the_end_game_waits_for_the_last_release():
    # J3 is still to come at 0, so the first round is the plain matching.
    tasks = [*LAST_TWO, dict(id="J3", dropoff=(1, 0), release=20.0)]
    s = tiny_scenario(".....\n.....\n.....", [("A", (0, 1)), ("B", (2, 3))], tasks, 4)
    result = simulate(replace(s, dispatch=DispatchSpec("matching", end_game=True)))
    assert event_lines(result, {"assigned"})[:2] == [
        "0.000 A J1 assigned from=0,1 distance=3.000000 empty=3.000000",
        "0.000 B J2 assigned from=2,3 distance=1.000000 empty=1.000000",
    ]


@pytest.mark.parametrize(
    ("rule", "expected"), [("task-order", "task-order"), ("nearest-task", "nearest-task")]
)
def test_the_end_game_is_refused_without_matching_and_saved_only_when_set(rule, expected):
    base = (
        "name: t\nmap: {grid: '...'}\nagvs: [{id: A, start: [0, 0]}]\n"
        "tasks: [{id: J, dropoff: [0, 2]}]\n"
    )
    s = load_scenario_text(base + "dispatch: {rule: matching, end_game: true}\n")
    assert s.to_dict()["dispatch"] == {"rule": "matching", "end_game": True}
    with pytest.raises(UserError) as err:
        load_scenario_text(base + f"dispatch: {{rule: {rule}, end_game: true}}\n", "s.yaml")
    assert [m.split(": ", 1)[1] for m in err.value.messages] == [
        f"dispatch.end_game: the end game is an assignment of the last tasks, which the "
        f"{expected} rule does not make; use matching"
    ]


# -- ordered multi-stop tasks ------------------------------------------------------------

STOPS = dict(id="J", pickup=(0, 1), stops=((1, 3), (0, 3)), dropoff=(1, 0))


@pytest.mark.parametrize("policy", ["none", "reservation", "load-balancing"])
def test_a_multi_stop_task_visits_its_stops_in_order_exact_log(policy):
    s = tiny_scenario("....\n....", [("A", (0, 0))], [STOPS], connectivity=4)
    result = _run(s, "task-order", policy=policy)
    wait = " wait=0.000000" if policy == "reservation" else ""
    eta = " eta=1.000000" if policy == "reservation" else ""
    assert event_lines(result, {"assigned", "planned", "completed"}) == [
        f"0.000 A J assigned from=0,0 distance=1.000000{eta}",
        f"0.000 A J planned reason=pickup to=0,1 cells=2 length=1.000000{wait}",
        f"1.000 A J planned reason=stop to=1,3 cells=4 length=3.000000{wait}",
        f"4.000 A J planned reason=stop to=0,3 cells=2 length=1.000000{wait}",
        f"5.000 A J planned reason=dropoff to=1,0 cells=5 length=4.000000{wait}",
        "9.000 A J completed at=1,0",
    ]
    assert move_lines(result) == [
        "A 0,0->0,1 0-1",
        "A 0,1->0,2 1-2",
        "A 0,2->0,3 2-3",
        "A 0,3->1,3 3-4",
        "A 1,3->0,3 4-5",
        "A 0,3->0,2 5-6",
        "A 0,2->0,1 6-7",
        "A 0,1->0,0 7-8",
        "A 0,0->1,0 8-9",
    ]


def test_pibt_serves_a_multi_stop_task_through_every_stop():
    s = tiny_scenario("....\n....", [("A", (0, 0))], [STOPS], connectivity=4)
    result = _run(s, "task-order", policy="pibt")
    cells = [m.dst for m in result.moves]
    first = [cells.index(c) for c in ((0, 1), (1, 3), (0, 3))]
    assert first == sorted(first) and cells[-1] == (1, 0)
    assert result.metrics["tasks_completed"] == 1


def test_stops_load_are_checked_and_saved_only_when_given(tmp_path):
    from workshop_sim.analysis.check import check_results_dir
    from workshop_sim.run.folder import run_scenario

    text = (
        'name: t\nmap: {grid: "....\\n....", connectivity: 4}\n'
        "agvs: [{id: A, start: [0, 0]}]\n"
        "tasks:\n  - {id: J, pickup: [0, 1], stops: [[1, 3], [0, 3]], dropoff: [1, 0]}\n"
    )
    s = load_scenario_text(text)
    assert s.tasks[0].stops == ((1, 3), (0, 3))
    assert s.to_dict()["tasks"][0]["stops"] == [[1, 3], [0, 3]]
    plain = load_scenario_text(text.replace("stops: [[1, 3], [0, 3]], ", ""))
    assert "stops" not in plain.to_dict()["tasks"][0]
    with pytest.raises(UserError) as err:
        load_scenario_text(text.replace("[0, 3]]", "[0, 9]]"), "s.yaml")
    assert any(
        ln.startswith("s.yaml:5:45: tasks.0.stops.1: cell [0, 9] is off")
        for ln in err.value.messages
    )
    out = tmp_path / "r"
    run_scenario(s, out, plots=False)
    assert check_results_dir(out) == []
    # The check reads the stops itself: a stop the trace never visits is reported.
    metrics = json.loads((out / "metrics.json").read_text())
    metrics["scenario"]["tasks"][0]["stops"].append([1, 2])
    (out / "metrics.json").write_text(json.dumps(metrics))
    problems = check_results_dir(out)
    assert any("without a visit to its stop 2 1,2" in p for p in problems), problems


# -- routes for the end game (dispatch.routes) --------------------------------------------

# One AGV at 5 on a line of 10 and three dropoffs at 4, 0 and 9: the nearest first goes
# 5 -> 4 -> 0 -> 9 (14 cells); the route 5 -> 9 -> 4 -> 0 drives 13.
SPREAD = [
    dict(id="J1", dropoff=(0, 4)),
    dict(id="J2", dropoff=(0, 0)),
    dict(id="J3", dropoff=(0, 9)),
]


@pytest.mark.parametrize("policy", ["none", "reservation", "pibt", "load-balancing"])
def test_routes_serve_the_queue_in_the_order_that_ends_first_exact_log(policy):
    s = tiny_scenario("..........", [("A", (0, 5))], SPREAD, 4)
    s = replace(s, coordination=replace(s.coordination, policy=policy))
    plain = simulate(replace(s, dispatch=DispatchSpec("matching", end_game=True)))
    routed = simulate(replace(s, dispatch=DispatchSpec("matching", routes=True)))
    # The last round (no more tasks than AGVs) is the end game's, with its job= field.
    last = "eta=13.000000" if policy == "reservation" else "empty=4.000000"
    assert event_lines(routed, KINDS) == [
        "0.000 A J3 assigned from=0,5 distance=4.000000 empty=4.000000",
        "4.000 A J3 completed at=0,9",
        "4.000 A J1 assigned from=0,9 distance=5.000000 empty=5.000000",
        "9.000 A J1 completed at=0,4",
        f"9.000 A J2 assigned from=0,4 distance=4.000000 {last} job=0.000000",
        "13.000 A J2 completed at=0,0",
    ]
    assert (plain.metrics["makespan"], routed.metrics["makespan"]) == (14.0, 13.0)
    assert not check_trace(routed.moves, s.grid, {a.id: a.start for a in s.agvs})


def test_routes_load_are_saved_only_when_set_and_refuse_what_they_cannot_plan():
    base = (
        "name: t\nmap: {grid: '...'}\nagvs: [{id: A, start: [0, 0]}]\n"
        "tasks: [{id: J, dropoff: [0, 2]}, {id: K, dropoff: [0, 1], priority: 1, agv: A}]\n"
    )
    plain = base.replace(", priority: 1, agv: A", "")
    s = load_scenario_text(plain + "dispatch: {rule: matching, routes: true}\n")
    assert s.to_dict()["dispatch"] == {"rule": "matching", "routes": True}
    assert (
        "routes"
        not in load_scenario_text(plain + "dispatch: {rule: matching}\n").to_dict()["dispatch"]
    )
    with pytest.raises(UserError) as err:
        load_scenario_text(base + "dispatch: {rule: nearest-task, routes: true}\n", "s.yaml")
    assert [m.split(": ", 1)[1] for m in err.value.messages] == [
        "dispatch.routes: routes plan the end game of the matching rule, which the "
        "nearest-task rule does not play; use matching",
        "dispatch.routes: routes give every task to any AGV, and task K is fixed to A",
        "dispatch.routes: routes order the tasks by route length alone, and the tasks have "
        "2 priorities (0, 1, ...)",
    ]


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    at=st.lists(st.integers(0, 30), min_size=1, max_size=9),
    own=st.lists(st.integers(0, 12), min_size=9, max_size=9),
    starts=st.lists(st.tuples(st.integers(0, 30), st.integers(0, 20)), min_size=1, max_size=3),
)
def test_routes_keep_every_task_once_and_improving_never_raises_the_squared_ends(at, own, starts):
    from workshop_sim.sim.task_routes import Fleet, improve, list_schedule

    n, m = len(at), len(starts)
    # Tasks are picked up at `at` and delivered own[j] further right on a line.
    pickup = np.array(at, dtype=float)
    length = np.array(own[:n], dtype=float)
    ends = np.append(pickup + length, [c for c, _t in starts])
    reach = np.hstack([np.abs(ends[:, None] - pickup[None, :]), np.zeros((n + m, 1))])
    fleet = Fleet(reach, length, np.array([t for _c, t in starts], dtype=float))
    routes = [[] for _ in range(m)]
    list_schedule(fleet, routes, range(n))

    def squared(rs):
        return sum(_route_end(fleet, k, r) ** 2 for k, r in enumerate(rs))

    before = squared(routes)
    improve(fleet, routes)
    assert sorted(j for r in routes for j in r) == list(range(n))
    assert squared(routes) <= before + 1e-6


def _route_end(fleet, k, route):
    t, at = fleet.ready[k], fleet.n + k
    for j in route:
        t, at = t + fleet.reach[at, j] + fleet.own[j], j
    return t
