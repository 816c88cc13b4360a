"""Batteries and breakdowns under ``pibt``: exact event logs.

AGVs that stand for long (broken down, or charging) are fixed obstacles that
the others are led round when a way round exists; an AGV waiting for a charger
is parked on its place and can be pushed aside; a job whose pickup is where its
AGV stands logs its dropoff leg as such (``check`` reads the load from it); an AGV
whose way came out longer than the shortest one hands its job back to charge first.
"""

from __future__ import annotations

from workshop_sim.analysis.check import check_results_dir
from workshop_sim.run.folder import run_scenario
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import event_lines, move_lines
from workshop_sim.scenario.load import load_scenario_text

#: An aisle along row 0 with a way round it along row 2; B breaks down on 0,2 at 0.5.
AISLE = """\
name: aisle
map: {grid: "GRID", connectivity: 4}
agvs:
  - {id: A, start: [0, 0]}
  - {id: B, start: [0, 2], failures: {mtbf: {constant: 0.5}, mttr: {constant: 50}, clock: clock}}
tasks: [{id: J, dropoff: [0, 4], release: 1, agv: A}]
coordination: {policy: pibt}
"""


def test_an_agv_goes_round_a_broken_one_on_its_aisle():
    r = simulate(load_scenario_text(AISLE.replace("GRID", ".....\\n.###.\\n.....")))
    # The 4 m along the aisle run through B's cell: A takes the 8 m round it instead of
    # waiting 49.5 T for the repair.
    assert event_lines(r) == [
        "0.500 B  breakdown at=0,2",
        "1.000  J released priority=0.0",
        "1.000 A J assigned from=0,0 distance=4.000000",
        "9.000 A J completed at=0,4",
    ]
    assert move_lines(r) == [
        "A 0,0->1,0 1-2",
        "A 1,0->2,0 2-3",
        "A 2,0->2,1 3-4",
        "A 2,1->2,2 4-5",
        "A 2,2->2,3 5-6",
        "A 2,3->2,4 6-7",
        "A 2,4->1,4 7-8",
        "A 1,4->0,4 8-9",
    ]


def test_with_no_way_round_an_agv_waits_behind_a_broken_one_until_the_repair():
    text = """\
name: corridor
map: {grid: "........", connectivity: 4}
agvs:
  - {id: A, start: [0, 0]}
  - {id: B, start: [0, 2], failures: {mtbf: {constant: 2.5}, mttr: {constant: 20}}}
tasks: [{id: K, dropoff: [0, 7], agv: B}, {id: J, dropoff: [0, 6], agv: A}]
coordination: {policy: pibt}
"""
    r = simulate(load_scenario_text(text))
    # B's failure falls due in its third move and takes effect at its arrival; A stands
    # behind it from 4 T until the repair and follows it through.
    assert event_lines(r) == [
        "0.000  K released priority=0.0",
        "0.000  J released priority=0.0",
        "0.000 B K assigned from=0,2 distance=5.000000",
        "0.000 A J assigned from=0,0 distance=6.000000",
        "3.000 B K breakdown at=0,5",
        "23.000 B K repaired at=0,5",
        "25.000 B K completed at=0,7",
        "26.000 A J completed at=0,6",
    ]
    assert move_lines(r)[6:] == [
        "A 0,3->0,4 3-4",
        "B 0,5->0,6 23-24",
        "A 0,4->0,5 24-25",
        "B 0,6->0,7 24-25",
        "A 0,5->0,6 25-26",
    ]


#: A charger in the aisle; A charges there from 1 T for 250 T, B's job runs past it.
CHARGING = """\
name: charging
map: {grid: ".....\\n.###.\\n.....", connectivity: 4}
battery: {capacity: 1, initial: 0.9, per_metre_empty: 0.01}
stations: [{name: C, cell: [0, 2], kind: charger, charging: {power: 3.6}}]
agvs:
  - {id: A, start: [0, 1], battery: {initial: 0.1}}
  - {id: B, start: [0, 0]}
tasks: [{id: J, dropoff: [0, 4], release: 2, agv: B}]
coordination: {policy: pibt}
"""


