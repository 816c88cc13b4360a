"""The resolved scenario: what the simulator consumes.

The loader (``workshop_sim.scenario.load``) turns a YAML document into these
objects, resolving station names to cells, expanding a ``fleet`` into AGVs and
generated tasks into concrete tasks.  Tests and notebooks may also build them
directly in Python.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

from workshop_sim.core.errors import UserError
from workshop_sim.core.grid import Cell, GridMap
from workshop_sim.core.traffic import DIRECTIONS, NO_RULES, TrafficRules, opposite_pairs
from workshop_sim.vehicle.battery import Battery, ChargeCurve, ChargingStrategy, Failures
from workshop_sim.vehicle.durations import Duration, handling_duration
from workshop_sim.vehicle.heading import DEFAULT_HEADING, heading_name
from workshop_sim.vehicle.model import IDEAL, VehicleModel

#: The stops of a task that may have a handling time, in the order they are served.
HANDLING_STOPS = ("pickup", "dropoff")


@dataclass(frozen=True)
class Station:
    """A named cell: a machine, a warehouse, a parking place or a charger.

    ``handling_time``: T to load or unload here (None: no handling, and no
    handling events).  A charger (``kind="charger"``) has its ``charging``
    curve and the ``queue`` cells where AGVs wait for it, nearest first
    (empty: an AGV waits where it is, at its parking or last stop).
    """

    name: str
    cell: Cell
    kind: str = "machine"
    handling_time: Duration | None = None
    charging: ChargeCurve | None = None
    queue: tuple[Cell, ...] = ()


@dataclass(frozen=True)
class AgvSpec:
    """One vehicle: its id, the cell it starts (parked) in, its speed in m/T, and
    the heading it starts with (None: :data:`~workshop_sim.vehicle.heading.DEFAULT_HEADING`);
    its ``battery`` and ``failures`` (None: it never runs down, never breaks)."""

    id: str
    start: Cell
    speed: float = 1.0
    heading: int | None = None
    battery: Battery | None = None
    failures: Failures | None = None

    @property
    def start_heading(self) -> int:
        """Where it faces at the start."""
        return DEFAULT_HEADING if self.heading is None else self.heading


@dataclass(frozen=True)
class TaskSpec:
    """One transport job.

    ``priority``: lower is more urgent; ties go first-in, first-out by release
    time, then by declaration order.  ``agv`` fixes the vehicle, if given.
    ``pickup_handling`` and ``dropoff_handling`` are the job's own handling
    times, instead of its stations' (:meth:`Scenario.handling`).  ``stops`` are
    cells visited in order after the pickup and before the dropoff (no handling
    there).

    Examples
    --------
    >>> TaskSpec("J", dropoff=(0, 4), pickup=(0, 0), stops=((1, 1), (2, 2))).visits
    ((0, 0), (1, 1), (2, 2), (0, 4))
    """

    id: str
    dropoff: Cell
    pickup: Cell | None = None
    priority: float = 0
    release: float = 0.0
    agv: str | None = None
    pickup_handling: Duration | None = None
    dropoff_handling: Duration | None = None
    stops: tuple[Cell, ...] = ()

    @property
    def visits(self) -> tuple[Cell, ...]:
        """Every cell the job visits, in order: the pickup (if any), the stops, the dropoff."""
        first = () if self.pickup is None else (tuple(self.pickup),)
        return (*first, *(tuple(c) for c in self.stops), tuple(self.dropoff))


@dataclass(frozen=True)
class PlannerSpec:
    """Planner registry name and its keyword parameters (ACO ants, iterations, ...)."""

    algorithm: str = "astar"
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class CoordinationSpec:
    """Multi-AGV coordination: the policy, the record-point window W in T, and the
    policy's ``options`` (those that differ from its defaults, as the scenario's
    ``coordination.POLICY`` section gives them; the registry validates them).

    Examples
    --------
    >>> CoordinationSpec("reservation", options={"refine": 5}).to_dict()
    {'policy': 'reservation', 'window': 2.0, 'reservation': {'refine': 5}}
    """

    policy: str = "none"
    window: float = 2.0
    options: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """As saved with every result: the options under the policy's key, only if any.

        Leaving default options out keeps ``metrics.json`` of every scenario that
        sets none byte-identical.
        """
        out: dict[str, Any] = {"policy": self.policy, "window": self.window}
        if self.options:
            out[self.policy] = dict(self.options)
        return out


#: The dispatching rules, the default first (:mod:`workshop_sim.sim.dispatch`).
DISPATCH_RULES = ("task-order", "nearest-task", "matching")


@dataclass(frozen=True)
class DispatchSpec:
    """Which free AGV takes which released task (``rule``, one of :data:`DISPATCH_RULES`),
    at most how many tasks are open at once (``pool``; None: no limit), and the weight
    of each task's own route in the rule's cost (``job_weight``), and whether ``matching``
    aims at the makespan once every task is released (``end_game``), by a route of
    tasks per AGV as well (``routes``, which implies the end game;
    :mod:`~workshop_sim.sim.dispatch`, :mod:`~workshop_sim.sim.task_routes`).

    Examples
    --------
    >>> DispatchSpec().to_dict(), DispatchSpec("matching", 150).to_dict()
    ({'rule': 'task-order'}, {'rule': 'matching', 'pool': 150})
    >>> DispatchSpec("matching", job_weight=0.5).to_dict()
    {'rule': 'matching', 'job_weight': 0.5}
    """

    rule: str = DISPATCH_RULES[0]
    pool: int | None = None
    job_weight: float = 0.0
    end_game: bool = False
    routes: bool = False

    def to_dict(self) -> dict[str, Any]:
        """As saved with a result (only when not the default); ``pool``, ``job_weight``,
        ``end_game`` and ``routes`` only when set."""
        out: dict[str, Any] = {"rule": self.rule}
        if self.pool is not None:
            out["pool"] = self.pool
        if self.job_weight:
            out["job_weight"] = self.job_weight
        if self.end_game:
            out["end_game"] = True
        if self.routes:
            out["routes"] = True
        return out


#: ``simulation.backoff_delay`` when a scenario does not set it.
DEFAULT_BACKOFF_DELAY = 1.0


@dataclass(frozen=True)
class SimulationSpec:
    """Time cap ``until`` (T), how long a blocked AGV waits before re-planning, and
    ``backoff_delay``: how long (T) an AGV pauses after backing off, and how far
    apart a boxed-in parked AGV's attempts to move aside are."""

    until: float = 1000.0
    replan_after: float = 3.0
    backoff_delay: float = DEFAULT_BACKOFF_DELAY
    #: Start (T) of the steady state: see :mod:`workshop_sim.analysis.operations`.
    warmup: float = 0.0

    def to_dict(self) -> dict[str, float]:
        """As saved with every result; ``backoff_delay`` and ``warmup`` only when not the default.

        Leaving the default out keeps ``metrics.json`` of every earlier scenario
        byte-identical.
        """
        out = asdict(self)
        if self.backoff_delay == DEFAULT_BACKOFF_DELAY:
            del out["backoff_delay"]
        if self.warmup == 0.0:
            del out["warmup"]
        return out


