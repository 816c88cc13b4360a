"""The reactive core drives the vehicle model: turns, handling, acceleration, emergency stops.

Tiny workshops with their whole event logs and moves, in the style of SimPy's
own tests.  Each results folder must also pass ``check``.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import pytest

from workshop_sim.analysis.check import check_results_dir
from workshop_sim.run.folder import run_scenario
from workshop_sim.run.simulation import SimulationResult, simulate
from workshop_sim.run.testing import event_lines, move_lines, timed_scenario
from workshop_sim.scenario.load import load_scenario_text
from workshop_sim.scenario.model import Scenario
from workshop_sim.vehicle.durations import Duration
from workshop_sim.vehicle.model import VehicleModel


def workshop(
    grid: str,
    agvs: list[tuple[str, tuple[int, int]]],
    tasks: list[dict[str, Any]],
    handling: dict[tuple[int, int], float] | None = None,
    **vehicle: float,
) -> Scenario:
    """A 4-connected tiny workshop with a vehicle model and stations that handle in constant T."""
    return timed_scenario(grid, agvs, tasks, handling, **vehicle)


def checked(scenario: Scenario, tmp_path) -> SimulationResult:
    """Run ``scenario`` into a folder and require ``check`` to find nothing wrong."""
    result = run_scenario(scenario, tmp_path / "out", plots=False)
    assert check_results_dir(tmp_path / "out") == []
    return result


def test_a_turn_of_90_then_180_degrees_stops_the_agv_on_its_cell(tmp_path):
    # Facing east at the start: south is 90 degrees away (2 T), then north 180 (4 T).
    s = workshop(
        "...\n...",
        [("A", (0, 0))],
        [dict(id="J1", dropoff=(1, 0)), dict(id="J2", dropoff=(0, 0), release=1)],
        turn_time=2.0,
    )
    r = checked(s, tmp_path)
    assert event_lines(r) == [
        "0.000  J1 released priority=0",
        "0.000 A J1 assigned from=0,0 distance=1.000000",
        "0.000 A J1 planned reason=dropoff to=1,0 cells=2 length=3.000000",
        "0.000 A J1 turn_start at=0,0 from=E to=S",
        "1.000  J2 released priority=0",
        "2.000 A J1 turn_end at=0,0 heading=S",
        "3.000 A J1 completed at=1,0",
        "3.000 A J2 assigned from=1,0 distance=1.000000",
        "3.000 A J2 planned reason=dropoff to=0,0 cells=2 length=5.000000",
        "3.000 A J2 turn_start at=1,0 from=S to=N",
        "7.000 A J2 turn_end at=1,0 heading=N",
        "8.000 A J2 completed at=0,0",
    ]
    assert move_lines(r) == ["A 0,0->1,0 2-3", "A 1,0->0,0 7-8"]
    # 6 of the 8 T turning, 2 driving (both jobs are dropoff legs: loaded).
    assert (r.metrics["turning_time"], r.metrics["handling_time"]) == (6.0, 0.0)
    assert r.metrics["per_agv"]["A"]["utilisation"] == {
        "moving_loaded": 0.25,
        "moving_empty": 0.0,
        "handling": 0.0,
        "turning": 0.75,
        "waiting": 0.0,
        "idle": 0.0,
        "charging": 0.0,
        "to_charger": 0.0,
        "broken": 0.0,
    }


def test_no_turn_when_turning_is_free():
    s = workshop("...\n...", [("A", (0, 0))], [dict(id="J", dropoff=(1, 0))])
    r = simulate(s)
    assert [e.event for e in r.events] == ["released", "assigned", "planned", "completed"]
    assert move_lines(r) == ["A 0,0->1,0 0-1"]


def test_handling_at_pickup_and_dropoff_holds_the_agv_and_completes_when_unloaded(tmp_path):
    s = workshop(
        ".....",
        [("A", (0, 0))],
        [dict(id="J", pickup=(0, 1), dropoff=(0, 4))],
        handling={(0, 1): 3.0, (0, 4): 5.0},
    )
    r = checked(s, tmp_path)
    assert event_lines(r) == [
        "0.000  J released priority=0",
        "0.000 A J assigned from=0,0 distance=1.000000",
        "0.000 A J planned reason=pickup to=0,1 cells=2 length=1.000000",
        "1.000 A J load_start at=0,1 duration=3.000000",
        "4.000 A J load_end at=0,1",
        "4.000 A J planned reason=dropoff to=0,4 cells=4 length=3.000000",
        "7.000 A J unload_start at=0,4 duration=5.000000",
        "12.000 A J unload_end at=0,4",
        "12.000 A J completed at=0,4",
    ]
    assert move_lines(r) == ["A 0,0->0,1 0-1", "A 0,1->0,2 4-5", "A 0,2->0,3 5-6", "A 0,3->0,4 6-7"]
    assert r.metrics["makespan"] == 12.0
    assert r.metrics["handling_time"] == r.metrics["per_agv"]["A"]["handling_time"] == 8.0
    assert r.metrics["utilisation_handling"] == 8 / 12
    assert r.metrics["utilisation_moving_empty"] == 1 / 12  # to the pickup
    assert r.metrics["utilisation_moving_loaded"] == 3 / 12
    assert r.metrics["utilisation_waiting"] == r.metrics["utilisation_idle"] == 0.0


def test_a_task_handles_with_its_own_figure_before_its_stations():
    s = workshop("...", [("A", (0, 0))], [dict(id="J", dropoff=(0, 2))], handling={(0, 2): 5.0})
    task = dataclasses.replace(s.tasks[0], dropoff_handling=Duration.constant(1.5))
    r = simulate(dataclasses.replace(s, tasks=(task,)))
    assert event_lines(r, {"unload_start", "unload_end", "completed"}) == [
        "2.000 A J unload_start at=0,2 duration=1.500000",
        "3.500 A J unload_end at=0,2",
        "3.500 A J completed at=0,2",
    ]


def test_accelerate_cruise_decelerate_over_five_cells(tmp_path):
    v, a, b = 1.0, 1.0, 2.0  # m/T, m/T^2; v^2/2a + v^2/2b = 0.75 m fits in a 1 m cell
    s = workshop(
        "......", [("A", (0, 0))], [dict(id="J", dropoff=(0, 5))], acceleration=a, deceleration=b
    )
    r = checked(s, tmp_path)
    # By hand, from the trapezoid: accelerating takes v/a = 1 T over v^2/2a = 0.5 m, so the
    # first centre (1 m) is passed at 1 + 0.5 = 1.5 T; cruising takes 1 T a cell; braking
    # takes v/b = 0.5 T over v^2/2b = 0.25 m, so the last cell takes 0.75 + 0.5 = 1.25 T.
    accelerate = v / a + (1.0 - v * v / (2 * a)) / v
    brake = (1.0 - v * v / (2 * b)) / v + v / b
    entries = [0.0, accelerate]
    for _ in range(3):
        entries.append(entries[-1] + 1.0 / v)
    entries.append(entries[-1] + brake)
    assert entries == [0.0, 1.5, 2.5, 3.5, 4.5, 5.75]
    assert [(m.t_depart, m.t_arrive) for m in r.moves] == list(itertools.pairwise(entries))
    # The whole run is D/v + v/2a + v/2b, as the motion model says.
    assert entries[-1] == 5 / v + v / (2 * a) + v / (2 * b)
    assert event_lines(r) == [
        "0.000  J released priority=0",
        "0.000 A J assigned from=0,0 distance=5.000000",
        "0.000 A J planned reason=dropoff to=0,5 cells=6 length=5.750000",
        "5.750 A J completed at=0,5",
    ]


def test_an_agv_waits_behind_an_unloading_agv(tmp_path):
    # A unloads on the corridor cell B has to pass; B waits until A is done and has
    # moved aside into the pocket below.
    s = workshop(
        ".....\n##.##",
        [("A", (0, 1)), ("B", (0, 0))],
        [dict(id="J1", dropoff=(0, 2)), dict(id="J2", dropoff=(0, 4), release=0.5)],
        handling={(0, 2): 4.0},
    )
    r = checked(s, tmp_path)
    assert event_lines(r) == [
        "0.000  J1 released priority=0",
        "0.000 A J1 assigned from=0,1 distance=1.000000",
        "0.000 A J1 planned reason=dropoff to=0,2 cells=2 length=1.000000",
        "0.500  J2 released priority=0",
        "0.500 B J2 assigned from=0,0 distance=4.000000",
        "0.500 B J2 planned reason=dropoff to=0,4 cells=5 length=4.000000",
        "0.500 B J2 wait_start cell=0,1 holder=A",
        "1.000 A J1 unload_start at=0,2 duration=4.000000",
        "1.000 B J2 wait_end cell=0,1 waited=0.500000 outcome=granted",
        "2.000 B J2 wait_start cell=0,2 holder=A",
        "5.000 A J1 unload_end at=0,2",
        "5.000 A J1 completed at=0,2",
        "5.000 B J2 wait_end cell=0,2 waited=3.000000 outcome=timeout",
        "5.000 B J2 replanned reason=timeout to=0,4 cells=4 length=3.000000",
        "5.000 B J2 wait_start cell=0,2 holder=A",
        "5.000 A  yielded reason=parked for=B from=0,2 to=1,2",
        "6.000 B J2 wait_end cell=0,2 waited=1.000000 outcome=granted",
        "9.000 B J2 completed at=0,4",
    ]
    assert move_lines(r) == [
        "A 0,1->0,2 0-1",
        "B 0,0->0,1 1-2",
        "A 0,2->1,2 5-6",
        "B 0,1->0,2 6-7",
        "B 0,2->0,3 7-8",
        "B 0,3->0,4 8-9",
    ]


def test_an_unforeseen_stop_is_an_emergency_stop(tmp_path):
    # A passes (0, 1) at speed and finds (0, 2) held by the parked B: it stops at once.
    s = workshop(
        ".....\n##.##",
        [("A", (0, 0)), ("B", (0, 2))],
        [dict(id="J", dropoff=(0, 4), agv="A")],
        acceleration=1.0,
        deceleration=1.0,
    )
    r = checked(s, tmp_path)
    assert event_lines(r) == [
        "0.000  J released priority=0",
        "0.000 A J assigned from=0,0 distance=4.000000",
        "0.000 A J planned reason=dropoff to=0,4 cells=5 length=5.000000",
        "1.500 A J emergency_stop at=0,1",
        "1.500 A J wait_start cell=0,2 holder=B",
        "1.500 B  yielded reason=parked for=A from=0,2 to=1,2",
        "3.500 A J wait_end cell=0,2 waited=2.000000 outcome=granted",
        "7.500 A J completed at=0,4",
    ]
    assert r.metrics["emergency_stops"] == r.metrics["per_agv"]["A"]["emergency_stops"] == 1
    # 1 + 1/2 from a stop; B's aside is a whole run (1 + 1/2 + 1/2); A starts again from a
    # stop (1.5), cruises (1) and brakes into its goal (1.5).
    assert move_lines(r) == [
        "A 0,0->0,1 0-1.5",
        "B 0,2->1,2 1.5-3.5",
        "A 0,1->0,2 3.5-5",
        "A 0,2->0,3 5-6",
        "A 0,3->0,4 6-7.5",
    ]


def test_an_emergency_stop_stands_out_its_braking_time(tmp_path):
    # B leaves (0, 3) for the pocket below while A brakes hard at (0, 2): granted the cell
    # at 2.425, A still stands until v / 2b = 0.8 T after its stop.
    s = workshop(
        "......\n###.##",
        [("A", (0, 0)), ("B", (0, 3))],
        [dict(id="J", dropoff=(0, 5), agv="A"), dict(id="K", dropoff=(1, 3), agv="B", release=0.5)],
        acceleration=4.0,
        deceleration=0.625,
    )
    r = checked(s, tmp_path)
    assert event_lines(r) == [
        "0.000  J released priority=0",
        "0.000 A J assigned from=0,0 distance=5.000000",
        "0.000 A J planned reason=dropoff to=0,5 cells=6 length=5.925000",
        "0.500  K released priority=0",
        "0.500 B K assigned from=0,3 distance=1.000000",
        "0.500 B K planned reason=dropoff to=1,3 cells=2 length=1.925000",
        "2.125 A J emergency_stop at=0,2",
        "2.125 A J wait_start cell=0,3 holder=B",
        "2.425 B K completed at=1,3",
        "2.425 A J wait_end cell=0,3 waited=0.300000 outcome=granted",
        "6.850 A J completed at=0,5",
    ]
    start, cruise, brake = 1 + 1 / 8, 1.0, 1 + 0.8
    expected = [
        ("A", 0.0, start),
        ("A", start, start + cruise),
        ("B", 0.5, 0.5 + start + 0.8),
        ("A", 2.125 + 0.8, 2.125 + 0.8 + start),
        ("A", 2.925 + start, 2.925 + start + cruise),
        ("A", 2.925 + start + cruise, 2.925 + start + cruise + brake),
    ]
    assert [(m.agv, m.t_depart, m.t_arrive) for m in r.moves] == [
        (agv, pytest.approx(t0), pytest.approx(t1)) for agv, t0, t1 in expected
    ]


@pytest.mark.parametrize("policy", ["none", "load-balancing"])
def test_the_load_balancer_reads_the_timetable_of_a_turning_agv(policy):
    s = workshop(
        "....\n....\n....",
        [("A", (0, 0)), ("B", (2, 3))],
        [dict(id="J1", pickup=(2, 0), dropoff=(0, 3)), dict(id="J2", dropoff=(0, 0))],
        handling={(2, 0): 1.0, (0, 3): 1.0},
        turn_time=1.0,
        acceleration=1.0,
        deceleration=1.0,
    )
    s = dataclasses.replace(s, coordination=dataclasses.replace(s.coordination, policy=policy))
    r = simulate(s)
    assert r.metrics["tasks_completed"] == 2


TIMED = """
name: timed
map: {{grid: "....."}}
stations: [{{name: M, cell: [0, 4], handling_time: {{uniform: [1, 2]}}}}]
agvs: [{{id: A, start: [0, 0], heading: S}}]
tasks: [{{id: J, dropoff: [0, 4]}}]
vehicle: {{turn_time: 1, acceleration: 2, deceleration: 2}}
coordination: {{policy: {policy}}}
"""


@pytest.mark.parametrize("policy", ["none", "load-balancing"])
def test_the_reactive_policies_accept_the_whole_vehicle_model(policy, tmp_path):
    s = load_scenario_text(TIMED.format(policy=policy))
    assert s.vehicle_features() == ["turning", "acceleration", "handling"]
    r = checked(s, tmp_path)
    # Facing south, the AGV turns east (1 T), runs 4 cells (4 + 1/4 + 1/4 T), unloads.
    unload = float(next(e.fields["duration"] for e in r.events if e.event == "unload_start"))
    assert 1 <= unload <= 2
    assert r.metrics["makespan"] == pytest.approx(1 + 4.5 + unload)


def test_the_worked_example_of_the_simulation_docs(tmp_path):
    # docs/simulation.md, "The motion model: a worked example": load 3 T, turn N -> E 2 T,
    # the run to (0, 4) accelerating, cruising and braking, unload 2 T.
    s = workshop(
        ".....",
        [("A", (0, 0))],
        [dict(id="J", pickup=(0, 0), dropoff=(0, 4))],
        handling={(0, 0): 3.0, (0, 4): 2.0},
        turn_time=2.0,
        acceleration=1.0,
        deceleration=2.0,
    )
    s = dataclasses.replace(s, agvs=(dataclasses.replace(s.agvs[0], heading=0),))
    r = checked(s, tmp_path)
    assert event_lines(r) == [
        "0.000  J released priority=0",
        "0.000 A J assigned from=0,0 distance=0.000000",
        "0.000 A J load_start at=0,0 duration=3.000000",
        "3.000 A J load_end at=0,0",
        "3.000 A J planned reason=dropoff to=0,4 cells=5 length=6.750000",
        "3.000 A J turn_start at=0,0 from=N to=E",
        "5.000 A J turn_end at=0,0 heading=E",
        "9.750 A J unload_start at=0,4 duration=2.000000",
        "11.750 A J unload_end at=0,4",
        "11.750 A J completed at=0,4",
    ]
    assert move_lines(r) == [
        "A 0,0->0,1 5-6.5",
        "A 0,1->0,2 6.5-7.5",
        "A 0,2->0,3 7.5-8.5",
        "A 0,3->0,4 8.5-9.75",
    ]


def test_the_planner_weighs_the_turns_from_the_agvs_heading(tmp_path):
    # Facing south, south-then-east turns once (2 T); east-then-south, the geometric
    # search's pick among the equal-length routes, would turn twice (4 T).
    s = workshop(
        "...\n...\n...",
        [("A", (0, 0))],
        [dict(id="J", dropoff=(2, 2))],
        turn_time=2.0,
    )
    s = dataclasses.replace(s, agvs=(dataclasses.replace(s.agvs[0], heading=4),))
    r = checked(s, tmp_path)
    assert event_lines(r) == [
        "0.000  J released priority=0",
        "0.000 A J assigned from=0,0 distance=4.000000",
        "0.000 A J planned reason=dropoff to=2,2 cells=5 length=6.000000",
        "2.000 A J turn_start at=2,0 from=S to=E",
        "4.000 A J turn_end at=2,0 heading=E",
        "6.000 A J completed at=2,2",
    ]
    assert move_lines(r) == [
        "A 0,0->1,0 0-1",
        "A 1,0->2,0 1-2",
        "A 2,0->2,1 4-5",
        "A 2,1->2,2 5-6",
    ]
    free = simulate(dataclasses.replace(s, vehicle=VehicleModel()))
    assert move_lines(free)[0] == "A 0,0->0,1 0-1"


def test_a_parked_agv_let_out_of_a_dead_end_waits_out_its_blockers_turns(tmp_path):
    # A0 is parked in the dead end (0, 0) that every job drops off in.  A1 and A2 queue
    # at its only exit and are told to back off; each must turn 180 degrees first (4 T),
    # and A0 waits that long for the exit instead of timing out and letting them back in.
    s = workshop(
        ".#..\n....\n....\n....",
        [("A0", (0, 0)), ("A1", (0, 2)), ("A2", (0, 3))],
        [dict(id=f"J{i}", dropoff=(0, 0)) for i in range(4)],
        turn_time=2.0,
    )
    s = dataclasses.replace(s, simulation=dataclasses.replace(s.simulation, replan_after=1.0))
    r = checked(s, tmp_path)
    assert r.metrics["unfinished_tasks"] == [] and r.metrics["end_time"] == 42.0
    lines = event_lines(r)
    assert "9.000 A0  yielded reason=parked for=A1 from=0,0 to=2,0" in lines
    assert "9.000 A1 J1 yielded reason=let-out-A0 from=1,0 to=2,1" in lines
