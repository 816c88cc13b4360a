"""Running a scenario: :func:`simulate` in memory, :func:`run_scenario` to a results folder."""

from __future__ import annotations

import time
from collections.abc import Generator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import simpy

from workshop_sim import __version__
from workshop_sim.errors import UserError
from workshop_sim.results import atomic_output_dir, write_json
from workshop_sim.scenario.model import Scenario
from workshop_sim.trace import Event, Move, write_events, write_moves


@dataclass
class SimulationResult:
    """Everything one run produced.

    ``metrics`` is deterministic (same scenario and seed, same values) and
    holds the resolved scenario and seed; ``run_info`` holds the timings.
    """

    moves: list[Move]
    events: list[Event]
    metrics: dict[str, Any]
    run_info: dict[str, Any]
    planner_stats: dict[str, Any] = field(default_factory=dict)


def _basic_checks(scenario: Scenario) -> None:
    # The scenario loader reports these with line numbers; scenarios built in
    # Python get the same protection here.
    problems = []
    grid = scenario.grid
    ids = [a.id for a in scenario.agvs]
    if len(set(ids)) != len(ids):
        problems.append("agvs: duplicate AGV ids")
    for a in scenario.agvs:
        if not grid.is_free(a.start):
            problems.append(f"agvs.{a.id}.start: cell {a.start} is not a free cell")
        if not a.speed > 0:
            problems.append(f"agvs.{a.id}.speed: must be positive")
    for t in scenario.tasks:
        for name in ("pickup", "dropoff"):
            cell = getattr(t, name)
            if cell is not None and not grid.is_free(cell):
                problems.append(f"tasks.{t.id}.{name}: cell {cell} is not a free cell")
        if t.agv is not None and t.agv not in ids:
            problems.append(f"tasks.{t.id}.agv: unknown AGV {t.agv!r}")
    if not scenario.simulation.replan_after > 0:
        problems.append("simulation.replan_after: must be positive")
    if not scenario.simulation.until > 0:
        problems.append("simulation.until: must be positive")
    if problems:
        raise UserError(problems)


def simulate(scenario: Scenario, seed: int | None = None) -> SimulationResult:
    """Simulate ``scenario`` until every task is completed or ``simulation.until``.

    Parameters
    ----------
    scenario : Scenario
        The resolved scenario.
    seed : int, optional
        Root seed; defaults to ``scenario.seed``.

    Examples
    --------
    >>> from workshop_sim.grid import GridMap
    >>> from workshop_sim.scenario.model import AgvSpec, Scenario, TaskSpec
    >>> s = Scenario("line", GridMap.from_text("...."), (AgvSpec("A", (0, 0)),),
    ...              (TaskSpec("J", dropoff=(0, 3)),))
    >>> r = simulate(s)
    >>> r.metrics["makespan"], [(m.dst, m.t_arrive) for m in r.moves]
    (3.0, [((0, 1), 1.0), ((0, 2), 2.0), ((0, 3), 3.0)])
    """
    from workshop_sim.metrics import compute_metrics
    from workshop_sim.sim.agv import Agv
    from workshop_sim.sim.deadlock import DeadlockResolver
    from workshop_sim.sim.planner_service import PlannerService
    from workshop_sim.sim.policy import make_policy
    from workshop_sim.sim.tasks import Dispatcher
    from workshop_sim.sim.workshop import Workshop

    _basic_checks(scenario)
    seed = scenario.seed if seed is None else int(seed)
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    try:
        planner = PlannerService(
            scenario.grid.to_graph(), scenario.planner.algorithm, scenario.planner.params, seed
        )
    except ValueError as exc:
        raise UserError(f"planner.algorithm: {exc}") from None
    ws = Workshop(
        scenario.grid,
        planner,
        make_policy(scenario.coordination),
        window=scenario.coordination.window,
        replan_after=scenario.simulation.replan_after,
    )
    ws.deadlocks = DeadlockResolver(ws)
    for i, spec in enumerate(scenario.agvs):
        agv = Agv(ws, spec, i)
        ws.agvs.append(agv)
        ws.by_id[agv.id] = agv
    ws.dispatcher = Dispatcher(ws, scenario.tasks)
    until = float(scenario.simulation.until)

    def cap() -> Generator[simpy.Event, Any, None]:
        yield ws.env.timeout(until)
        if not ws.dispatcher.done.triggered:
            ws.dispatcher.done.succeed()

    ws.env.process(cap())
    ws.env.run(until=ws.dispatcher.done)
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0

    metrics = compute_metrics(
        ws.moves,
        ws.events,
        scenario.grid,
        [a.id for a in scenario.agvs],
        [t.id for t in scenario.tasks],
        end_time=ws.env.now,
    )
    metrics["seed"] = seed
    metrics["scenario"] = scenario.to_dict()
    metrics["scenario"]["seed"] = seed
    stats = planner.stats()
    run_info = {
        "version": __version__,
        "wall_time_s": wall,
        "cpu_time_s": cpu,
        "planner": stats,
        "simpy_events": ws.env.processed,
        "simpy_events_per_cpu_s": ws.env.processed / cpu if cpu > 0 else None,
        "deadlocks_unresolved": ws.deadlocks.unresolved,
    }
    return SimulationResult(ws.moves, ws.events, metrics, run_info, stats)


def run_scenario(
    scenario: Scenario,
    out_dir: str | Path,
    seed: int | None = None,
    plots: bool = True,
    **plot_options: Any,
) -> SimulationResult:
    """Simulate ``scenario`` and write ``out_dir`` atomically.

    Files: ``moves.csv``, ``events.csv``, ``metrics.json`` (deterministic) and
    ``run.json`` (timings).  When ``plots`` is true and
    ``workshop_sim.plots.render_results`` exists, it draws the figures into the
    folder with ``plot_options`` (``window``, ``gantt_all``, ``animate``).
    """
    result = simulate(scenario, seed)
    with atomic_output_dir(out_dir) as tmp:
        write_moves(tmp / "moves.csv", result.moves)
        write_events(tmp / "events.csv", result.events)
        write_json(tmp / "metrics.json", result.metrics)
        write_json(tmp / "run.json", result.run_info)
        if plots:
            render = _renderer()
            if render is not None:
                options = {"window": None, "gantt_all": False, "animate": False, **plot_options}
                render(tmp, **options)
    return result


def _renderer():
    try:
        from workshop_sim.plots import render_results
    except ImportError:
        return None
    return render_results