@dataclass(frozen=True)
class Scenario:
    """A complete, validated workshop scenario.

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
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
    vehicle: VehicleModel = IDEAL
    dispatch: DispatchSpec = field(default_factory=DispatchSpec)
    #: When AGVs with a battery charge (used only when one has a battery).
    charging: ChargingStrategy = field(default_factory=ChargingStrategy)
    #: One-way cells and zones.  The directions are the grid's: given here on a
    #: grid without any, the grid takes them; given on both, they must agree.
    traffic: TrafficRules = NO_RULES
    #: What the seed changes: e.g. ``("generated_tasks", "map.random", "planner aco")``;
    #: empty when every run of the scenario is the same whatever the seed.
    random_sources: tuple[str, ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        rules, grid = self.traffic, self.grid
        if rules.directions and not grid.directions:
            object.__setattr__(self, "grid", grid.with_directions(rules.directions))
        elif rules.directions and dict(rules.directions) != dict(grid.directions):
            raise UserError(["traffic: the directions differ from the grid's one-way cells"])
        if grid.directions and not rules.directions:
            object.__setattr__(self, "traffic", replace(rules, directions=grid.directions))
        self.validate()

    def validate(self) -> None:
        """Raise :class:`~workshop_sim.core.errors.UserError` listing why this scenario cannot run.

        The loader reports the same problems with file positions before it
        builds a Scenario; this protects scenarios built in Python, once, when
        they are built.

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> Scenario("bad", GridMap.from_text("..#"), (AgvSpec("A", (0, 2)),), ())
        Traceback (most recent call last):
        ...
        workshop_sim.core.errors.UserError: agvs.A.start: cell (0, 2) is not a free cell
        """
        problems = [
            *self._agv_problems(),
            *self._task_problems(),
            *self._energy_problems(),
            *self._traffic_problems(),
        ]
        sim = self.simulation
        for key in ("replan_after", "until", "backoff_delay"):
            if not getattr(sim, key) > 0:
                problems.append(f"simulation.{key}: must be positive")
        if problems:
            raise UserError(problems)

    def _agv_problems(self) -> list[str]:
        problems = []
        ids = [a.id for a in self.agvs]
        if len(set(ids)) != len(ids):
            problems.append("agvs: duplicate AGV ids")
        first: dict[Cell, str] = {}
        for a in self.agvs:
            if not self.grid.is_free(a.start):
                problems.append(f"agvs.{a.id}.start: cell {a.start} is not a free cell")
            elif tuple(a.start) in first:
                r, c = a.start
                problems.append(
                    f"agvs: {a.id} and {first[tuple(a.start)]} both start in cell {r},{c}"
                )
            else:
                first[tuple(a.start)] = a.id
            if not a.speed > 0:
                problems.append(f"agvs.{a.id}.speed: must be positive")
            elif (why := self.vehicle.cell_problem(a.speed, self.grid.cell_size)) is not None:
                problems.append(f"vehicle.acceleration: {a.id}'s {why}")
            if a.heading is not None and self.grid.connectivity == 4 and a.heading % 2:
                problems.append(f"agvs.{a.id}.heading: diagonal on a 4-connected map")
        return problems

    def _task_problems(self) -> list[str]:
        problems = []
        ids = {a.id for a in self.agvs}
        for t in self.tasks:
            for name in ("pickup", "dropoff"):
                cell = getattr(t, name)
                if cell is not None and not self.grid.is_free(cell):
                    problems.append(f"tasks.{t.id}.{name}: cell {cell} is not a free cell")
            for k, cell in enumerate(t.stops):
                if not self.grid.is_free(cell):
                    problems.append(f"tasks.{t.id}.stops.{k}: cell {cell} is not a free cell")
            if t.agv is not None and t.agv not in ids:
                problems.append(f"tasks.{t.id}.agv: unknown AGV {t.agv!r}")
        return problems

    def _energy_problems(self) -> list[str]:
        problems = []
        for s in self.stations:
            if (s.kind == "charger") != (s.charging is not None):
                problems.append(
                    f"stations.{s.name}.charging: a charger needs a charging curve"
                    if s.charging is None
                    else f"stations.{s.name}.charging: only a charger station charges"
                )
            if s.queue and s.kind != "charger":
                problems.append(f"stations.{s.name}.queue: only a charger station has a queue")
            for cell in s.queue:
                if not self.grid.is_free(cell):
                    problems.append(f"stations.{s.name}.queue: cell {cell} is not a free cell")
        if self.batteries and not self.chargers:
            problems.append("stations: AGVs with a battery need at least one charger station")
        return problems

    @property
    def chargers(self) -> tuple[Station, ...]:
        """The charger stations, in declaration order."""
        return tuple(s for s in self.stations if s.kind == "charger")

    @property
    def batteries(self) -> bool:
        """Whether any AGV has a battery."""
        return any(a.battery is not None for a in self.agvs)

    @property
    def failures(self) -> bool:
        """Whether any AGV can break down."""
        return any(a.failures is not None for a in self.agvs)

    def _traffic_problems(self) -> list[str]:
        problems = []
        for (r, c), d1, d2 in opposite_pairs(self.traffic.directions):
            problems.append(f"lanes: cell {r},{c} has the opposing directions {d1} and {d2}")
        names = [z.name for z in self.traffic.zones]
        if len(set(names)) != len(names):
            problems.append("zones: duplicate zone names")
        starts = {tuple(a.start) for a in self.agvs}
        for z in self.traffic.zones:
            off = sorted(c for c in z.cells if not self.grid.is_free(c))
            if off:
                problems.append(f"zones.{z.name}: cell {off[0]} is not a free cell")
            inside = [c for c in z.cells if c in starts]
            if z.capacity is not None and len(inside) > z.capacity:
                problems.append(
                    f"zones.{z.name}: {len(inside)} AGVs start inside, capacity {z.capacity}"
                )
        if self.traffic.speed_zones and self.vehicle.accelerating:
            problems.append("zones: speed zones with acceleration are not modelled")
        return problems

    def handling(self, task: TaskSpec, stop: str) -> Duration | None:
        """The handling time of ``task`` at ``stop`` (``"pickup"`` or ``"dropoff"``), or None.

        The task's own figure if it has one, else the figure of the station at
        that cell; None when neither gives one (no handling there).

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> s = Scenario("t", GridMap.from_text("...."), (AgvSpec("A", (0, 0)),),
        ...              (TaskSpec("J", (0, 3), (0, 1)),),
        ...              stations=(Station("M", (0, 3), handling_time=Duration.constant(5)),))
        >>> s.handling(s.tasks[0], "dropoff"), s.handling(s.tasks[0], "pickup")
        (Duration(kind='constant', params=(5.0,)), None)
        >>> s.handling_time(s.tasks[0], "dropoff"), s.handling_time(s.tasks[0], "pickup")
        (5.0, 0.0)
        """
        own = getattr(task, f"{stop}_handling")
        if own is not None:
            return own
        cell = getattr(task, stop)
        if cell is None:
            return None
        for station in self.stations:
            if station.cell == tuple(cell) and station.handling_time is not None:
                return station.handling_time
        return None

    def handling_time(self, task: TaskSpec, stop: str) -> float:
        """T the AGV of ``task`` handles at ``stop`` (its seeded draw; 0.0 without handling)."""
        duration = self.handling(task, stop)
        if duration is None:
            return 0.0
        return handling_duration(self.seed, task.id, stop, duration)

    @property
    def handles(self) -> bool:
        """Whether any task has a handling time at any of its stops."""
        return any(
            self.handling(t, stop) is not None for t in self.tasks for stop in HANDLING_STOPS
        )

    def vehicle_features(self) -> list[str]:
        """The parts of the vehicle model this scenario uses (``turning``, ``acceleration``,
        ``handling``); a policy that does not model one of them refuses the scenario.

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> Scenario("t", GridMap.from_text(".."), (AgvSpec("A", (0, 0)),), (),
        ...          vehicle=VehicleModel(turn_time=1)).vehicle_features()
        ['turning']
        """
        out = []
        if self.vehicle.turning:
            out.append("turning")
        if self.vehicle.accelerating:
            out.append("acceleration")
        if self.handles:
            out.append("handling")
        return out

    def features(self) -> list[str]:
        """Every model feature this scenario uses; a policy whose
        :attr:`~workshop_sim.policies.registry.PolicyEntry.features` lacks one refuses it.

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> Scenario("t", GridMap.from_text(".."), (AgvSpec("A", (0, 0)),), ()).features()
        []
        >>> Scenario("t", GridMap.from_text(">."), (AgvSpec("A", (0, 0)),), ()).features()
        ['lanes']
        >>> Scenario("t", GridMap.from_text(".."), (AgvSpec("A", (0, 0), battery=Battery(1.0)),),
        ...          (), stations=(Station("C", (0, 1), "charger", charging=ChargeCurve(1.0)),)
        ...          ).features()
        ['battery']
        """
        out = self.vehicle_features()
        if self.batteries:
            out.append("battery")
        if self.failures:
            out.append("failures")
        out += self.traffic.features()
        return out

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain data, saved with every result.

        Vehicle-model, battery, charger and failure keys, ``lanes`` and ``zones`` appear
        only when set, so a scenario without them saves what it saved before they
        existed.  One-way cells with one orthogonal direction are arrows of
        ``map.grid``; the others are ``lanes`` items ``{cells, direction}``.
        """

        def cells(obj: Any) -> Any:
            if isinstance(obj, Duration):
                return obj.to_data()
            if isinstance(obj, Battery | ChargeCurve | Failures):
                return obj.to_dict()
            if isinstance(obj, tuple):
                return [cells(v) for v in obj]
            if isinstance(obj, dict):
                return {k: cells(v) for k, v in obj.items()}
            return obj

        def record(obj: Any, optional: tuple[str, ...]) -> dict[str, Any]:
            out = {k: cells(getattr(obj, k)) for k in obj.__dataclass_fields__}
            for key in optional:
                if out[key] is None:
                    del out[key]
            if out.get("heading") is not None:
                out["heading"] = heading_name(out["heading"])
            # A job's own handling is saved as the scenario file writes it, so it loads back.
            for key in ("stops", "queue"):
                if out.get(key) == []:
                    del out[key]  # saved only when given, as before these keys existed
            own = {stop: out.pop(f"{stop}_handling", None) for stop in HANDLING_STOPS}
            if any(v is not None for v in own.values()):
                out["handling"] = {stop: v for stop, v in own.items() if v is not None}
            return out

        out = {
            "name": self.name,
            "seed": self.seed,
            "map": {
                "grid": self.grid.to_text(),
                "cell_size": self.grid.cell_size,
                "connectivity": self.grid.connectivity,
                "corner_cutting": self.grid.corner_cutting,
            },
            "stations": [record(s, ("handling_time", "charging")) for s in self.stations],
            "agvs": [record(a, ("heading", "battery", "failures")) for a in self.agvs],
            "tasks": [record(t, ()) for t in self.tasks],
            "planner": {"algorithm": self.planner.algorithm, **self.planner.params},
            "coordination": self.coordination.to_dict(),
            "simulation": self.simulation.to_dict(),
        }
        if not self.vehicle.ideal:
            out["vehicle"] = self.vehicle.to_dict()
        if self.dispatch != DispatchSpec():
            out["dispatch"] = self.dispatch.to_dict()
        if self.batteries:
            out["charging"] = self.charging.to_dict()
        lanes = self.lanes_to_dict()
        if lanes:
            out["lanes"] = lanes
        if self.traffic.zones:
            out["zones"] = [z.to_dict() for z in self.traffic.zones]
        return out

    def lanes_to_dict(self) -> list[dict[str, Any]]:
        """The one-way cells that ``map.grid`` cannot write as arrows, as ``lanes`` items.

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> s = Scenario("t", GridMap.from_text(">..", directions={(0, 1): [(1, 1), (0, 1)]}),
        ...              (AgvSpec("A", (0, 2)),), ())
        >>> s.to_dict()["map"]["grid"]
        '>..'
        >>> s.lanes_to_dict()  # doctest: +NORMALIZE_WHITESPACE
        [{'cells': [[0, 1]], 'direction': [0, 1]},
         {'cells': [[0, 1]], 'direction': [1, 1]}]
        """
        arrows = self.grid.arrow_cells()
        out = []
        for d in DIRECTIONS:
            cells = [
                [r, c]
                for (r, c), dirs in self.grid.directions.items()
                if d in dirs and (r, c) not in arrows
            ]
            if cells:
                out.append({"cells": cells, "direction": list(d)})
        return out
