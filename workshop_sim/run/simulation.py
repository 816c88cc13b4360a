"""Running a scenario in memory: :func:`simulate` builds the workshop, runs it, measures it.

Writing a results folder (and drawing its plots) is :func:`workshop_sim.run.run_scenario`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Collection, Generator
from dataclasses import dataclass, field
from typing import Any

import simpy

from workshop_sim import __version__
from workshop_sim.analysis.deadlock_kinds import Deadlock, classify_deadlocks
from workshop_sim.analysis.metrics import run_metrics
from workshop_sim.core.errors import UserError
from workshop_sim.core.grid_graph import lazy_graph
from workshop_sim.core.trace import Event, Move, as_written, written_time
from workshop_sim.planning.distances import GoalDistances
from workshop_sim.planning.speed import limit_speeds
from workshop_sim.policies.registry import entry, make_policy
from workshop_sim.scenario.model import Scenario
from workshop_sim.sim.agv import Agv
from workshop_sim.sim.breakdown import attach_failures
from workshop_sim.sim.charging import Charging
from workshop_sim.sim.deadlock import DeadlockResolver
from workshop_sim.sim.planner_service import PlannerService
from workshop_sim.sim.policy import Policy
from workshop_sim.sim.tasks import Dispatcher
from workshop_sim.sim.workshop import Workshop, scenario_handling


@dataclass
class SimulationResult:
    """Everything one run produced.

    ``metrics`` is deterministic (same scenario and seed, same values) and
    holds the resolved scenario and seed; ``run_info`` holds the timings.
    ``deadlocks`` are the run's deadlocks, classified once when it was measured
    (:mod:`workshop_sim.analysis.deadlock_kinds`).
    """

    moves: list[Move]
    events: list[Event]
    metrics: dict[str, Any]
    run_info: dict[str, Any]
    planner_stats: dict[str, Any] = field(default_factory=dict)
    deadlocks: list[Deadlock] = field(default_factory=list)


@dataclass
class Simulation:
    """One built, not yet run, simulation: the workshop and the services its AGVs use.

    Built by :func:`build_simulation`; tests use it to send AGVs messages by hand.
    """

    workshop: Workshop
    planner: PlannerService
    dispatcher: Dispatcher
    deadlocks: DeadlockResolver


def simulate(
    scenario: Scenario,
    seed: int | None = None,
    policy: Policy | None = None,
    standing: Collection[str] = (),
) -> SimulationResult:
    """Simulate ``scenario`` until every task is completed or ``simulation.until``.

    Parameters
    ----------
    scenario : Scenario
        The resolved scenario (validated when it was built).
    seed : int, optional
        Root seed; defaults to ``scenario.seed``.
    policy : Policy, optional
        The coordination policy object to use instead of the one named by
        ``scenario.coordination.policy``; its ``name`` is saved in the metrics.
    standing : collection of str, optional
        Ids of tasks with a fixed AGV that must also end with the AGV parked at
        their dropoff: the run ends only then, and a standing task is released
        again whenever its AGV parks elsewhere after serving it (one-shot MAPF).

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> from workshop_sim.scenario.model import AgvSpec, Scenario, TaskSpec
    >>> s = Scenario("line", GridMap.from_text("...."), (AgvSpec("A", (0, 0)),),
    ...              (TaskSpec("J", dropoff=(0, 3)),))
    >>> r = simulate(s)
    >>> r.metrics["makespan"], [(m.dst, m.t_arrive) for m in r.moves]
    (3.0, [((0, 1), 1.0), ((0, 2), 2.0), ((0, 3), 3.0)])
    """
    seed = scenario.seed if seed is None else int(seed)
    if policy is None:
        # Saved as a loaded scenario gives it, so that `check` reads the file's own figures.
        resolved = entry(scenario.coordination.policy).resolved(scenario.coordination)
        scenario = dataclasses.replace(scenario, coordination=resolved)
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    run = build_simulation(scenario, seed, policy, standing)
    _run_until_done(run, float(scenario.simulation.until))
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    ws = run.workshop
    # Everything derived from the trace is derived from it as written, so that
    # `check` recomputes it from the files.
    moves, events = as_written(ws.moves, ws.events)
    starts = {a.id: tuple(a.start) for a in scenario.agvs}
    deadlocks = classify_deadlocks(moves, events, scenario.grid, starts)
    end_time = written_time(ws.env.now)
    # The lower bounds read the run's own graph and distance tables when no speed zone
    # times it: the same distances as a graph of their own, without a second one.
    timed = any(z.speed_limit is not None for z in scenario.traffic.zones)
    distances = None if timed else GoalDistances(run.planner.graph)
    metrics = run_metrics(
        scenario, moves, events, end_time, seed, distances=distances, deadlocks=deadlocks
    )
    if policy is not None:
        metrics["scenario"]["coordination"]["policy"] = policy.name
    stats = run.planner.stats()
    run_info = {
        "version": __version__,
        "wall_time_s": wall,
        "cpu_time_s": cpu,
        "planner": stats,
        "simpy_events": ws.env.processed,
        "simpy_events_per_cpu_s": ws.env.processed / cpu if cpu > 0 else None,
        "deadlocks_unresolved": run.deadlocks.unresolved,
    }
    return SimulationResult(ws.moves, ws.events, metrics, run_info, stats, deadlocks)


def build_simulation(
    scenario: Scenario,
    seed: int | None = None,
    policy: Policy | None = None,
    standing: Collection[str] = (),
) -> Simulation:
    """The workshop of ``scenario`` with its AGVs, dispatcher and deadlock resolver, at time 0.

    The dispatcher and the resolver are built first and handed to every AGV.
    ``seed``, ``policy`` and ``standing`` as in :func:`simulate`.

    Examples
    --------
    >>> from workshop_sim.run.testing import tiny_scenario
    >>> sim = build_simulation(tiny_scenario("...", [("A", (0, 0))], []))
    >>> sim.workshop.agvs
    [Agv('A' at (0, 0), parked)]
    """
    seed = scenario.seed if seed is None else int(seed)
    try:
        # Speed zones are costed at the fastest AGV's speed (workshop_sim.planning.speed).
        fastest = max((a.speed for a in scenario.agvs), default=None)
        # Built as it is read: a run on a large map reads the cells its AGVs pass.
        graph = limit_speeds(lazy_graph(scenario.grid), scenario.traffic.zones, fastest)
        planner = PlannerService(graph, scenario.planner.algorithm, scenario.planner.params, seed)
    except ValueError as exc:
        raise UserError(f"planner.algorithm: {exc}") from None
    ws = Workshop(
        scenario.grid,
        planner,
        make_policy(scenario.coordination) if policy is None else policy,
        window=scenario.coordination.window,
        replan_after=scenario.simulation.replan_after,
        backoff_delay=scenario.simulation.backoff_delay,
        vehicle=scenario.vehicle,
        handling=scenario_handling(scenario, seed),
        zones=scenario.traffic.zones,
    )
    ws.charging = Charging.of(ws, scenario)
    deadlocks = DeadlockResolver(ws)
    dispatcher = Dispatcher(ws, scenario.tasks, standing, scenario.dispatch)
    for i, spec in enumerate(scenario.agvs):
        ws.add_agv(Agv(ws, spec, i, dispatcher, deadlocks))
    attach_failures(ws, scenario.agvs, seed)
    # After the AGVs, so that at time 0 they park before the first tasks are released.
    dispatcher.start()
    ws.policy.start(ws, seed)
    return Simulation(ws, planner, dispatcher, deadlocks)


def _run_until_done(run: Simulation, until: float) -> None:
    env = run.workshop.env
    done = run.dispatcher.done

    def cap() -> Generator[simpy.Event, Any, None]:
        yield env.timeout(until)
        if not done.triggered:
            done.succeed()

    env.process(cap())
    env.run(until=done)
