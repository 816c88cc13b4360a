"""Batteries under ``reservation``: the charging dwell booked with the trip, legs booked for an
AGV woken to charge, and cuts where an AGV passes at speed; exact logs of the cases found."""

from __future__ import annotations

from workshop_sim.analysis.check import check_results_dir
from workshop_sim.run.folder import run_scenario
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import event_lines
from workshop_sim.scenario.load import load_scenario_text

#: A charges on C (0,2) from 1 T; B's only way to its dropoff passes C, beside a pocket (1,2).
DWELL = """\
name: dwell
map: {grid: "......\\n##.###"}
battery: {capacity: 10, initial: 0.5, per_metre_empty: 0.1}
charging: {charge_below: 0.6, charge_until: 0.9}
stations: [{name: C, cell: [0, 2], kind: charger, charging: {power: 36}}]
agvs: [{id: A, start: [0, 3]}, {id: B, start: [0, 0], battery: {initial: 1}}]
tasks: [{id: J, dropoff: [0, 5], release: 5}]
coordination: {policy: reservation}
"""

#: A charges on C for 860 T; B could do its job on the shortest route, but not while
#: waiting out A's dwell at 3.6 kW standing.
HAND_BACK = (
    DWELL.replace(
        "initial: 0.5, per_metre_empty: 0.1}",
        "initial: 0.05, per_metre_empty: 0.1, standing_power: 3.6}",
    )
    .replace("charge_below: 0.6", "charge_below: 0.1")
    .replace("initial: 1}", "initial: 0.14}")
)

#: B waits for the charger A takes, where it stands: on 0,0, the dropoff of D's job.
WAIT = """\
name: wait
map: {grid: "......\\n......"}
battery: {capacity: 1, initial: 0.3, standing_power: 0.036}
charging: {charge_below: 0.4}
stations: [{name: C, cell: [0, 1], kind: charger, charging: {power: 20}}]
agvs:
  - {id: A, start: [0, 2]}
  - {id: B, start: [0, 0]}
  - {id: D, start: [1, 5], battery: {initial: 1}}
tasks: [{id: J, dropoff: [0, 0], release: 1}]
coordination: {policy: reservation}
"""

#: At 0 T A0 and A2 both find the charger free for an opportunity charge; A0 takes it and
#: its trip moves A2 aside, while A2, woken to charge, finds no charger free.
RACE = """\
name: race
seed: 51
map: {grid: "..#...\\n......\\n......\\n......\\n......"}
simulation: {replan_after: 3}
dispatch: {rule: nearest-task}
charging: {charge_below: 0.4, charge_until: 1.0, opportunity: true, choice: shortest-wait}
stations: [{name: C0, cell: [3, 5], kind: charger, charging: {power: 100}}]
agvs:
  - {id: A0, start: [2, 1], battery: {capacity: 2, initial: 0.6, per_metre_empty: 0.002,
     per_metre_loaded: 0.005}}
  - {id: A1, start: [0, 5], battery: {capacity: 1, per_metre_loaded: 0.01, standing_power: 0.036}}
  - {id: A2, start: [3, 3], battery: {capacity: 1, initial: 0.6, per_metre_loaded: 0.005,
     standing_power: 0.36}}
tasks: [{id: J0, pickup: [3, 3], dropoff: [2, 1], release: 1}]
coordination: {policy: reservation}
"""

#: A2 breaks down on 0,1 at 13 T while A0 passes 2,1 at speed on a route through 1,2 (the
#: random breakdown workshops' case: an accelerating vehicle, failures every 4 T).
BRAKING = """\
name: braking
map: {grid: ".....\\n.....\\n.....\\n....."}
vehicle: {turn_time: 1, acceleration: 1, deceleration: 2}
dispatch: {rule: task-order}
agvs:
  - {id: A0, start: [0, 0]}
  - {id: A1, start: [0, 2]}
  - {id: A2, start: [0, 1], failures: {mtbf: {constant: 4}, mttr: {constant: 4}, clock: clock}}
tasks:
  - {id: J0, pickup: [0, 2], dropoff: [1, 0]}
  - {id: J1, dropoff: [0, 0], agv: A0}
  - {id: J2, pickup: [0, 3], dropoff: [0, 0], release: 1}
  - {id: J3, pickup: [0, 0], dropoff: [0, 1]}
coordination: {policy: reservation}
"""

