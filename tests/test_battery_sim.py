"""Batteries in the reactive core: exact event logs of charging, and random battery workshops."""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import networkx as nx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workshop_sim.analysis.check import check_results_dir
from workshop_sim.policies.registry import POLICIES
from workshop_sim.run.folder import run_scenario
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import (
    documented_features,
    event_lines,
    move_lines,
    random_workshops,
    registered_features,
)
from workshop_sim.scenario.load import load_scenario_text
from workshop_sim.scenario.model import (
    DISPATCH_RULES,
    CoordinationSpec,
    DispatchSpec,
    Scenario,
    Station,
)
from workshop_sim.vehicle.battery import Battery, ChargeCurve, ChargingStrategy

#: One AGV, a charger at the west end, a job from 0,3 to 0,6: 2 m empty at 0.01 of the
#: charge per metre, 3 m loaded at 0.02, then 6 m back to the charger at 0.01, and the
#: reserve of 0.05: it needs 0.19 of its charge.
ONE = """\
name: one
map: {grid: "........"}
battery: {capacity: 10, initial: INITIAL, per_metre_empty: 0.1, per_metre_loaded: 0.2}
stations: [{name: C, cell: [0, 0], kind: charger, charging: {power: 90}}]
agvs: [{id: A, start: [0, 1]}]
tasks: [{id: J, pickup: [0, 3], dropoff: [0, 6]}]
"""


def test_an_agv_that_could_not_finish_its_job_charges_first():
    r = simulate(load_scenario_text(ONE.replace("INITIAL", "0.15")))
    # 0.14 on arrival; 7.6 kWh at 90 kW take 304 T.
    assert event_lines(r) == [
        "0.000  J released priority=0.0",
        "0.000 A charge:C to_charger charger=C soc=0.150000",
        "0.000 A charge:C planned reason=charger to=0,0 cells=2 length=1.000000",
        "1.000 A charge:C charge_start at=0,0 charger=C soc=0.140000",
        "305.000 A charge:C charge_end at=0,0 soc=0.900000",
        "305.000 A J assigned from=0,0 distance=3.000000",
        "305.000 A J planned reason=pickup to=0,3 cells=4 length=3.000000",
        "308.000 A J planned reason=dropoff to=0,6 cells=4 length=3.000000",
        "311.000 A J completed at=0,6",
    ]
    assert move_lines(r) == [
        "A 0,1->0,0 0-1",
        "A 0,0->0,1 305-306",
        "A 0,1->0,2 306-307",
        "A 0,2->0,3 307-308",
        "A 0,3->0,4 308-309",
        "A 0,4->0,5 309-310",
        "A 0,5->0,6 310-311",
    ]


def test_an_agv_with_charge_enough_takes_the_job_at_once():
    r = simulate(load_scenario_text(ONE.replace("INITIAL", "0.2")))
    assert event_lines(r, {"assigned", "completed", "to_charger"}) == [
        "0.000 A J assigned from=0,1 distance=2.000000",
        "5.000 A J completed at=0,6",
        # 0.2 - 0.02 - 0.06 = 0.12 after the job, below charge_below: it charges.
        "5.000 A charge:C to_charger charger=C soc=0.120000",
    ]


#: Two AGVs below charge_below at time 0, one charger with one queue cell.
TWO = """\
name: two
map: {grid: "......\\n......"}
battery: {capacity: 10, initial: 0.25, per_metre_empty: 0.1, standing_power: 0.36}
stations: [{name: C, cell: [0, 0], kind: charger, charging: {power: 100}, queue: [[1, 0]]}]
agvs: [{id: A, start: [0, 2]}, {id: B, start: [1, 3]}]
tasks: [{id: J, dropoff: [0, 5], release: 600}]
"""