def test_an_agv_goes_round_a_charging_one(tmp_path):
    s = load_scenario_text(CHARGING)
    r = simulate(s)
    assert event_lines(r) == [
        "0.000 A charge:C to_charger charger=C soc=0.100000",
        "1.000 A charge:C charge_start at=0,2 charger=C soc=0.090000",
        "2.000  J released priority=0.0",
        "2.000 B J assigned from=0,0 distance=4.000000",
        "2.000 B J planned reason=dropoff to=0,4",
        "10.000 B J completed at=0,4",
    ]
    assert move_lines(r)[1:3] == ["B 0,0->1,0 2-3", "B 1,0->2,0 3-4"]
    run_scenario(s, tmp_path / "run", plots=False)
    assert check_results_dir(tmp_path / "run") == []


#: Both AGVs below charge_below at 0 on a 4 x 4 floor; B waits where it stands, beside
#: the charger, on A's shortest way to it.
QUEUE = """\
name: queue
map: {grid: "....\\n....\\n....\\n....", connectivity: 4}
battery: {capacity: 1, initial: 0.3, per_metre_loaded: 0.005}
stations: [{name: C, cell: [0, 2], kind: charger, charging: {power: 20}}]
agvs: [{id: A, start: [0, 0]}, {id: B, start: [0, 1]}]
tasks: [{id: J1, dropoff: [0, 0]}, {id: J0, dropoff: [3, 3], release: 300}]
charging: {charge_below: 0.4, charge_until: 0.8}
coordination: {policy: pibt}
"""


def test_an_agv_waiting_for_a_charger_is_gone_round(tmp_path):
    s = load_scenario_text(QUEUE)
    r = simulate(s)
    assert event_lines(r) == [
        "0.000  J1 released priority=0.0",
        "0.000 A J1 assigned from=0,0 distance=0.000000",
        "0.000 A J1 completed at=0,0",
        "0.000 A charge:C to_charger charger=C soc=0.300000",
        "0.000 B charge:C to_charger charger=C soc=0.300000",
        "0.000 B charge:C charger_wait_start charger=C at=0,1",
        "4.000 A charge:C charge_start at=0,2 charger=C soc=0.300000",
        "94.000 A charge:C charge_end at=0,2 soc=0.800000",
        "94.000 B charge:C charger_wait_end charger=C waited=94.000000",
        "97.000 B charge:C charge_start at=0,2 charger=C soc=0.300000",
        "187.000 B charge:C charge_end at=0,2 soc=0.800000",
        "300.000  J0 released priority=0.0",
        "300.000 A J0 assigned from=0,3 distance=3.000000",
        "300.000 A J0 planned reason=dropoff to=3,3",
        "303.000 A J0 completed at=3,3",
    ]
    # A goes round B (4 m, not 2); charged, it is pushed off the charger by B and parks
    # where it was pushed to (both keeping the charger as their goal, they would push each
    # other off it for ever).
    assert move_lines(r) == [
        "A 0,0->1,0 0-1",
        "A 1,0->1,1 1-2",
        "A 1,1->1,2 2-3",
        "A 1,2->0,2 3-4",
        "A 0,2->0,3 95-96",
        "B 0,1->0,2 96-97",
        "A 0,3->1,3 300-301",
        "A 1,3->2,3 301-302",
        "A 2,3->3,3 302-303",
    ]
    run_scenario(s, tmp_path / "run", plots=False)
    assert check_results_dir(tmp_path / "run") == []


def test_an_agv_waiting_for_a_charger_on_the_only_way_is_pushed_aside_and_waits_there():
    # B waits at 0,1, on A's only way to the charger: A pushes it into the pocket 1,1,
    # where it waits on (coming back each time would drain a waiter on a busy aisle).
    text = QUEUE.replace("....\\n....\\n....\\n....", ".....\\n#.###").replace(
        "cell: [0, 2]", "cell: [0, 3]"
    )
    r = simulate(load_scenario_text(text.replace("dropoff: [3, 3]", "dropoff: [0, 4]")))
    assert event_lines(r, {"charger_wait_start", "charger_wait_end", "charge_start"}) == [
        "0.000 B charge:C charger_wait_start charger=C at=0,1",
        "4.000 A charge:C charge_start at=0,3 charger=C soc=0.300000",
        "94.000 B charge:C charger_wait_end charger=C waited=94.000000",
        "98.000 B charge:C charge_start at=0,3 charger=C soc=0.300000",
    ]
    assert move_lines(r)[:6] == [
        "B 0,1->1,1 0-1",
        "A 0,0->0,1 1-2",
        "A 0,1->0,2 2-3",
        "A 0,2->0,3 3-4",
        "B 1,1->0,1 94-95",
        "B 0,1->0,2 95-96",
    ]