#: The job is done at 4.414 T while A1, on its way to the charger, passes 1,0 at speed: its
#: move on into 0,0 is not over when the run ends, so its last move written ends at speed.
IN_FLIGHT = """\
name: in-flight
map: {grid: "....\\n....\\n....\\n...."}
vehicle: {turn_time: 1, acceleration: 1, deceleration: 2}
battery: {capacity: 1, initial: 0.3, per_metre_loaded: 0.005}
charging: {charge_below: 0.2, charge_until: 0.8, opportunity: true}
stations: [{name: C0, cell: [0, 0], kind: charger, charging: {power: 20}}]
agvs: [{id: A0, start: [1, 0]}, {id: A1, start: [2, 0]}]
tasks: [{id: J0, dropoff: [0, 2]}]
simulation: {replan_after: 1}
coordination: {policy: reservation}
"""


def clean_run(text: str, tmp_path):
    """Run ``text``: every job done, check clean, nobody waits for a cell, no miss."""
    scenario = load_scenario_text(text)
    result = run_scenario(scenario, tmp_path / "run", plots=False)
    assert check_results_dir(tmp_path / "run") == []
    m = result.metrics
    assert m["unfinished_tasks"] == [] and m["conflict_wait_time"] == 0
    assert not [e for e in result.events if e.event in ("reservation_miss", "battery_empty")]
    return result


def test_the_charging_dwell_is_booked_with_the_trip_and_planned_around(tmp_path):
    # A's charge from 0.49 to 0.9 takes 410 T at 36 kW: booked at once, B's job is planned
    # at its release to wait until A's dwell ends and A steps aside into the pocket.
    r = clean_run(DWELL, tmp_path)
    assert event_lines(r) == [
        "0.000 A charge:C to_charger charger=C soc=0.500000",
        "1.000 A charge:C charge_start at=0,2 charger=C soc=0.490000",
        "5.000  J released priority=0.0",
        "5.000 B J assigned from=0,0 distance=5.000000 eta=10.000000",
        "5.000 B J planned reason=dropoff to=0,5 cells=6 length=411.000000 wait=406.000000",
        "6.000 B J planned_wait cell=0,1 until=412.000000",
        "411.000 A charge:C charge_end at=0,2 soc=0.900000",
        "411.000 A  yielded reason=aside-for-B from=0,2 to=1,2",
        "416.000 B J completed at=0,5",
    ]


def test_an_aside_booked_during_the_trip_to_the_charger_is_driven_after_the_charge(tmp_path):
    # B's job comes while A is still on its way: A's aside into the pocket is booked for
    # the end of its dwell, and A charges first (it used to stand out the dwell uncharged).
    r = clean_run(DWELL.replace("release: 5", "release: 0.5"), tmp_path)
    assert event_lines(r) == [
        "0.000 A charge:C to_charger charger=C soc=0.500000",
        "0.500  J released priority=0.0",
        "0.500 B J assigned from=0,0 distance=5.000000 eta=5.500000",
        "0.500 B J planned reason=dropoff to=0,5 cells=6 length=415.500000 wait=410.500000",
        "1.000 A charge:C charge_start at=0,2 charger=C soc=0.490000",
        "1.500 B J planned_wait cell=0,1 until=412.000000",
        "411.000 A charge:C charge_end at=0,2 soc=0.900000",
        "411.000 A  yielded reason=aside-for-B from=0,2 to=1,2",
        "416.000 B J completed at=0,5",
    ]


def test_a_job_whose_booked_schedule_leaves_too_little_charge_is_handed_back(tmp_path):
    # B's schedule waits 856 T for A's dwell: at the dropoff it would have 0.049 of its
    # charge, less than the way to the charger and half the reserve (0.055). It hands the
    # job back and charges first; A, charged, takes it.
    r = clean_run(HAND_BACK, tmp_path)
    assert event_lines(r) == [
        "0.000 A charge:C to_charger charger=C soc=0.050000",
        "1.000 A charge:C charge_start at=0,2 charger=C soc=0.040000",
        "5.000  J released priority=0.0",
        "5.000 B J assigned from=0,0 distance=5.000000 eta=10.000000",
        "5.000 B J planned reason=dropoff to=0,5 cells=6 length=861.000000 wait=856.000000",
        "5.000 B J requeued task=J",
        "5.000 B charge:C to_charger charger=C soc=0.139500",
        "5.000 B charge:C charger_wait_start charger=C at=0,0",
        "861.000 A charge:C charge_end at=0,2 soc=0.900000",
        "861.000 A J assigned from=0,2 distance=3.000000 eta=866.000000",
        "861.000 A J planned reason=dropoff to=0,5 cells=5 length=4.000000 wait=0.000000",
        "861.000 A  yielded reason=aside-for-B from=0,2 to=1,2",
        "861.000 B charge:C charger_wait_end charger=C waited=856.000000",
        "862.000 B charge:C planned_wait cell=0,1 until=864.000000",
        "865.000 B charge:C charge_start at=0,2 charger=C soc=0.033700",
        "866.000 A J completed at=0,5",
    ]