def test_two_agvs_queue_for_one_charger():
    r = simulate(load_scenario_text(TWO))
    # B waits on the queue cell 1,0 while A charges 0.23 -> 0.9 (6.7 kWh at 100 kW:
    # 241.2 T); A, parked on the charger, moves aside for B.  B stood 241.2 T at
    # 0.36 kW and drove 4 m: 0.25 - 0.04 - 0.0024 ... = 0.207588.
    assert event_lines(r) == [
        "0.000 A charge:C to_charger charger=C soc=0.250000",
        "0.000 A charge:C planned reason=charger to=0,0 cells=3 length=2.000000",
        "0.000 B charge:C to_charger charger=C soc=0.250000",
        "0.000 B charge:C planned reason=charger-queue to=1,0 cells=4 length=3.000000",
        "2.000 A charge:C charge_start at=0,0 charger=C soc=0.230000",
        "3.000 B charge:C charger_wait_start charger=C at=1,0",
        "243.200 A charge:C charge_end at=0,0 soc=0.900000",
        "243.200 B charge:C charger_wait_end charger=C waited=240.200000",
        "243.200 B charge:C planned reason=charger to=0,0 cells=2 length=1.000000",
        "243.200 B charge:C wait_start cell=0,0 holder=A",
        "243.200 A  yielded reason=parked for=B from=0,0 to=0,1",
        "244.200 B charge:C wait_end cell=0,0 waited=1.000000 outcome=granted",
        "245.200 B charge:C charge_start at=0,0 charger=C soc=0.207588",
        "494.468 B charge:C charge_end at=0,0 soc=0.900000",
        "600.000  J released priority=0.0",
        "600.000 A J assigned from=0,1 distance=4.000000",
        "600.000 A J planned reason=dropoff to=0,5 cells=5 length=4.000000",
        "604.000 A J completed at=0,5",
    ]
    assert move_lines(r)[:6] == [
        "A 0,2->0,1 0-1",
        "B 1,3->1,2 0-1",
        "A 0,1->0,0 1-2",
        "B 1,2->1,1 1-2",
        "B 1,1->1,0 2-3",
        "A 0,0->0,1 243.2-244.2",
    ]


def test_without_a_queue_cell_the_agv_waits_where_it_stands():
    r = simulate(load_scenario_text(TWO.replace(", queue: [[1, 0]]", "")))
    assert event_lines(r, {"charger_wait_start"}) == [
        "0.000 B charge:C charger_wait_start charger=C at=1,3"
    ]


def test_opportunity_charging_gives_way_to_a_job():
    text = (
        TWO.replace("initial: 0.25", "initial: 0.5")
        .replace(
            "agvs: [{id: A, start: [0, 2]}, {id: B, start: [1, 3]}]",
            "agvs: [{id: A, start: [0, 2]}]",
        )
        .replace("release: 600", "release: 50")
        + "charging: {opportunity: true}\n"
    )
    r = simulate(load_scenario_text(text))
    assert event_lines(
        r, {"to_charger", "charge_start", "charge_end", "assigned", "completed"}
    ) == [
        "0.000 A charge:C to_charger charger=C soc=0.500000",
        "2.000 A charge:C charge_start at=0,0 charger=C soc=0.480000",
        # Charging while idle ends when the job comes: 48 T at 100 kW add 0.133333.
        "50.000 A J assigned from=0,0 distance=5.000000",
        "50.000 A charge:C charge_end at=0,0 soc=0.613333",
        "55.000 A J completed at=0,5",
    ]


def test_an_agv_whose_charge_would_not_last_its_wait_charges_first():
    # When A's charge ends at 253 T, C (0.0505 then) would stand B's charge (234 T) at
    # 0.36 kW behind B and keep less than the reserve (0.05): it goes first.
    text = """\
name: three
map: {grid: "......\\n......"}
battery: {capacity: 10, initial: 0.25, standing_power: 0.36}
stations: [{name: C, cell: [0, 0], kind: charger, charging: {power: 100}}]
agvs:
  - {id: A, start: [0, 1], battery: {initial: 0.2}}
  - {id: B, start: [1, 1]}
  - {id: C, start: [0, 3], battery: {initial: INITIAL}}
tasks: [{id: J, dropoff: [1, 5], release: 2000}]
"""
    kinds = {"charge_start"}
    urgent = simulate(load_scenario_text(text.replace("INITIAL", "0.053")))
    assert event_lines(urgent, kinds) == [
        "1.000 A charge:C charge_start at=0,0 charger=C soc=0.200000",
        "257.000 C charge:C charge_start at=0,0 charger=C soc=0.050460",
        "565.249 B charge:C charge_start at=0,0 charger=C soc=0.244362",
    ]
    # With 0.1 it outlasts the wait: arrival order.
    calm = simulate(load_scenario_text(text.replace("INITIAL", "0.1")))
    assert [line.split()[1] for line in event_lines(calm, kinds)] == ["A", "B", "C"]


