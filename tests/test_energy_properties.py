"""Properties of random small workshops whose AGVs break down and run on batteries,
under every policy.

Each run terminates, is collision-free, completes every job once the repairs
are done (and, with batteries, when the chargers suffice), never runs a
battery empty, passes ``check`` (which recomputes every charge), and under
``reservation`` nobody ever waits for a cell and the table never disagrees
with the simulator.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tests.test_battery_sim import battery_workshops
from workshop_sim.analysis.check import check_results_dir, check_trace
from workshop_sim.policies.registry import POLICIES
from workshop_sim.run.folder import run_scenario
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import random_workshops
from workshop_sim.scenario.model import CoordinationSpec, SimulationSpec
from workshop_sim.vehicle.battery import Failures
from workshop_sim.vehicle.durations import Duration
from workshop_sim.vehicle.model import VehicleModel


@st.composite
def failing_workshops(draw):
    """A random workshop whose AGVs may break down, under a random policy."""
    scenario = draw(random_workshops())
    policy = draw(st.sampled_from(sorted(POLICIES)))
    if policy == "pibt" and scenario.grid.connectivity != 4:
        policy = "reservation"  # pibt steps on 4-connected maps only
    durations = st.sampled_from(
        [
            Duration.constant(4.0),
            Duration("uniform", (1.0, 12.0)),
            Duration("exponential", (8.0,)),
        ]
    )
    failures = st.none() | st.builds(
        Failures,
        durations,
        durations,
        st.sampled_from(["operating", "clock"]),
        st.sampled_from(["resume", "requeue"]),
    )
    agvs = tuple(dataclasses.replace(a, failures=draw(failures)) for a in scenario.agvs)
    vehicles = [VehicleModel(), VehicleModel(turn_time=1.0)]
    if policy != "pibt":  # pibt does not model acceleration
        vehicles.append(VehicleModel(turn_time=1.0, acceleration=1.0, deceleration=2.0))
    vehicle = draw(st.sampled_from(vehicles))
    options = {"refine": draw(st.sampled_from([0, 2]))} if policy == "reservation" else {}
    return dataclasses.replace(
        scenario,
        agvs=agvs,
        vehicle=vehicle,
        coordination=CoordinationSpec(policy, options=options),
        simulation=SimulationSpec(until=20_000.0, replan_after=scenario.simulation.replan_after),
    )


@settings(
    max_examples=120, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(failing_workshops())
def test_breakdowns_never_stop_a_run_short_of_its_last_job(scenario):
    if scenario.coordination.policy == "pibt":
        # Lifelong PIBT can livelock where two AGVs must swap in a dead end, failures
        # or not: only the workshops it serves without failures count.
        reliable = [dataclasses.replace(a, failures=None) for a in scenario.agvs]
        unbroken = simulate(dataclasses.replace(scenario, agvs=tuple(reliable)))
        assume(unbroken.metrics["unfinished_tasks"] == [])
    result = simulate(scenario)
    starts = {a.id: a.start for a in scenario.agvs}
    assert check_trace(result.moves, scenario.grid, starts) == []
    assert result.metrics["end_time"] < scenario.simulation.until
    completed = [e.task for e in result.events if e.event == "completed"]
    assert sorted(completed) == sorted(t.id for t in scenario.tasks)
    broken: dict[str, float] = {}
    for e in result.events:
        if e.event == "breakdown":
            assert e.agv not in broken
            broken[e.agv] = e.t
        elif e.event == "repaired":
            assert broken.pop(e.agv) <= e.t
    # A broken AGV does not move until it is repaired.
    for m in result.moves:
        assert m.agv not in broken or m.t_arrive <= broken[m.agv]
    if scenario.coordination.policy == "reservation":
        assert result.metrics["conflict_wait_time"] == 0
        assert not [e for e in result.events if e.event == "reservation_miss"]


@st.composite
def energy_workshops(draw):
    """A random battery workshop (chargers that suffice) whose AGVs may break down too."""
    scenario = draw(battery_workshops())
    # Only the policies that model batteries: validate refuses the others.
    honouring = sorted(name for name, e in POLICIES.items() if "battery" in e.features)
    policy = draw(st.sampled_from(honouring))
    if policy == "pibt" and scenario.grid.connectivity != 4:
        policy = honouring[0]
    failures = st.none() | st.builds(
        Failures,
        st.sampled_from([Duration.constant(15.0), Duration("exponential", (30.0,))]),
        st.sampled_from([Duration.constant(5.0), Duration("uniform", (1.0, 20.0))]),
        st.sampled_from(["operating", "clock"]),
        st.sampled_from(["resume", "requeue"]),
    )
    agvs = tuple(dataclasses.replace(a, failures=draw(failures)) for a in scenario.agvs)
    return dataclasses.replace(
        scenario,
        agvs=agvs,
        coordination=CoordinationSpec(policy),
        simulation=dataclasses.replace(scenario.simulation, until=20_000.0),
    )


@settings(
    max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(energy_workshops())
def test_batteries_and_breakdowns_under_every_policy(scenario):
    if scenario.coordination.policy == "pibt":
        reliable = [dataclasses.replace(a, failures=None) for a in scenario.agvs]
        unbroken = simulate(dataclasses.replace(scenario, agvs=tuple(reliable)))
        assume(unbroken.metrics["unfinished_tasks"] == [])
    with tempfile.TemporaryDirectory() as tmp:
        result = run_scenario(scenario, Path(tmp) / "run", plots=False)
        # check recomputes every AGV's charge: never below 0, never up off a charger.
        assert check_results_dir(Path(tmp) / "run") == []
    assert not [e for e in result.events if e.event == "battery_empty"]
    m = result.metrics
    assert m["unfinished_tasks"] == [] and m["end_time"] < scenario.simulation.until
    if scenario.coordination.policy == "reservation":
        assert m["conflict_wait_time"] == 0
        assert not [e for e in result.events if e.event == "reservation_miss"]
