"""Exact event logs of tiny workshops, in SimPy's test style.

Each test builds a scenario of a few cells, runs it, and asserts the whole
event log (and where it matters the moves), so any change in timing, priority
or conflict handling shows up as a diff.
"""

from __future__ import annotations

from workshop_sim.analysis.check import check_trace
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import crossing_scenario
from workshop_sim.run.testing import event_lines as log
from workshop_sim.run.testing import move_lines as moves
from workshop_sim.run.testing import tiny_scenario as scenario


def run(s):
    result = simulate(s)
    assert check_trace(result.moves, s.grid, {a.id: a.start for a in s.agvs}) == []
    return result


def test_one_agv_three_orthogonal_cells_arrives_at_exactly_3_t():
    r = run(scenario("....", [("A", (0, 0))], [dict(id="J", dropoff=(0, 3))]))
    assert log(r) == [
        "0.000  J released priority=0",
        "0.000 A J assigned from=0,0 distance=3.000000",
        "0.000 A J planned reason=dropoff to=0,3 cells=4 length=3.000000",
        "3.000 A J completed at=0,3",
    ]
    assert moves(r) == [
        "A 0,0->0,1 0-1",
        "A 0,1->0,2 1-2",
        "A 0,2->0,3 2-3",
    ]
    assert r.metrics["makespan"] == 3.0


def test_urgent_agv_goes_first_and_the_other_waits_exactly_the_expected_time():
    # C leaves the centre at 1 T; A (priority 1) and B (priority 0) both queue for it.
    # B takes it at 1 T and leaves it arriving at (1, 0) at 3 T, so A waits 3 T.
    s = crossing_scenario()
    r = run(s)
    assert log(r) == [
        "0.000  JC released priority=2",
        "0.000  JA released priority=1",
        "0.000  JB released priority=0",
        "0.000 B JB assigned from=2,1 distance=2.000000",
        "0.000 A JA assigned from=0,1 distance=2.000000",
        "0.000 C JC assigned from=1,1 distance=1.000000",
        "0.000 B JB planned reason=dropoff to=1,0 cells=3 length=2.000000",
        "0.000 B JB wait_start cell=1,1 holder=C",
        "0.000 A JA planned reason=dropoff to=2,1 cells=3 length=2.000000",
        "0.000 A JA wait_start cell=1,1 holder=C",
        "0.000 C JC planned reason=dropoff to=1,2 cells=2 length=1.000000",
        "1.000 C JC completed at=1,2",
        "1.000 B JB wait_end cell=1,1 waited=1.000000 outcome=granted",
        "3.000 B JB completed at=1,0",
        "3.000 A JA wait_end cell=1,1 waited=3.000000 outcome=granted",
        "5.000 A JA completed at=2,1",
    ]
    assert moves(r) == [
        "C 1,1->1,2 0-1",
        "B 2,1->1,1 1-2",
        "B 1,1->1,0 2-3",
        "A 0,1->1,1 3-4",
        "A 1,1->2,1 4-5",
    ]
    assert r.metrics["per_agv"]["A"]["wait_time"] == 3.0


def test_head_on_deadlock_in_a_corridor_is_resolved_through_the_passing_bay():
    # B cannot clear the cycle (the bay is behind A), so A backs into the bay.
    s = scenario(
        "......\n##.###",
        [("A", (0, 0)), ("B", (0, 5))],
        [
            dict(id="J1", dropoff=(0, 5), agv="A"),
            dict(id="J2", dropoff=(0, 0), agv="B", priority=1),
        ],
    )
    r = run(s)
    assert log(r) == [
        "0.000  J1 released priority=0",
        "0.000  J2 released priority=1",
        "0.000 A J1 assigned from=0,0 distance=5.000000",
        "0.000 B J2 assigned from=0,5 distance=5.000000",
        "0.000 A J1 planned reason=dropoff to=0,5 cells=6 length=5.000000",
        "0.000 B J2 planned reason=dropoff to=0,0 cells=6 length=5.000000",
        "2.000 A J1 wait_start cell=0,3 holder=B",
        "2.000 B J2 wait_start cell=0,2 holder=A",
        "2.000 A J1 deadlock cycle=B>A>B victim=A action=backoff via=1,2 kind=head-on",
        "2.000 A J1 wait_end cell=0,3 waited=0.000000 outcome=backoff",
        "2.000 A J1 yielded reason=deadlock from=0,2 to=1,2",
        "3.000 B J2 wait_end cell=0,2 waited=1.000000 outcome=granted",
        "5.000 A J1 replanned reason=backoff to=0,5 cells=5 length=4.000000",
        "6.000 B J2 completed at=0,0",
        "9.000 A J1 completed at=0,5",
    ]
    assert moves(r) == [
        "A 0,0->0,1 0-1",
        "B 0,5->0,4 0-1",
        "A 0,1->0,2 1-2",
        "B 0,4->0,3 1-2",
        "A 0,2->1,2 2-3",
        "B 0,3->0,2 3-4",
        "B 0,2->0,1 4-5",
        "B 0,1->0,0 5-6",
        "A 1,2->0,2 5-6",
        "A 0,2->0,3 6-7",
        "A 0,3->0,4 7-8",
        "A 0,4->0,5 8-9",
    ]


