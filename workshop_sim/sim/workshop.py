"""The workshop: a SimPy environment whose free cells are resources.

Every free cell is a ``simpy.PriorityResource`` of capacity 1 and every 2x2
block of cells has one more resource that diagonal moves through that block
take, so two AGVs never cross the two diagonals of a block at the same time.
The workshop owns the shared state that AGVs, the dispatcher, the deadlock
detector and coordination policies read, and the one event and move log.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import simpy

from workshop_sim.core.grid import Cell, GridMap, diagonal_block
from workshop_sim.core.trace import Event, Move
from workshop_sim.sim.planner_service import PlannerService
from workshop_sim.sim.policy import Policy, RoutePolicy
from workshop_sim.sim.record_points import RecordPoints

if TYPE_CHECKING:
    from workshop_sim.sim.agv import Agv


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

    Attributes
    ----------
    env : CountingEnvironment
    graph : networkx.Graph
        The planner's graph (policies may add weight attributes to it).
    cells : dict
        ``cell -> simpy.PriorityResource``.
    agvs : list of Agv
        In declaration order; the index is the tie-breaking part of priority
        (filled by :meth:`add_agv`).
    by_id : dict
        ``agv id -> Agv``.
    events, moves : list
        The trace, appended to where things happen.
    schedules : dict
        ``agv id -> [(cell, t_arrive), ...]`` of each AGV's latest plan.
    """

    def __init__(
        self,
        grid: GridMap,
        planner: PlannerService,
        policy: Policy,
        window: float = 2.0,
        replan_after: float = 3.0,
        backoff_delay: float = 1.0,
    ) -> None:
        self.env = CountingEnvironment()
        self.grid = grid
        self.graph = planner.graph
        self.planner = planner
        self.policy = policy
        self.window = window
        self.replan_after = replan_after
        self.backoff_delay = backoff_delay
        self.record_points = RecordPoints(window)
        self.cells: dict[Cell, simpy.PriorityResource] = {
            c: simpy.PriorityResource(self.env, capacity=1) for c in self.graph.nodes
        }
        self._blocks: dict[Cell, simpy.PriorityResource] = {}
        self.agvs: list[Agv] = []
        self.by_id: dict[str, Agv] = {}
        self.events: list[Event] = []
        self.moves: list[Move] = []
        self.schedules: dict[str, list[tuple[Cell, float]]] = {}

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

    def cells_held_by_others(self, agv: Agv) -> set[Cell]:
        return {c for other in self.agvs if other is not agv for c in other.held}

    # -- the trace --------------------------------------------------------------
    def log(self, agv: str, task: str, event: str, detail: str = "") -> None:
        self.events.append(Event(self.env.now, agv, task, event, detail))