def test_an_agv_that_runs_empty_gives_up_its_charger():
    # B, granted the charger first, runs empty on its way there (an error, said so): C,
    # waiting next, takes the charger instead of waiting for ever.
    text = """\
name: strand
map: {grid: "......\\n......"}
battery: {capacity: 1, initial: 0.2, per_metre_empty: 0.01}
stations: [{name: C, cell: [0, 0], kind: charger, charging: {power: 36}}]
agvs:
  - {id: A, start: [0, 1]}
  - {id: B, start: [1, 3], battery: {initial: 0.085, standing_power: 3.6}}
  - {id: C, start: [0, 4]}
tasks: [{id: J, dropoff: [1, 5], release: 500}]
"""
    r = simulate(load_scenario_text(text))
    assert event_lines(r, {"charger_wait_end", "charge_start", "battery_empty"}) == [
        "1.000 A charge:C charge_start at=0,0 charger=C soc=0.190000",
        "72.000 B charge:C charger_wait_end charger=C waited=72.000000",
        "73.414 B charge:C battery_empty at=0,2",
        "73.414 C charge:C charger_wait_end charger=C waited=73.414214",
        "82.243 C charge:C charge_start at=0,0 charger=C soc=0.151716",
    ]


def test_shortest_wait_takes_the_charger_free_sooner():
    # Both chargers are taken when B decides: A charges 0.01 -> 0.9 at C1 (3204 T), D
    # 0.29 -> 0.9 at C2 (2196 T).  nearest-free queues B for the nearer C1; shortest-wait
    # for C2, 7 m away but free 1008 T sooner.
    text = """\
name: w
map: {grid: "..........\\n.........."}
battery: {capacity: 10, initial: 0.25}
stations:
  - {name: C1, cell: [0, 0], kind: charger, charging: {power: 10}}
  - {name: C2, cell: [0, 9], kind: charger, charging: {power: 10}}
agvs:
  - {id: A, start: [0, 1], battery: {initial: 0.01}}
  - {id: D, start: [0, 8], battery: {initial: 0.29}}
  - {id: B, start: [0, 2]}
tasks: [{id: J, dropoff: [1, 5], release: 6000}]
simulation: {until: 10000}
charging: {choice: CHOICE}
"""
    kinds = {"to_charger", "charger_wait_end", "charge_start", "charge_end"}
    nearest = simulate(load_scenario_text(text.replace("CHOICE", "nearest-free")))
    shortest = simulate(load_scenario_text(text.replace("CHOICE", "shortest-wait")))
    assert [line for line in event_lines(nearest, kinds) if " B " in line] == [
        "0.000 B charge:C1 to_charger charger=C1 soc=0.250000",
        "3205.000 B charge:C1 charger_wait_end charger=C1 waited=3205.000000",
        "3208.000 B charge:C1 charge_start at=0,0 charger=C1 soc=0.250000",
        "5548.000 B charge:C1 charge_end at=0,0 soc=0.900000",
    ]
    assert [line for line in event_lines(shortest, kinds) if " B " in line] == [
        "0.000 B charge:C2 to_charger charger=C2 soc=0.250000",
        "2197.000 B charge:C2 charger_wait_end charger=C2 waited=2197.000000",
        "2205.000 B charge:C2 charge_start at=0,9 charger=C2 soc=0.250000",
        "4545.000 B charge:C2 charge_end at=0,9 soc=0.900000",
    ]


@pytest.mark.parametrize("text", [ONE.replace("INITIAL", "0.15"), TWO])
def test_charging_runs_pass_check(text, tmp_path):
    run_scenario(load_scenario_text(text), tmp_path / "run", plots=False)
    assert check_results_dir(tmp_path / "run") == []


