"""Tiny workshops for tests and notebooks: build a scenario from a grid string, read logs.

Examples
--------
>>> from workshop_sim.sim import simulate
>>> r = simulate(tiny_scenario("...", [("A", (0, 0))], [dict(id="J", dropoff=(0, 2))]))
>>> event_lines(r, {"completed"}), move_lines(r)
(['2.000 A J completed at=0,2'], ['A 0,0->0,1 0-1', 'A 0,1->0,2 1-2'])
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from typing import Any

from workshop_sim.cell import format_cell
from workshop_sim.grid import Cell, GridMap
from workshop_sim.scenario.model import AgvSpec, Scenario, SimulationSpec, TaskSpec
from workshop_sim.sim.runner import SimulationResult


def tiny_scenario(
    grid_text: str,
    agvs: Sequence[tuple[str, Cell]],
    tasks: Sequence[dict[str, Any]],
    connectivity: int = 8,
    until: float = 200.0,
    replan_after: float = 3.0,
    seed: int = 0,
    backoff_delay: float = 1.0,
) -> Scenario:
    """A scenario from a grid string, ``(id, start)`` pairs and TaskSpec keyword dicts."""
    grid = GridMap.from_text(grid_text, connectivity=connectivity)
    return Scenario(
        name="test",
        grid=grid,
        agvs=tuple(AgvSpec(a, start) for a, start in agvs),
        tasks=tuple(TaskSpec(**t) for t in tasks),
        seed=seed,
        simulation=SimulationSpec(
            until=until, replan_after=replan_after, backoff_delay=backoff_delay
        ),
    )


def event_lines(result: SimulationResult, kinds: Collection[str] | None = None) -> list[str]:
    """The event log as ``"t agv task event detail"`` lines (t with 3 decimals)."""
    return [
        f"{e.t:.3f} {e.agv} {e.task} {e.event} {e.detail}".rstrip()
        for e in result.events
        if kinds is None or e.event in kinds
    ]


def move_lines(result: SimulationResult) -> list[str]:
    """The moves as ``"agv r,c->r,c t0-t1"`` lines."""
    return [
        f"{m.agv} {format_cell(m.src)}->{format_cell(m.dst)} {m.t_depart:g}-{m.t_arrive:g}"
        for m in result.moves
    ]