def test_an_agv_waiting_for_a_charger_is_moved_aside_like_a_parked_one(tmp_path):
    # B, parked where it waits, steps aside for D's job at once (held as a broken AGV
    # is, it used to block the job until A's charge ended at 109 T).
    r = clean_run(WAIT, tmp_path)
    assert event_lines(r) == [
        "0.000 A charge:C to_charger charger=C soc=0.300000",
        "0.000 B charge:C to_charger charger=C soc=0.300000",
        "0.000 B charge:C charger_wait_start charger=C at=0,0",
        "1.000  J released priority=0.0",
        "1.000 D J assigned from=1,5 distance=5.414214 eta=6.414214",
        "1.000 A charge:C charge_start at=0,1 charger=C soc=0.300000",
        "1.000 D J planned reason=dropoff to=0,0 cells=6 length=6.242641 wait=0.000000",
        "1.000 B  yielded reason=aside-for-D from=0,0 to=1,0",
        "7.243 D J completed at=0,0",
    ]


def test_an_agv_woken_to_charge_that_finds_no_charger_drives_its_aside_as_booked(tmp_path):
    # A2's aside for A0 is booked at 0 T while A2 is already woken (to charge): it drives
    # it when it parks again, at once, not when the next aside comes at 1 T.
    r = clean_run(RACE, tmp_path)
    assert event_lines(r, {"to_charger", "yielded", "charge_start", "completed"}) == [
        "0.000 A0 charge:C0 to_charger charger=C0 soc=0.600000",
        "0.000 A2  yielded reason=aside-for-A0 from=3,3 to=2,3",
        "1.000 A2  yielded reason=aside-for-A1 from=2,3 to=1,3",
        "4.414 A0 charge:C0 charge_start at=3,5 charger=C0 soc=0.595586",
        "7.243 A1 J0 completed at=2,1",
    ]


def test_a_cut_where_an_agv_passes_at_speed_counts_its_braking_time(tmp_path):
    # A0's bookings are cut at 2,1, which it was to pass at speed: it stops there
    # unforeseen (0.25 T of braking at 2 m/T^2) and its rest is booked from 14.414 T.
    r = clean_run(BRAKING, tmp_path)
    lines = event_lines(r, {"breakdown", "emergency_stop", "planned_wait", "planned"})
    at = lines.index("13.000 A2  breakdown at=0,1")
    assert lines[at : at + 4] == [
        "13.000 A2  breakdown at=0,1",
        "14.164 A0 J2 emergency_stop at=2,1",
        "14.164 A0 J2 planned_wait cell=2,1 until=14.414214",
        "14.414 A0 J2 planned reason=pickup to=0,3 cells=3 length=6.406854 wait=2.828427",
    ]


def test_an_agv_that_runs_empty_is_planned_round_and_gives_up_its_charger():
    # A, too far from the charger to reach it, runs empty on 0,2 on its way there (an
    # error, said so); B's job, booked after, goes round it instead of through 0,2.
    text = """\
name: strand
map: {grid: "......\\n......"}
battery: {capacity: 1, initial: 0.25, per_metre_empty: 0.1}
stations: [{name: C, cell: [0, 0], kind: charger, charging: {power: 100}}]
agvs:
  - {id: A, start: [0, 5]}
  - {id: B, start: [1, 0], battery: {initial: 1, per_metre_empty: 0.001, per_metre_loaded: 0.001}}
tasks: [{id: J, pickup: [0, 1], dropoff: [0, 3], release: 10}]
coordination: {policy: reservation}
"""
    result = simulate(load_scenario_text(text))
    assert event_lines(result) == [
        "0.000 A charge:C to_charger charger=C soc=0.250000",
        "3.000 A charge:C battery_empty at=0,2",
        "10.000  J released priority=0.0",
        "10.000 B J assigned from=1,0 distance=1.414214 eta=11.414214",
        "10.000 B J planned reason=pickup to=0,1 cells=2 length=1.414214 wait=0.000000",
        "11.414 B J planned reason=dropoff to=0,3 cells=3 length=2.828427 wait=0.000000",
        "14.243 B J completed at=0,3",
    ]
    assert result.metrics["conflict_wait_time"] == 0


def test_a_run_that_ends_while_an_agv_passes_a_cell_at_speed_checks_clean(tmp_path):
    result = clean_run(IN_FLIGHT, tmp_path)
    assert round([m for m in result.moves if m.agv == "A1"][-1].t_arrive, 6) == 3.25
    assert result.metrics["end_time"] < 4.5
