"""Batteries under the motion controllers: ``reservation`` books trips to chargers and the
charging dwell as a timed stop (``ChargeCurve.charge_time``), ``pibt`` holds a charging AGV
on its charger; exact logs of the battery scenarios."""

from __future__ import annotations

import dataclasses

import pytest

from workshop_sim.analysis.check import check_results_dir
from workshop_sim.policies import registry
from workshop_sim.run.folder import run_scenario
from workshop_sim.run.testing import event_lines
from workshop_sim.scenario.load import load_scenario_text

#: One AGV at 0,1 whose charge (0.15) does not cover its job: it charges first at 0,0.
ONE = """\
name: one
map: {grid: "........", connectivity: 4}
battery: {capacity: 10, initial: 0.15, per_metre_empty: 0.1, per_metre_loaded: 0.2}
stations: [{name: C, cell: [0, 0], kind: charger, charging: {power: 90}}]
agvs: [{id: A, start: [0, 1]}]
tasks: [{id: J, pickup: [0, 3], dropoff: [0, 6]}]
coordination: {policy: POLICY}
"""

#: Two AGVs below charge_below at time 0, one charger with one queue cell.
TWO = """\
name: two
map: {grid: "......\\n......", connectivity: 4}
battery: {capacity: 10, initial: 0.25, per_metre_empty: 0.1, standing_power: 0.36}
stations: [{name: C, cell: [0, 0], kind: charger, charging: {power: 100}, queue: [[1, 0]]}]
agvs: [{id: A, start: [0, 2]}, {id: B, start: [1, 3]}]
tasks: [{id: J, dropoff: [0, 5], release: 600}]
coordination: {policy: POLICY}
"""

KINDS = {
    "to_charger",
    "charge_start",
    "charge_end",
    "charger_wait_start",
    "charger_wait_end",
    "assigned",
    "completed",
    "yielded",
    "reservation_miss",
    "wait_start",
}


@pytest.fixture(autouse=True)
def charging_under_motion_controllers():
    """``validate`` refuses batteries with reservation and pibt (random workshops still find
    runs that go wrong); these exact cases hold the charging trips they already drive."""
    saved = {name: registry.POLICIES[name] for name in ("reservation", "pibt")}
    for name, e in saved.items():
        registry.POLICIES[name] = dataclasses.replace(e, features=e.features | {"battery"})
    yield
    registry.POLICIES.update(saved)


def checked(text: str, policy: str, tmp_path):
    """Run ``text`` under ``policy`` into a folder; the folder passes ``check``."""
    scenario = load_scenario_text(text.replace("POLICY", policy))
    result = run_scenario(scenario, tmp_path / policy, plots=False)
    assert check_results_dir(tmp_path / policy) == []
    assert result.metrics["conflict_wait_time"] == 0
    return result


@pytest.mark.parametrize("policy", ["reservation", "pibt"])
def test_an_agv_that_could_not_finish_its_job_charges_first(policy, tmp_path):
    r = checked(ONE, policy, tmp_path)
    eta = " eta=308.000000" if policy == "reservation" else ""
    assert event_lines(r, KINDS) == [
        "0.000 A charge:C to_charger charger=C soc=0.150000",
        "1.000 A charge:C charge_start at=0,0 charger=C soc=0.140000",
        "305.000 A charge:C charge_end at=0,0 soc=0.900000",
        f"305.000 A J assigned from=0,0 distance=3.000000{eta}",
        "311.000 A J completed at=0,6",
    ]


def test_reservation_books_two_agvs_queueing_for_one_charger(tmp_path):
    # A charges first; B waits on the queue cell 1,0, held there, and when A is done its
    # trip to the charger moves A aside (A is parked on the charger then): no conflict.
    r = checked(TWO, "reservation", tmp_path)
    assert event_lines(r, KINDS) == [
        "0.000 A charge:C to_charger charger=C soc=0.250000",
        "0.000 B charge:C to_charger charger=C soc=0.250000",
        "2.000 A charge:C charge_start at=0,0 charger=C soc=0.230000",
        "3.000 B charge:C charger_wait_start charger=C at=1,0",
        "243.200 A charge:C charge_end at=0,0 soc=0.900000",
        "243.200 B charge:C charger_wait_end charger=C waited=240.200000",
        "243.200 A  yielded reason=aside-for-B from=0,0 to=0,1",
        "245.200 B charge:C charge_start at=0,0 charger=C soc=0.207588",
        "494.468 B charge:C charge_end at=0,0 soc=0.900000",
        "600.000 A J assigned from=0,1 distance=4.000000 eta=604.000000",
        "604.000 A J completed at=0,5",
    ]


def test_pibt_holds_the_charging_agv_and_pushes_it_off_the_charger_after(tmp_path):
    r = checked(TWO, "pibt", tmp_path)
    assert event_lines(r, KINDS) == [
        "0.000 A charge:C to_charger charger=C soc=0.250000",
        "0.000 B charge:C to_charger charger=C soc=0.250000",
        "2.000 A charge:C charge_start at=0,0 charger=C soc=0.230000",
        "3.000 B charge:C charger_wait_start charger=C at=1,0",
        "243.200 A charge:C charge_end at=0,0 soc=0.900000",
        "243.200 B charge:C charger_wait_end charger=C waited=240.200000",
        "247.000 B charge:C charge_start at=0,0 charger=C soc=0.207570",
        "496.275 B charge:C charge_end at=0,0 soc=0.900000",
        "600.000 A J assigned from=0,1 distance=4.000000",
        "604.000 A J completed at=0,5",
    ]
    # Nobody enters the charger while A charges there.
    assert not [m for m in r.moves if m.dst == (0, 0) and 2.0 < m.t_arrive <= 243.2]


def test_a_breakdown_on_the_way_to_a_charger_is_never_requeued(tmp_path):
    text = ONE + "failures: {mtbf: {constant: 1}, mttr: {constant: 5}, on_failure: requeue}\n"
    scenario = load_scenario_text(text.replace("POLICY", "reservation"))
    r = run_scenario(scenario, tmp_path / "run", plots=False)
    assert check_results_dir(tmp_path / "run") == []
    lines = event_lines(r, KINDS | {"breakdown", "repaired", "requeued"})
    assert lines[:3] == [
        "0.000 A charge:C to_charger charger=C soc=0.150000",
        "1.000 A charge:C breakdown at=0,0",
        "6.000 A charge:C repaired at=0,0",
    ]
    # The job (not yet loaded) goes back to the queue at each breakdown; the trip does not.
    assert not [line for line in lines if "requeued task=charge" in line]
    assert lines[-1] == "346.000 A J completed at=0,6"
