"""Breakdowns in the workshop: exact logs of an AGV that breaks on an aisle, under every policy.

The floor is a corridor (row 0) with a bypass (row 2) joined at both ends::

    ......
    .####.
    ......

A failure with a constant ``mtbf`` of k T (operating clock, every move 1 T)
falls due on the AGV's k-th move and takes effect when it arrives.
"""

from __future__ import annotations

import dataclasses

import pytest

from workshop_sim.analysis.check import check_trace
from workshop_sim.run.simulation import build_simulation, simulate
from workshop_sim.run.testing import event_lines, move_lines, tiny_scenario
from workshop_sim.scenario.load import load_scenario_text
from workshop_sim.scenario.model import CoordinationSpec
from workshop_sim.sim.agv_state import AgvState
from workshop_sim.sim.breakdown import FailureClock
from workshop_sim.vehicle.battery import Failures
from workshop_sim.vehicle.durations import Duration

AISLE = "......\n.####.\n......"

#: The events these tests follow (the rest is the ordinary driving log).
KINDS = {
    "assigned",
    "planned",
    "replanned",
    "wait_start",
    "wait_end",
    "breakdown",
    "repaired",
    "requeued",
    "completed",
    "reservation_miss",
}


def failing(up: float, repair: float, **keys: str) -> Failures:
    """Failures after ``up`` T counted, repaired in ``repair`` T (constants)."""
    return Failures(Duration.constant(up), Duration.constant(repair), **keys)


def run(grid, agvs, tasks, policy, failures, kinds=KINDS):
    """Simulate on ``grid`` (4-connected) with ``failures`` by AGV id; check-clean trace."""
    s = tiny_scenario(grid, agvs, tasks, connectivity=4)
    specs = tuple(dataclasses.replace(a, failures=failures.get(a.id)) for a in s.agvs)
    s = dataclasses.replace(s, agvs=specs, coordination=CoordinationSpec(policy))
    r = simulate(s)
    assert check_trace(r.moves, s.grid, {a.id: a.start for a in s.agvs}) == []
    return r, event_lines(r, kinds), move_lines(r)


def b_breaks(policy, grid=AISLE, dropoffs=((0, 5), (0, 4)), kinds=KINDS):
    """A at 0,0 and B at 0,1 drive along row 0 to ``dropoffs``; B breaks on its 2nd move."""
    a, b = dropoffs
    tasks = [dict(id="JA", dropoff=a, agv="A"), dict(id="JB", dropoff=b, agv="B")]
    return run(grid, [("A", (0, 0)), ("B", (0, 1))], tasks, policy, {"B": failing(2, 20)}, kinds)


def test_failure_clock_counts_work_and_draws_the_next_failure_after_the_repair():
    clock = FailureClock(3, "A", Failures(Duration("exponential", (50.0,)), Duration.constant(4)))
    first = clock.up
    clock.count(first / 2)
    assert not clock.due(1e9)  # standing does not wear it (operating clock)
    clock.count(first / 2)
    assert clock.due(0.0) and clock.repair == 4.0
    clock.repaired(100.0)
    assert (clock.k, clock.worked) == (1, 0.0) and clock.up != first
    wall = FailureClock(3, "A", Failures(Duration.constant(10), Duration.constant(1), "clock"))
    assert [wall.due(t) for t in (0.0, 9.0, 10.0)] == [False, False, True]
    wall.repaired(11.0)
    assert wall.due_at() == 21.0


def test_a_broken_agv_on_the_aisle_is_driven_around_under_none():
    # B breaks on its 2nd move, at 0,3; A, behind it, waits replan_after (3 T), then takes
    # the bypass: around a broken AGV any detour is worth it.  B carries on once repaired.
    _r, events, moves = b_breaks("none")
    assert events[6:] == [
        "2.000 B JB breakdown at=0,3",
        "3.000 A JA wait_start cell=0,3 holder=B",
        "6.000 A JA wait_end cell=0,3 waited=3.000000 outcome=timeout",
        "6.000 A JA replanned reason=timeout-around to=0,5 cells=12 length=11.000000",
        "17.000 A JA completed at=0,5",
        "22.000 B JB repaired at=0,3",
        "23.000 B JB completed at=0,4",
    ]
    assert moves[:5] == [
        "B 0,1->0,2 0-1",
        "B 0,2->0,3 1-2",
        "A 0,0->0,1 1-2",
        "A 0,1->0,2 2-3",
        "A 0,2->0,1 6-7",
    ]
    assert moves[-1] == "B 0,3->0,4 22-23"