def test_swap_attempt_is_a_deadlock_and_the_less_urgent_agv_gives_way():
    s = scenario(
        "..\n..",
        [("A", (0, 0)), ("B", (0, 1))],
        [
            dict(id="J1", dropoff=(0, 1), agv="A"),
            dict(id="J2", dropoff=(0, 0), agv="B", priority=1),
        ],
        connectivity=4,
    )
    r = run(s)
    assert log(r) == [
        "0.000  J1 released priority=0",
        "0.000  J2 released priority=1",
        "0.000 A J1 assigned from=0,0 distance=1.000000",
        "0.000 B J2 assigned from=0,1 distance=1.000000",
        "0.000 A J1 planned reason=dropoff to=0,1 cells=2 length=1.000000",
        "0.000 A J1 wait_start cell=0,1 holder=B",
        "0.000 B J2 planned reason=dropoff to=0,0 cells=2 length=1.000000",
        "0.000 B J2 wait_start cell=0,0 holder=A",
        "0.000 B J2 deadlock cycle=B>A>B victim=B action=backoff via=1,1 kind=swap",
        "0.000 B J2 wait_end cell=0,0 waited=0.000000 outcome=backoff",
        "0.000 B J2 yielded reason=deadlock from=0,1 to=1,1",
        "1.000 A J1 wait_end cell=0,1 waited=1.000000 outcome=granted",
        "2.000 A J1 completed at=0,1",
        "2.000 B J2 replanned reason=backoff to=0,0 cells=3 length=2.000000",
        "2.000 B J2 wait_start cell=0,1 holder=A",
        "2.000 A  yielded reason=parked for=B from=0,1 to=1,0",
        "3.000 B J2 wait_end cell=0,1 waited=1.000000 outcome=granted",
        "5.000 B J2 completed at=0,0",
    ]
    assert moves(r) == [
        "B 0,1->1,1 0-1",
        "A 0,0->0,1 1-2",
        "A 0,1->0,0 2-3",
        "A 0,0->1,0 3-4",
        "B 1,1->0,1 3-4",
        "B 0,1->0,0 4-5",
    ]


def test_diagonal_crossing_waits_for_the_2x2_block():
    s = scenario(
        "..\n..",
        [("A", (0, 0)), ("B", (0, 1))],
        [
            dict(id="J1", dropoff=(1, 1), agv="A"),
            dict(id="J2", dropoff=(1, 0), agv="B", priority=1),
        ],
    )
    r = run(s)
    assert log(r) == [
        "0.000  J1 released priority=0",
        "0.000  J2 released priority=1",
        "0.000 A J1 assigned from=0,0 distance=1.414214",
        "0.000 B J2 assigned from=0,1 distance=1.414214",
        "0.000 A J1 planned reason=dropoff to=1,1 cells=2 length=1.414214",
        "0.000 B J2 planned reason=dropoff to=1,0 cells=2 length=1.414214",
        "0.000 B J2 wait_start block=0,0 holder=A",
        "1.414 A J1 completed at=1,1",
        "1.414 B J2 wait_end block=0,0 waited=1.414214 outcome=granted",
        "2.828 B J2 completed at=1,0",
    ]
    assert moves(r) == [
        "A 0,0->1,1 0-1.41421",
        "B 0,1->1,0 1.41421-2.82843",
    ]


def test_parked_agv_yields_to_a_cell_off_the_route():
    s = scenario(
        ".....\n##.##", [("A", (0, 0)), ("B", (0, 2))], [dict(id="J1", dropoff=(0, 4), agv="A")]
    )
    r = run(s)
    assert log(r) == [
        "0.000  J1 released priority=0",
        "0.000 A J1 assigned from=0,0 distance=4.000000",
        "0.000 A J1 planned reason=dropoff to=0,4 cells=5 length=4.000000",
        "1.000 A J1 wait_start cell=0,2 holder=B",
        "1.000 B  yielded reason=parked for=A from=0,2 to=1,2",
        "2.000 A J1 wait_end cell=0,2 waited=1.000000 outcome=granted",
        "5.000 A J1 completed at=0,4",
    ]
    assert moves(r) == [
        "A 0,0->0,1 0-1",
        "B 0,2->1,2 1-2",
        "A 0,1->0,2 2-3",
        "A 0,2->0,3 3-4",
        "A 0,3->0,4 4-5",
    ]


