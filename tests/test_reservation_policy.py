"""The ``reservation`` policy: booked schedules execute in the SimPy workshop without a conflict."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings

from workshop_sim.analysis.check import check_trace
from workshop_sim.policies.reservation.policy import ReservationPolicy
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import event_lines, move_lines, random_workshops, tiny_scenario

PLUS = "#.#\n...\n#.#"


def run(scenario):
    policy = ReservationPolicy()
    result = simulate(scenario, policy=policy)
    starts = {a.id: a.start for a in scenario.agvs}
    assert check_trace(result.moves, scenario.grid, starts) == []
    assert policy.misses == 0
    return result, policy


def test_crossing_waits_as_planned_not_as_a_conflict():
    s = tiny_scenario(
        PLUS,
        [("A", (0, 1)), ("B", (1, 0))],
        [dict(id="J1", dropoff=(2, 1)), dict(id="J2", dropoff=(1, 2))],
    )
    r, _ = run(s)
    # Both AGVs are 2 m from either goal (no corner cutting): ties go to the AGV index.
    assert event_lines(r) == [
        "0.000  J1 released priority=0",
        "0.000  J2 released priority=0",
        "0.000 A J1 assigned from=0,1 distance=2.000000 eta=2.000000",
        "0.000 B J2 assigned from=1,0 distance=2.000000 eta=2.000000",
        "0.000 A J1 planned reason=dropoff to=2,1 cells=3 length=2.000000 wait=0.000000",
        "0.000 B J2 planned reason=dropoff to=1,2 cells=3 length=4.000000 wait=2.000000",
        "0.000 B J2 planned_wait cell=1,0 until=2.000000",
        "2.000 A J1 completed at=2,1",
        "4.000 B J2 completed at=1,2",
    ]
    assert move_lines(r) == [
        "A 0,1->1,1 0-1",
        "A 1,1->2,1 1-2",
        "B 1,0->1,1 2-3",
        "B 1,1->1,2 3-4",
    ]


def test_a_task_waits_for_the_busy_agv_planned_to_arrive_first():
    # At 1 T, B is booked to finish J1 at (0, 6) at 2 T, 1 m from J2's goal (eta 3 T);
    # the idle A is 7 m away (eta 8 T). J2 stays queued until B parks.
    s = tiny_scenario(
        "........\n........",
        [("A", (1, 0)), ("B", (0, 4))],
        [dict(id="J1", dropoff=(0, 6), agv="B"), dict(id="J2", dropoff=(0, 7), release=1.0)],
    )
    r, _ = run(s)
    assert event_lines(r, {"released", "assigned", "completed"}) == [
        "0.000  J1 released priority=0",
        "0.000 B J1 assigned from=0,4 distance=2.000000 eta=2.000000",
        "1.000  J2 released priority=0",
        "2.000 B J1 completed at=0,6",
        "2.000 B J2 assigned from=0,6 distance=1.000000 eta=3.000000",
        "3.000 B J2 completed at=0,7",
    ]


def test_each_leg_has_its_planned_event_where_it_starts():
    s = tiny_scenario("....", [("A", (0, 0))], [dict(id="J", pickup=(0, 2), dropoff=(0, 1))])
    r, _ = run(s)
    assert event_lines(r, {"planned", "completed"}) == [
        "0.000 A J planned reason=pickup to=0,2 cells=3 length=2.000000 wait=0.000000",
        "2.000 A J planned reason=dropoff to=0,1 cells=2 length=1.000000 wait=0.000000",
        "3.000 A J completed at=0,1",
    ]


def test_a_parked_agv_is_moved_aside_through_the_table():
    # P parks on the corridor A must use; it is booked a schedule into the siding.
    s = tiny_scenario(
        "....\n#.##", [("A", (0, 0)), ("P", (0, 2))], [dict(id="J", dropoff=(0, 3), agv="A")]
    )
    r, _ = run(s)
    assert event_lines(r) == [
        "0.000  J released priority=0",
        "0.000 A J assigned from=0,0 distance=3.000000 eta=3.000000",
        "0.000 A J planned reason=dropoff to=0,3 cells=4 length=5.000000 wait=2.000000",
        "0.000 A J planned_wait cell=0,0 until=2.000000",
        "0.000 P  yielded reason=aside-for-A from=0,2 to=1,1",
        "5.000 A J completed at=0,3",
    ]
    assert move_lines(r) == [
        "P 0,2->0,1 0-1",
        "P 0,1->1,1 1-2",
        "A 0,0->0,1 2-3",
        "A 0,1->0,2 3-4",
        "A 0,2->0,3 4-5",
    ]


def test_a_failed_search_is_retried_and_the_run_ends():
    # B is parked at the end of a dead-end corridor that A must reach: no aside exists.
    s = tiny_scenario(
        "...", [("A", (0, 0)), ("B", (0, 2))], [dict(id="J", dropoff=(0, 2), agv="A")], until=7.0
    )
    r, policy = run(s)
    assert event_lines(r, {"plan_failed"}) == [
        f"{t:.3f} A J plan_failed reason=blocked-by-B attempt={k} retry_in=3.000000"
        for k, t in enumerate([0.0, 3.0, 6.0], start=1)
    ]
    assert policy.failures == 3 and r.moves == []
    assert r.metrics["unfinished_tasks"] == ["J"] and r.metrics["end_time"] == 7.0


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_workshops())
def test_random_workshops_under_reservation(scenario):
    """Terminate, complete, check clean, zero conflict waits (and no table miss)."""
    r, _ = run(scenario)
    assert r.metrics["conflicts"] == 0
    assert r.metrics["unfinished_tasks"] == []
    assert r.metrics["end_time"] < scenario.simulation.until


def run_dead_end(grid: str, a0, a1, dropoff):
    """A0 must drop off on the cell where A1 is parked at the end of a dead end, 4-connected."""
    s = tiny_scenario(
        grid,
        [("A0", a0), ("A1", a1)],
        [dict(id="J0", dropoff=dropoff, agv="A0")],
        connectivity=4,
        until=400.0,
        replan_after=1.0,
    )
    r, policy = run(s)
    assert policy.failures == 0 and r.metrics["conflicts"] == 0
    return r


def test_dropoff_on_a_parked_agv_whose_only_exit_is_the_planner():
    # A1 parks at the end of a dead end (0, 1), whose only neighbour is A0's cell (0, 0);
    # A0 must drop off at (0, 1). A0 steps off to (3, 0), lets A1 out to (2, 1), drives in.
    r = run_dead_end("..#.\n.#..\n....\n....", (0, 0), (0, 1), (0, 1))
    assert event_lines(r) == [
        "0.000  J0 released priority=0",
        "0.000 A0 J0 assigned from=0,0 distance=1.000000 eta=1.000000",
        "0.000 A0 J0 planned reason=dropoff to=0,1 cells=5 length=6.000000 wait=2.000000",
        "0.000 A0  yielded reason=aside-for-A1 from=0,0 to=3,0",
        "0.000 A1  yielded reason=aside-for-A0 from=0,1 to=2,1",
        "0.000 A1  planned_wait cell=0,1 until=1.000000",
        "3.000 A0 J0 planned_wait cell=3,0 until=5.000000",
        "9.000 A0 J0 completed at=0,1",
    ]
    assert move_lines(r) == [
        "A0 0,0->1,0 0-1",
        "A0 1,0->2,0 1-2",
        "A1 0,1->0,0 1-2",
        "A0 2,0->3,0 2-3",
        "A1 0,0->1,0 2-3",
        "A1 1,0->2,0 3-4",
        "A1 2,0->2,1 4-5",
        "A0 3,0->2,0 5-6",
        "A0 2,0->1,0 6-7",
        "A0 1,0->0,0 7-8",
        "A0 0,0->0,1 8-9",
    ]


def test_dropoff_at_the_end_of_a_long_dead_end_behind_a_parked_agv():
    # A1 parks at the far end (0, 0) of an 8-cell dead end that opens at (3, 5); A0 stands
    # inside it and must drop off at (0, 0). A0 drives out past the mouth to (3, 2), A1 follows
    # it out and turns into (2, 3), which is off A0's way back in.
    r = run_dead_end("......\n#####.\n....#.\n......", (0, 4), (0, 0), (0, 0))
    assert event_lines(r) == [
        "0.000  J0 released priority=0",
        "0.000 A0 J0 assigned from=0,4 distance=4.000000 eta=4.000000",
        "0.000 A0 J0 planned reason=dropoff to=0,0 cells=12 length=15.000000 wait=4.000000",
        "0.000 A0  yielded reason=aside-for-A1 from=0,4 to=3,2",
        "0.000 A1  yielded reason=aside-for-A0 from=0,0 to=2,3",
        "7.000 A0 J0 planned_wait cell=3,2 until=11.000000",
        "22.000 A0 J0 completed at=0,0",
    ]
    assert [m for m in move_lines(r) if m.startswith("A1")] == [
        "A1 0,0->0,1 0-1",
        "A1 0,1->0,2 1-2",
        "A1 0,2->0,3 2-3",
        "A1 0,3->0,4 3-4",
        "A1 0,4->0,5 4-5",
        "A1 0,5->1,5 5-6",
        "A1 1,5->2,5 6-7",
        "A1 2,5->3,5 7-8",
        "A1 3,5->3,4 8-9",
        "A1 3,4->3,3 9-10",
        "A1 3,3->2,3 10-11",
    ]
