"""Lower bounds of a run and its gap to them: how far from optimal it is.

Every bound ignores the other AGVs and uses the exact shortest routes
(:mod:`workshop_sim.planning.distances`), so no run can beat it.

Definitions
-----------
task bound
    The shortest possible service time from the task's assignment: the AGV's
    route from where it was assigned the task to the pickup (if any) and on
    to the dropoff, divided by its speed.
task delay
    Actual service time (assigned to completed) minus the task bound.
total_delay, mean_task_delay
    Sum and mean of the delays of the completed tasks; ``service_gap`` is the
    total service time over the total bound, minus 1.
soc, makespan
    Sum and maximum of the task completion times (a task not completed counts
    with the end of the run, so an unfinished run never looks better).
soc_lb, makespan_lb
    Only when every task is released at 0: sum and maximum over tasks of the
    earliest possible completion, the shortest route from the start of the
    best eligible AGV through the pickup to the dropoff (any AGV serving a
    task drives at least that far first).  ``soc_gap`` and ``makespan_gap``
    are the achieved value over the bound, minus 1.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

from workshop_sim.core.cell import Cell
from workshop_sim.core.trace import Event, detail_cell
from workshop_sim.planning.distances import GoalDistances
from workshop_sim.scenario.model import Scenario, TaskSpec


def _gap(value: float, bound: float | None) -> float | None:
    """``value / bound - 1``, or None without a positive bound.

    Examples
    --------
    >>> _gap(3.0, 2.0), _gap(0.0, 0.0)
    (0.5, None)
    """
    return value / bound - 1.0 if bound else None


def _route(distances: GoalDistances, start: Cell, task: TaskSpec) -> float:
    """Metres from ``start`` through the task's pickup (if any) to its dropoff."""
    stops = [tuple(start), *([tuple(task.pickup)] if task.pickup is not None else [])]
    stops.append(tuple(task.dropoff))
    return sum(distances.between(a, b) for a, b in itertools.pairwise(stops))


def lower_bounds(
    scenario: Scenario,
    events: Sequence[Event],
    end_time: float,
    distances: GoalDistances | None = None,
) -> dict[str, Any]:
    """The ``lower_bounds`` section of ``metrics.json`` (see the module's definitions).

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> from workshop_sim.scenario.model import AgvSpec
    >>> s = Scenario("line", GridMap.from_text("....."), (AgvSpec("A", (0, 0)),),
    ...              (TaskSpec("J", pickup=(0, 2), dropoff=(0, 1)),))
    >>> ev = [Event(0.0, "A", "J", "assigned", "from=0,0"), Event(5.0, "A", "J", "completed")]
    >>> lb = lower_bounds(s, ev, end_time=5.0)
    >>> lb["tasks"]["J"], lb["soc_lb"], round(lb["soc_gap"], 4)
    ({'bound': 3.0, 'service': 5.0, 'delay': 2.0}, 3.0, 0.6667)
    """
    distances = GoalDistances.on_grid(scenario.grid) if distances is None else distances
    speed = {a.id: a.speed for a in scenario.agvs}
    assigned: dict[str, Event] = {}
    completed: dict[str, float] = {}
    for e in events:
        if e.event == "assigned":
            assigned[e.task] = e
        elif e.event == "completed":
            completed[e.task] = e.t

    tasks: dict[str, dict[str, float | None]] = {}
    for task in scenario.tasks:
        row: dict[str, float | None] = {"bound": None, "service": None, "delay": None}
        a = assigned.get(task.id)
        origin = detail_cell(a.fields, "from") if a is not None else None
        if a is not None and origin is not None:
            row["bound"] = _route(distances, origin, task) / speed[a.agv]
            if task.id in completed:
                row["service"] = completed[task.id] - a.t
                row["delay"] = row["service"] - row["bound"]
        tasks[task.id] = row
    done = [r for r in tasks.values() if r["delay"] is not None]
    total_service = sum(r["service"] for r in done)  # type: ignore[misc]
    total_bound = sum(r["bound"] for r in done)  # type: ignore[misc]
    total_delay = total_service - total_bound

    completion = [completed.get(t.id, end_time) for t in scenario.tasks]
    soc = sum(completion)
    makespan = max(completion, default=0.0)
    soc_lb = makespan_lb = None
    if all(t.release == 0 for t in scenario.tasks):
        earliest = [
            min(
                _route(distances, a.start, t) / a.speed
                for a in scenario.agvs
                if t.agv is None or t.agv == a.id
            )
            for t in scenario.tasks
        ]
        soc_lb, makespan_lb = sum(earliest), max(earliest, default=0.0)
    return {
        "tasks": tasks,
        "tasks_counted": len(done),
        "total_delay": total_delay,
        "mean_task_delay": total_delay / len(done) if done else 0.0,
        "service_gap": _gap(total_service, total_bound),
        "soc": soc,
        "soc_lb": soc_lb,
        "soc_gap": _gap(soc, soc_lb),
        "makespan": makespan,
        "makespan_lb": makespan_lb,
        "makespan_gap": _gap(makespan, makespan_lb),
    }