def test_four_way_crossing_deadlock_is_resolved():
    s = scenario(
        "##..##\n##..##\n......\n......\n##..##\n##..##",
        [("N", (0, 2)), ("S", (5, 3)), ("W", (3, 0)), ("E", (2, 5))],
        [
            dict(id="JN", dropoff=(5, 2), agv="N"),
            dict(id="JS", dropoff=(0, 3), agv="S"),
            dict(id="JW", dropoff=(3, 5), agv="W"),
            dict(id="JE", dropoff=(2, 0), agv="E"),
        ],
        connectivity=4,
        replan_after=10,
    )
    r = run(s)
    assert log(r) == [
        "0.000  JN released priority=0",
        "0.000  JS released priority=0",
        "0.000  JW released priority=0",
        "0.000  JE released priority=0",
        "0.000 N JN assigned from=0,2 distance=5.000000",
        "0.000 S JS assigned from=5,3 distance=5.000000",
        "0.000 W JW assigned from=3,0 distance=5.000000",
        "0.000 E JE assigned from=2,5 distance=5.000000",
        "0.000 N JN planned reason=dropoff to=5,2 cells=6 length=5.000000",
        "0.000 S JS planned reason=dropoff to=0,3 cells=6 length=5.000000",
        "0.000 W JW planned reason=dropoff to=3,5 cells=6 length=5.000000",
        "0.000 E JE planned reason=dropoff to=2,0 cells=6 length=5.000000",
        "2.000 N JN wait_start cell=3,2 holder=W",
        "2.000 S JS wait_start cell=2,3 holder=E",
        "2.000 W JW wait_start cell=3,3 holder=S",
        "2.000 E JE wait_start cell=2,2 holder=N",
        "2.000 E JE deadlock cycle=E>N>W>S>E victim=E action=backoff via=2,4 kind=cyclic",
        "2.000 E JE wait_end cell=2,2 waited=0.000000 outcome=backoff",
        "2.000 E JE yielded reason=deadlock from=2,3 to=2,4",
        "3.000 S JS wait_end cell=2,3 waited=1.000000 outcome=granted",
        "4.000 W JW wait_end cell=3,3 waited=2.000000 outcome=granted",
        "5.000 E JE replanned reason=backoff to=2,0 cells=5 length=4.000000",
        "5.000 N JN wait_end cell=3,2 waited=3.000000 outcome=granted",
        "6.000 S JS completed at=0,3",
        "6.000 E JE wait_start cell=2,2 holder=N",
        "6.000 E JE wait_end cell=2,2 waited=0.000000 outcome=granted",
        "7.000 W JW completed at=3,5",
        "8.000 N JN completed at=5,2",
        "9.000 E JE completed at=2,0",
    ]
    assert r.metrics["deadlocks"] == 1
    assert r.metrics["tasks_completed"] == 4


def test_parked_agv_in_a_dead_end_is_let_out_by_the_waiter_backing_off():
    # B is parked in the dead-end corner A must reach: A backs off to (1, 3), B leaves
    # (queued ahead of everyone, and patient enough even with replan_after = 1 T).
    s = scenario(
        ".....\n....#\n.....\n.....",
        [("A", (0, 0)), ("B", (0, 4))],
        [dict(id="J", dropoff=(0, 4), agv="A")],
        connectivity=4,
        replan_after=1.0,
    )
    r = run(s)
    assert log(r) == [
        "0.000  J released priority=0",
        "0.000 A J assigned from=0,0 distance=4.000000",
        "0.000 A J planned reason=dropoff to=0,4 cells=5 length=4.000000",
        "3.000 A J wait_start cell=0,4 holder=B",
        "3.000 B  yielded reason=parked for=A from=0,4 to=0,2",
        "3.000 B  wait_start cell=0,3 holder=A",
        "3.000 A J wait_end cell=0,4 waited=0.000000 outcome=backoff",
        "3.000 A J yielded reason=let-out-B from=0,3 to=1,3",
        "4.000 B  wait_end cell=0,3 waited=1.000000 outcome=granted",
        "6.000 A J replanned reason=backoff to=0,4 cells=3 length=2.000000",
        "8.000 A J completed at=0,4",
    ]
    assert moves(r) == [
        "A 0,0->0,1 0-1",
        "A 0,1->0,2 1-2",
        "A 0,2->0,3 2-3",
        "A 0,3->1,3 3-4",
        "B 0,4->0,3 4-5",
        "B 0,3->0,2 5-6",
        "A 1,3->0,3 6-7",
        "A 0,3->0,4 7-8",
    ]
