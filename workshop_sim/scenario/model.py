"""The resolved scenario: what the simulator consumes.

The loader (``workshop_sim.scenario.load``) turns a YAML document into these
objects, resolving station names to cells, expanding a ``fleet`` into AGVs and
generated tasks into concrete tasks.  Tests and notebooks may also build them
directly in Python.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from workshop_sim.grid import Cell, GridMap


@dataclass(frozen=True)
class Station:
    """A named cell: a machine, a warehouse or a parking place."""

    name: str
    cell: Cell
    kind: str = "machine"


@dataclass(frozen=True)
class AgvSpec:
    """One vehicle: its id, the cell it starts (parked) in and its speed in m/T."""

    id: str
    start: Cell
    speed: float = 1.0


@dataclass(frozen=True)
class TaskSpec:
    """One transport job.

    ``priority``: lower is more urgent; ties go first-in, first-out by release
    time, then by declaration order.  ``agv`` fixes the vehicle, if given.
    """

    id: str
    dropoff: Cell
    pickup: Cell | None = None
    priority: float = 0
    release: float = 0.0
    agv: str | None = None


@dataclass(frozen=True)
class PlannerSpec:
    """Planner registry name and its keyword parameters (ACO ants, iterations, ...)."""

    algorithm: str = "astar"
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class CoordinationSpec:
    """Multi-AGV coordination policy and the record-point window W in T."""

    policy: str = "none"
    window: float = 2.0


@dataclass(frozen=True)
class SimulationSpec:
    """Time cap ``until`` (T) and how long a blocked AGV waits before re-planning."""

    until: float = 1000.0
    replan_after: float = 3.0


@dataclass(frozen=True)
class Scenario:
    """A complete, validated workshop scenario.

    Examples
    --------
    >>> from workshop_sim.grid import GridMap
    >>> s = Scenario(name="tiny", grid=GridMap.from_text("...."),
    ...              agvs=(AgvSpec("AGV1", (0, 0)),), tasks=(TaskSpec("J1", dropoff=(0, 3)),))
    >>> s.to_dict()["map"]["grid"]
    '....'
    """

    name: str
    grid: GridMap
    agvs: tuple[AgvSpec, ...]
    tasks: tuple[TaskSpec, ...]
    seed: int = 0
    planner: PlannerSpec = field(default_factory=PlannerSpec)
    coordination: CoordinationSpec = field(default_factory=CoordinationSpec)
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    stations: tuple[Station, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain data, saved with every result."""

        def cells(obj: Any) -> Any:
            if isinstance(obj, tuple):
                return [cells(v) for v in obj]
            if isinstance(obj, dict):
                return {k: cells(v) for k, v in obj.items()}
            return obj

        return {
            "name": self.name,
            "seed": self.seed,
            "map": {
                "grid": self.grid.to_text(),
                "cell_size": self.grid.cell_size,
                "connectivity": self.grid.connectivity,
                "corner_cutting": self.grid.corner_cutting,
            },
            "stations": [cells(asdict(s)) for s in self.stations],
            "agvs": [cells(asdict(a)) for a in self.agvs],
            "tasks": [cells(asdict(t)) for t in self.tasks],
            "planner": {"algorithm": self.planner.algorithm, **self.planner.params},
            "coordination": asdict(self.coordination),
            "simulation": asdict(self.simulation),
        }