def test_a_broken_agv_in_a_corridor_is_waited_behind_under_none():
    # No way round: A waits behind B (patience doubling) until B is repaired at 22.
    _r, events, moves = b_breaks("none", "......", dropoffs=((0, 4), (0, 5)))
    assert events[6:] == [
        "2.000 B JB breakdown at=0,3",
        "3.000 A JA wait_start cell=0,3 holder=B",
        "6.000 A JA wait_end cell=0,3 waited=3.000000 outcome=timeout",
        "6.000 A JA replanned reason=timeout to=0,4 cells=3 length=2.000000",
        "6.000 A JA wait_start cell=0,3 holder=B",
        "12.000 A JA wait_end cell=0,3 waited=6.000000 outcome=timeout",
        "12.000 A JA replanned reason=timeout to=0,4 cells=3 length=2.000000",
        "12.000 A JA wait_start cell=0,3 holder=B",
        "22.000 B JB repaired at=0,3",
        "23.000 A JA wait_end cell=0,3 waited=11.000000 outcome=granted",
        "24.000 B JB breakdown at=0,5",
        "25.000 A JA completed at=0,4",
        "44.000 B JB repaired at=0,5",
        "44.000 B JB completed at=0,5",
    ]
    assert moves[-4:] == [
        "B 0,3->0,4 22-23",
        "B 0,4->0,5 23-24",
        "A 0,2->0,3 23-24",
        "A 0,3->0,4 24-25",
    ]


def test_reservation_replans_the_agv_booked_through_the_broken_cell():
    # B drives an aside for A along row 0 and breaks at 0,3 at 2.  Its bookings end there
    # (held open-ended); A, booked through 0,3 later, is cut where it next stands (0,1,
    # arriving at 2) and books the bypass from there: no conflict wait, no miss.
    r, events, moves = b_breaks("reservation")
    assert events[2:] == [
        "0.000 A JA planned reason=dropoff to=0,5 cells=6 length=6.000000 wait=1.000000",
        "0.000 B JB planned reason=dropoff to=0,4 cells=3 length=4.000000 wait=2.000000",
        "2.000 B JB breakdown at=0,3",
        "2.000 A JA planned reason=dropoff to=0,5 cells=11 length=10.000000 wait=0.000000",
        "12.000 A JA completed at=0,5",
        "22.000 B JB repaired at=0,3",
        "22.000 B JB planned reason=dropoff to=0,4 cells=2 length=1.000000 wait=0.000000",
        "23.000 B JB completed at=0,4",
    ]
    assert moves[2:4] == ["A 0,0->0,1 1-2", "A 0,1->0,0 2-3"]
    assert r.metrics["conflict_wait_time"] == 0


def test_reservation_waits_out_a_repair_where_there_is_no_way_round():
    # A cannot pass B, broken at 0,3 in a corridor: its plan fails until the repair,
    # and it books the rest of its way once B has booked its own.
    r, events, _moves = b_breaks(
        "reservation", "......", dropoffs=((0, 4), (0, 5)), kinds=KINDS | {"plan_failed"}
    )
    assert "2.000 B JB breakdown at=0,3" in events
    failed = [e for e in events if "plan_failed" in e]
    assert failed[0].startswith("2.000 A JA plan_failed") and len(failed) == 7
    assert events[-6:] == [
        "22.000 B JB planned reason=dropoff to=0,5 cells=3 length=2.000000 wait=0.000000",
        "23.000 A JA planned reason=dropoff to=0,4 cells=4 length=3.000000 wait=0.000000",
        "24.000 B JB breakdown at=0,5",
        "26.000 A JA completed at=0,4",
        "44.000 B JB repaired at=0,5",
        "44.000 B JB completed at=0,5",
    ]
    assert r.metrics["conflict_wait_time"] == 0


@pytest.mark.parametrize("policy", ["none", "reservation", "pibt"])
def test_a_requeued_task_is_picked_up_by_another_agv(policy):
    # A breaks at 0,3 on its way to J's pickup; J goes back to the queue and B, idle,
    # takes it (under reservation from 2,1: B stepped off A's dropoff at 0; under pibt
    # round the broken A, not waiting for its repair).  The run ends with J delivered,
    # A perhaps still under repair.
    r, events, moves = run(
        AISLE,
        [("A", (0, 0)), ("B", (2, 0))],
        [dict(id="J", pickup=(0, 4), dropoff=(2, 0))],
        policy,
        {"A": failing(3, 30, on_failure="requeue")},
        {"breakdown", "requeued", "assigned", "completed", "repaired"},
    )
    assert [e.split(" eta=")[0] for e in events[:3]] == [
        "0.000 A J assigned from=0,0 distance=4.000000",
        "3.000 A J breakdown at=0,3",
        "3.000 A J requeued task=J",
    ]
    assert events[3].startswith("3.000 B J assigned from=2,")
    assert [m for m in moves if m.startswith("A")][:3] == [
        "A 0,0->0,1 0-1",
        "A 0,1->0,2 1-2",
        "A 0,2->0,3 2-3",
    ]
    assert events[-1].endswith("B J completed at=2,0")
    assert r.metrics["makespan"] == {"none": 19, "reservation": 18, "pibt": 19}[policy]


