"""Congestion: a gridlock that used to make the reactive core re-plan for ever now clears."""

from workshop_sim.check import check_trace
from workshop_sim.sim import simulate
from workshop_sim.sim.testing import event_lines, tiny_scenario

# A one-cell corridor between two small yards; three AGVs queue in it eastwards and
# three westwards, head to head.  No AGV of the cycle (E1, W1) can move, nor can those
# next to it (E2, W2: queued behind them).
CORRIDOR = "...#####...\n...........\n...#####..."


def gridlock(until: float):
    return tiny_scenario(
        CORRIDOR,
        [
            ("E1", (1, 5)),
            ("E2", (1, 4)),
            ("E3", (1, 3)),
            ("W1", (1, 6)),
            ("W2", (1, 7)),
            ("W3", (1, 8)),
        ],
        [
            dict(id="J1", dropoff=(1, 10), agv="E1"),
            dict(id="J2", dropoff=(1, 9), agv="E2"),
            dict(id="J3", dropoff=(0, 10), agv="E3"),
            dict(id="J4", dropoff=(1, 0), agv="W1"),
            dict(id="J5", dropoff=(2, 0), agv="W2"),
            dict(id="J6", dropoff=(0, 0), agv="W3"),
        ],
        until=until,
    )


def test_a_corridor_gridlock_is_pushed_apart_and_every_job_completes():
    # Before issue 10 this cycle had no resolution (action=none every 3 T) and every AGV
    # re-planned every replan_after T until the cap: 5,336 plans and 0 jobs in 1,000 T,
    # 160,000 plans in 30,000 T.  A huge cap shows that the run now ends by itself.
    scenario = gridlock(until=1e6)
    result = simulate(scenario)
    assert event_lines(result, {"deadlock", "yielded", "completed"})[:6] == [
        "0.000 E1 J1 deadlock cycle=W1>E1>W1 victim=E1 action=push via=2,2 kind=gridlock",
        "0.000 E3 J3 yielded reason=deadlock from=1,3 to=0,1",
        "0.000 E2 J2 yielded reason=deadlock from=1,4 to=0,2",
        "0.000 E1 J1 yielded reason=deadlock from=1,5 to=2,2",
        "9.414 W1 J4 completed at=1,0",
        "9.414 E1 J1 deadlock cycle=E1>W2>E1 victim=E1 action=backoff via=1,1 kind=head-on",
    ]
    m = result.metrics
    assert m["tasks_completed"] == 6 and m["unfinished_tasks"] == []
    assert m["makespan"] < 40
    assert m["deadlocks_unresolved"] == 0
    assert result.run_info["planner"]["plans"] < 60
    assert check_trace(result.moves, scenario.grid, {a.id: a.start for a in scenario.agvs}) == []


def test_a_stand_off_that_can_never_clear_does_a_bounded_amount_of_work():
    # Two AGVs that must swap ends of a dead-end line: nobody can ever pass.  They give
    # way in turn, but each back-off pauses twice as long as the one before and each
    # fruitless wait doubles the patience, so up to the huge cap only a few hundred
    # events happen (before issue 10: one round every few T, about a million events).
    scenario = tiny_scenario(
        "....",
        [("A", (0, 1)), ("B", (0, 2))],
        [dict(id="J1", dropoff=(0, 3), agv="A"), dict(id="J2", dropoff=(0, 0), agv="B")],
        until=1e6,
    )
    result = simulate(scenario)
    m = result.metrics
    assert m["tasks_completed"] == 0 and m["end_time"] == 1e6
    assert m["deadlocks"] < 50
    assert result.run_info["planner"]["plans"] < 600
    assert len(result.events) < 1500