def test_a_job_picked_up_where_its_agv_stands_is_loaded_from_its_dropoff_leg(tmp_path):
    # A's pickup is its start: the only leg is the dropoff's, and check drains it loaded.
    text = QUEUE.replace("charge_below: 0.4", "charge_below: 0.2").replace(
        "tasks: [{id: J1, dropoff: [0, 0]}, {id: J0, dropoff: [3, 3], release: 300}]",
        "tasks: [{id: J, pickup: [0, 0], dropoff: [0, 3]}]",
    )
    s = load_scenario_text(text)
    r = simulate(s)
    assert event_lines(r) == [
        "0.000  J released priority=0.0",
        "0.000 A J assigned from=0,0 distance=0.000000",
        "0.000 A J planned reason=dropoff to=0,3",
        "4.000 A J completed at=0,3",  # B, parked on 0,1, steps aside first
    ]
    run_scenario(s, tmp_path / "run", plots=False)
    assert check_results_dir(tmp_path / "run") == []


#: B breaks down at 0,2 on A's shortest way; A has the charge for that way (4 m) and the
#: 6 m from the dropoff to the charger, with the reserve of 0.03: 0.13 at 0.01 per metre.
DETOUR = """\
name: detour
map: {grid: ".....\\n.###.\\n.....", connectivity: 4}
battery: {capacity: 1, initial: 0.13, per_metre_empty: 0.01}
stations: [{name: C, cell: [2, 0], kind: charger, charging: {power: 36}}]
agvs:
  - {id: A, start: [0, 0]}
  - id: B
    start: [0, 2]
    battery: {initial: 1}
    failures: {mtbf: {constant: 0.5}, mttr: {constant: 200}, clock: clock}
tasks:
  - {id: J, dropoff: [0, 4], release: 1, agv: A}
  - {id: K, dropoff: [2, 4], release: 150, agv: A}
charging: {reserve: 0.03, charge_below: 0.1}
coordination: {policy: pibt}
"""


def test_an_agv_whose_detour_ate_half_its_reserve_hands_its_job_back(tmp_path):
    s = load_scenario_text(DETOUR)
    r = simulate(s)
    # Led round B, A is on 1,4 after 7 m with 0.06: below the 5 m from there to the charger
    # and half the reserve (0.065).  It hands J back and charges first; delivering J it
    # would have been left 0.05 at the dropoff, 6 m from the charger, and run empty.
    assert event_lines(r) == [
        "0.500 B  breakdown at=0,2",
        "1.000  J released priority=0.0",
        "1.000 A J assigned from=0,0 distance=4.000000",
        "1.000 A J planned reason=dropoff to=0,4",
        "8.000 A J requeued task=J",
        "8.000 A charge:C to_charger charger=C soc=0.060000",
        "13.000 A charge:C charge_start at=2,0 charger=C soc=0.010000",
        "102.000 A charge:C charge_end at=2,0 soc=0.900000",
        "102.000 A J assigned from=2,0 distance=6.000000",
        "102.000 A J planned reason=dropoff to=0,4",
        "108.000 A J completed at=0,4",
        "150.000  K released priority=0.0",
        "150.000 A K assigned from=0,4 distance=2.000000",
        "150.000 A K planned reason=dropoff to=2,4",
        "152.000 A K completed at=2,4",
    ]
    assert move_lines(r)[5:8] == ["A 2,3->2,4 6-7", "A 2,4->1,4 7-8", "A 1,4->2,4 8-9"]
    run_scenario(s, tmp_path / "run", plots=False)
    assert check_results_dir(tmp_path / "run") == []