def test_pibt_holds_a_broken_agv_as_a_fixed_obstacle_and_it_resumes_after_the_repair():
    # A breaks at 0,3 carrying J; B, heading for 0,4, whose way along row 0 runs through
    # A's cell, is led round it along row 2 and delivers at 11, long before the repair.
    # Repaired, A pushes B, parked at 0,4, ahead of it; A breaks again at 1,5 and B
    # goes back to 0,4 the long way round.
    _r, events, moves = run(
        AISLE,
        [("A", (0, 0)), ("B", (2, 0))],
        [
            dict(id="J", pickup=(0, 2), dropoff=(2, 5), agv="A"),
            dict(id="K", dropoff=(0, 4), agv="B", release=3),
        ],
        "pibt",
        {"A": failing(3, 30)},
        {"breakdown", "repaired", "completed"},
    )
    assert events == [
        "3.000 A J breakdown at=0,3",
        "11.000 B K completed at=0,4",
        "33.000 A J repaired at=0,3",
        "39.000 A J breakdown at=1,5",
        "69.000 A J repaired at=1,5",
        "70.000 A J completed at=2,5",
    ]
    assert moves[3:5] + moves[10:13] == [
        "B 2,0->2,1 3-4",
        "B 2,1->2,2 4-5",
        "B 0,5->0,4 10-11",
        "B 0,4->0,5 33-34",
        "A 0,3->0,4 34-35",
    ]


def test_a_parked_agv_breaks_when_its_clock_failure_falls_due():
    # Clock clock: B, parked and idle, breaks at 5 and is not given J until repaired at 15.
    _r, events, _moves = run(
        "....",
        [("A", (0, 0)), ("B", (0, 3))],
        [dict(id="J", dropoff=(0, 2), agv="B", release=6)],
        "none",
        {"B": failing(5, 10, clock="clock")},
        {"breakdown", "repaired", "assigned", "completed"},
    )
    assert events == [
        "5.000 B  breakdown at=0,3",
        "15.000 B  repaired at=0,3",
        "15.000 B J assigned from=0,3 distance=1.000000",
        "16.000 B J completed at=0,2",
    ]


def test_a_broken_agv_is_never_asked_to_move_aside():
    sim = build_simulation(tiny_scenario("...", [("A", (0, 0)), ("B", (0, 2))], []))
    a, b = sim.workshop.agvs
    b.become(AgvState.BROKEN, "test")
    assert not b.ask_to_yield(a) and not b.idle and not b.parked


SHIFT = """\
name: breakdowns
map: {grid: "........\\n.##..##.\\n........\\n.##..##.\\n........", connectivity: 4}
failures: {mtbf: 6, mttr: {uniform: [2, 8]}}
agvs:
  - {id: A, start: [0, 0]}
  - {id: B, start: [4, 7], failures: {on_failure: requeue}}
  - {id: C, start: [2, 3], failures: {clock: clock}}
tasks:
  - {id: J1, pickup: [0, 7], dropoff: [4, 0]}
  - {id: J2, pickup: [4, 4], dropoff: [0, 3], release: 2}
  - {id: J3, dropoff: [2, 7], release: 4}
  - {id: J4, pickup: [2, 0], dropoff: [0, 5], release: 5}
simulation: {until: 5000}
coordination: {policy: POLICY}
"""


@pytest.mark.parametrize(
    "policy", ["none", "load-balancing", "load-balancing-eta", "reservation", "pibt"]
)
def test_every_policy_runs_a_scenario_with_breakdowns_to_the_last_job(policy):
    s = load_scenario_text(SHIFT.replace("POLICY", policy), "f.yaml")
    assert s.features() == ["failures"]
    r = simulate(s)
    assert check_trace(r.moves, s.grid, {a.id: a.start for a in s.agvs}) == []
    done = [e.task for e in r.events if e.event == "completed"]
    assert sorted(done) == ["J1", "J2", "J3", "J4"]
    kinds = {e.event for e in r.events}
    assert {"breakdown", "repaired"} <= kinds and "reservation_miss" not in kinds
    if policy == "reservation":
        assert r.metrics["conflict_wait_time"] == 0


def test_requeue_leaves_a_loaded_job_with_the_agv_that_carries_it():
    # A has loaded J at 0,2 when it breaks at 0,3: it keeps J and delivers it once repaired.
    _r, events, _moves = run(
        AISLE,
        [("A", (0, 0)), ("B", (2, 0))],
        [dict(id="J", pickup=(0, 2), dropoff=(2, 5))],
        "none",
        {"A": failing(3, 30, on_failure="requeue")},
        {"breakdown", "requeued", "repaired", "completed"},
    )
    assert events == [
        "3.000 A J breakdown at=0,3",
        "33.000 A J repaired at=0,3",
        "36.000 A J breakdown at=1,5",
        "66.000 A J repaired at=1,5",
        "67.000 A J completed at=2,5",
    ]
