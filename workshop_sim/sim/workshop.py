"""The workshop: a SimPy environment whose free cells are resources.

Every free cell is a ``simpy.PriorityResource`` of capacity 1 and every 2x2
block of cells has one more resource that diagonal moves through that block
take, so two AGVs never cross the two diagonals of a block at the same time.
The workshop owns the shared state that AGVs, the dispatcher, the deadlock
detector and coordination policies read, and the one event and move log.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence, Set
from typing import TYPE_CHECKING

import simpy

from workshop_sim.core.grid import Cell, GridMap, diagonal_block
from workshop_sim.core.trace import Event, Move
from workshop_sim.sim.cells import CellResources
from workshop_sim.sim.planner_service import PlannerService
from workshop_sim.sim.policy import Policy, RoutePolicy
from workshop_sim.sim.record_points import RecordPoints
from workshop_sim.sim.zones import ZoneGates, speed_limited
from workshop_sim.vehicle.durations import handling_duration
from workshop_sim.vehicle.model import IDEAL, VehicleModel

if TYPE_CHECKING:
    from workshop_sim.core.traffic import Zone
    from workshop_sim.scenario.model import Scenario, TaskSpec
    from workshop_sim.sim.agv import Agv
    from workshop_sim.sim.charging import Charging

#: The handling time (T) of a task at a stop (``"pickup"``, ``"dropoff"``), None without one.
Handling = Callable[["TaskSpec", str], "float | None"]


def no_handling(task: TaskSpec, stop: str) -> float | None:
    """No task is handled anywhere (the ideal point's default)."""
    return None


def scenario_handling(scenario: Scenario, seed: int) -> Handling:
    """The handling times of ``scenario``'s tasks in a run with root ``seed``.

    Each stop's figure (:meth:`~workshop_sim.scenario.model.Scenario.handling`)
    is drawn from its own stream of ``seed``, the run's seed (which ``run
    --seed`` and ``compare`` may set apart from the scenario's).

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> from workshop_sim.scenario.model import AgvSpec, Scenario, Station, TaskSpec
    >>> from workshop_sim.vehicle.durations import Duration
    >>> s = Scenario("t", GridMap.from_text("...."), (AgvSpec("A", (0, 0)),),
    ...              (TaskSpec("J", (0, 3), (0, 1)),),
    ...              stations=(Station("M", (0, 3), handling_time=Duration.constant(5)),))
    >>> handling = scenario_handling(s, seed=1)
    >>> handling(s.tasks[0], "dropoff"), handling(s.tasks[0], "pickup")
    (5.0, None)
    """
    if not scenario.handles:
        return no_handling

    def handling(task: TaskSpec, stop: str) -> float | None:
        duration = scenario.handling(task, stop)
        if duration is None:
            return None
        return handling_duration(seed, task.id, stop, duration)

    return handling


class CountingEnvironment(simpy.Environment):
    """A ``simpy.Environment`` that counts the events it processes (for benchmarks)."""

    def __init__(self, initial_time: float = 0) -> None:
        super().__init__(initial_time)
        self.processed = 0

    def step(self) -> None:
        self.processed += 1
        super().step()


class Workshop:
    """Shared state of one simulation run.

    Parameters
    ----------
    grid : GridMap
        The floor.
    planner : PlannerService
        Where AGVs get their routes.
    policy : RoutePolicy or MotionController
        The coordination policy: consulted before every plan of the reactive
        core, or in charge of all motion (:mod:`workshop_sim.sim.policy`).
    window : float
        Record-point window ``W`` in T.
    replan_after : float
        How long (T) a blocked AGV waits before re-planning.
    backoff_delay : float
        How long (T) an AGV pauses after backing off, and between a parked
        AGV's attempts to move aside.
    vehicle : VehicleModel
        Turn time, acceleration and braking of every AGV
        (:mod:`workshop_sim.vehicle`); the ideal point by default.
    handling : callable
        ``handling(task, stop)``: T to load (``stop="pickup"``) or unload
        (``"dropoff"``), or None where the task is not handled (no handling
        events); :func:`scenario_handling` gives a scenario's.
    zones : sequence of Zone
        The layout's zones (:mod:`workshop_sim.core.traffic`): each capacity zone
        becomes a resource of the reactive core (:mod:`workshop_sim.sim.zones`);
        speed limits are read from the graph's edges (``speed_limit``).

    Attributes
    ----------
    env : CountingEnvironment
    graph : networkx.Graph
        The planner's graph (policies may add weight attributes to it).
    cells : dict
        ``cell -> simpy.PriorityResource``.
    gates : ZoneGates
        The capacity zones, as resources (empty without any).
    speed_limited : bool
        Whether a speed zone limits some move of the graph.
    agvs : list of Agv
        In declaration order; the index is the tie-breaking part of priority
        (filled by :meth:`add_agv`).
    by_id : dict
        ``agv id -> Agv``.
    events, moves : list
        The trace, appended to where things happen.
    schedules : dict
        ``agv id -> [(cell, t_depart), ...]`` of each AGV's latest plan: when it
        leaves each cell (for the last cell, when it arrives there).
    charging : Charging or None
        The chargers and the charging strategy, when AGVs have batteries
        (:mod:`workshop_sim.sim.charging`; set before the AGVs are added).
    broken : dict
        ``agv id -> cell`` of every AGV broken down now (:mod:`workshop_sim.sim.breakdown`).
    """

    def __init__(
        self,
        grid: GridMap,
        planner: PlannerService,
        policy: Policy,
        window: float = 2.0,
        replan_after: float = 3.0,
        backoff_delay: float = 1.0,
        vehicle: VehicleModel = IDEAL,
        handling: Handling = no_handling,
        zones: Sequence[Zone] = (),
    ) -> None:
        self.env = CountingEnvironment()
        self.grid = grid
        self.graph = planner.graph
        self.planner = planner
        self.policy = policy
        self.window = window
        self.replan_after = replan_after
        self.backoff_delay = backoff_delay
        self.vehicle = vehicle
        self.handling = handling
        self.record_points = RecordPoints(window)
        self.cells: dict[Cell, simpy.PriorityResource] = CellResources(self.env, self.graph)
        self._blocks: dict[Cell, simpy.PriorityResource] = {}
        self.gates = ZoneGates(self.env, zones)
        self.speed_limited = speed_limited(self.graph)
        self.agvs: list[Agv] = []
        self.by_id: dict[str, Agv] = {}
        self.events: list[Event] = []
        self.moves: list[Move] = []
        self.schedules: dict[str, list[tuple[Cell, float]]] = {}
        self.charging: Charging | None = None
        self.broken: dict[str, Cell] = {}

    @property
    def routes(self) -> RoutePolicy:
        """The route policy the reactive core plans with (none under a motion controller)."""
        if not isinstance(self.policy, RoutePolicy):
            raise TypeError(
                f"policy {self.policy.name!r} moves the AGVs itself; the reactive core "
                "plans no routes under it"
            )
        return self.policy

    def add_agv(self, agv: Agv) -> None:
        """Register ``agv`` (its index is its position in :attr:`agvs`)."""
        self.agvs.append(agv)
        self.by_id[agv.id] = agv

    # -- state that AGVs and policies read ------------------------------------
    @property
    def now(self) -> float:
        return self.env.now

    def block(self, a: Cell, b: Cell) -> simpy.PriorityResource:
        """The resource of the 2x2 block crossed by the diagonal move ``a -> b``."""
        key = diagonal_block(a, b)
        res = self._blocks.get(key)
        if res is None:
            res = self._blocks[key] = simpy.PriorityResource(self.env, capacity=1)
        return res

    def holder(self, cell: Cell) -> Agv | None:
        """The AGV holding ``cell`` (standing on it or moving into or out of it)."""
        users = self.cells[cell].users
        return users[0].agv if users else None

    def in_motion(self, cell: Cell) -> bool:
        """Whether ``cell`` is held by an AGV that is moving into or out of it right now."""
        holder = self.holder(cell)
        return holder is not None and len(holder.held) == 2

    def is_vacant(self, cell: Cell) -> bool:
        """Whether nobody holds or has requested ``cell``."""
        res = self.cells[cell]
        return not res.users and not res.queue

    def held_cells(self) -> dict[Cell, str]:
        """``cell -> agv id`` for every cell currently held."""
        out = {}
        for agv in self.agvs:
            for cell in agv.held:
                out[cell] = agv.id
        return out

    def full_zone_cells(self, agv: Agv, leaving: Set[Cell] = frozenset()) -> set[Cell]:
        """The cells of the full capacity zones in which ``agv`` holds no place: it cannot
        enter them now (empty without capacity zones).

        A zone whose every holder stands on a cell of ``leaving`` (AGVs about to be
        told to move off, as a way out through them counts them) is not closed: it
        is freed as they go.
        """
        cells: set[Cell] = set()
        for gate in self.gates.by_name.values():
            if gate.full and gate.name not in agv.zones:
                if leaving and all(h.cell in leaving for h in gate.holders()):
                    continue
                cells |= gate.cells
        return cells

    def zone_cells_on(self, route: Sequence[Cell]) -> set[Cell]:
        """The cells of the capacity zones that ``route`` passes through: a parked AGV in
        one blocks the route as if it stood on it (empty without capacity zones)."""
        cells: set[Cell] = set()
        if self.gates:
            for gate in {g.name: g for c in route for g in self.gates.at(c)}.values():
                cells |= gate.cells
        return cells

    def cells_held_by_others(self, agv: Agv) -> set[Cell]:
        return {c for other in self.agvs if other is not agv for c in other.held}

    def closed_to(self, agv: Agv) -> set[Cell]:
        """The cells ``agv`` cannot enter now: held by others, or in a full capacity zone it
        is not in (what a route around the traffic avoids)."""
        closed = self.cells_held_by_others(agv)
        if self.gates:
            closed |= self.full_zone_cells(agv)
        return closed

    # -- the trace --------------------------------------------------------------
    def log(self, agv: str, task: str, event: str, detail: str = "") -> None:
        self.events.append(Event(self.env.now, agv, task, event, detail))