@st.composite
def battery_workshops(draw) -> Scenario:
    """A random workshop whose AGVs have random batteries, with one or two chargers.

    The chargers suffice and the batteries are not absurd: the slowest charger
    charges a battery in at most 360 T, standing drains at most 0.01 % of a
    charge per T and driving at most 1 % per metre (the reserve covers the
    detours of a crowded small floor).
    """
    s = draw(random_workshops())
    used = {tuple(a.start) for a in s.agvs}
    used |= {tuple(c) for t in s.tasks for c in t.visits}
    # Chargers where the AGVs can reach them (their start's component).
    reach = nx.node_connected_component(s.grid.to_graph(), tuple(s.agvs[0].start))
    free = sorted(reach - used) or sorted({tuple(t.dropoff) for t in s.tasks})
    cells = draw(st.lists(st.sampled_from(free), min_size=1, max_size=2, unique=True))
    power = draw(st.sampled_from([20.0, 100.0]))
    taper = draw(st.booleans())
    curve = ChargeCurve(power, 0.8, power / 4) if taper else ChargeCurve(power)
    stations = tuple(Station(f"C{k}", c, "charger", charging=curve) for k, c in enumerate(cells))
    agvs = tuple(
        dataclasses.replace(
            a,
            battery=Battery(
                draw(st.sampled_from([1.0, 2.0])),
                draw(st.sampled_from([0.3, 0.6, 1.0])),
                per_metre_empty=draw(st.sampled_from([0.0, 0.002, 0.005])),
                per_metre_loaded=draw(st.sampled_from([0.005, 0.01])),
                standing_kw=draw(st.sampled_from([0.0, 0.036, 0.36])),
            ),
        )
        for a in s.agvs
    )
    strategy = ChargingStrategy(
        charge_below=draw(st.sampled_from([0.2, 0.4])),
        charge_until=draw(st.sampled_from([0.8, 1.0])),
        opportunity=draw(st.booleans()),
        choice=draw(st.sampled_from(["nearest-free", "shortest-wait"])),
    )
    simulation = dataclasses.replace(s.simulation, until=5000.0)
    dispatch = DispatchSpec(draw(st.sampled_from(DISPATCH_RULES)))
    return dataclasses.replace(
        s,
        agvs=agvs,
        stations=stations,
        charging=strategy,
        simulation=simulation,
        dispatch=dispatch,
    )


@settings(
    max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(battery_workshops())
def test_random_battery_workshops_complete_clean_and_never_run_empty(scenario):
    for name, entry in POLICIES.items():
        if "battery" not in entry.features:
            continue
        s = dataclasses.replace(scenario, coordination=CoordinationSpec(name))
        if entry.problems(s):
            continue
        plain = tuple(dataclasses.replace(a, battery=None) for a in s.agvs)
        if (
            name == "pibt"
            and simulate(dataclasses.replace(s, agvs=plain)).metrics["unfinished_tasks"]
        ):
            continue  # lifelong PIBT livelocks where two AGVs must swap in a dead end
        with tempfile.TemporaryDirectory() as tmp:
            result = run_scenario(s, Path(tmp) / "run", plots=False)
            assert check_results_dir(Path(tmp) / "run") == [], name
        assert not [e for e in result.events if e.event == "battery_empty"], name
        m = result.metrics
        assert m["unfinished_tasks"] == [] and m["end_time"] < s.simulation.until, name


def test_the_policy_table_of_energy_md_is_the_registry():
    doc = Path(__file__).parents[1] / "docs" / "energy.md"
    table = doc.read_text().split("**Which policies model batteries.**")[1].split("\n\n")[1]
    features, documented = documented_features(table)
    assert documented == registered_features(features)


def test_an_agv_whose_detours_ate_half_its_reserve_hands_its_job_back():
    from workshop_sim.run.simulation import build_simulation

    s = load_scenario_text(ONE.replace("INITIAL", "0.5"))
    sim = build_simulation(s)
    ws = sim.workshop
    charging, agv = ws.charging, ws.agvs[0]
    ws.env.run(until=0.5)  # A took J and drives to its pickup
    assert agv.task is not None and agv.task.id == "J"
    # 0,1 is 1 m from the charger: 0.01 of the charge, and half the reserve, 0.025.
    agv.energy.soc = 0.036
    assert not charging.hands_back(agv)
    agv.energy.soc = 0.034
    assert charging.hands_back(agv)
    assert agv.task is None and [it.item.id for it in sim.dispatcher.store.items] == ["J"]
    assert event_lines_of(ws)[-1] == "0.500 A J requeued task=J"


def event_lines_of(ws) -> list[str]:
    return [f"{e.t:.3f} {e.agv} {e.task} {e.event} {e.detail}" for e in ws.events]
