"""The two roles a coordination policy plays, as narrow protocols.

A policy is exactly one of:

:class:`RoutePolicy`
    The reactive core of :mod:`workshop_sim.sim.agv` moves the AGVs (hold,
    request, wait, re-plan, give way); the route policy only chooses what each
    of their plans minimises.  ``none`` and ``load-balancing`` are route policies.
:class:`MotionController`
    The controller owns how AGVs move: the AGV process hands it each task and
    drives what the controller gives it.  ``reservation`` (drive this schedule)
    and ``pibt`` (the fleet moves one step per tick) are controllers.

A controller that knows when each AGV's committed work ends is also an
:class:`ArrivalEstimates`; the dispatcher then gives tasks to busy AGVs too
(:mod:`workshop_sim.sim.tasks`).  The core asks which role a policy plays by its
type (``isinstance``) and nothing else.  Each class lists what a policy may
override and what it may call, as SimPy's resources list their extension
points: a policy overrides the one or two methods its role names.

Policies read the workshop through :class:`WorkshopView` and an AGV through
:class:`VehicleView`; a controller changes an AGV only through the methods of
:class:`ControlledAgv` (which :class:`~workshop_sim.sim.agv.Agv` implements), so
a policy can be tested against hand-made views.  Registered policies are in
:data:`workshop_sim.policies.registry.POLICIES`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Collection, Generator, Mapping, Sequence
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

from workshop_sim.core.grid import Cell
from workshop_sim.planning.base import Weight

if TYPE_CHECKING:
    import networkx as nx
    import numpy as np
    import simpy

    from workshop_sim.core.trace import Move
    from workshop_sim.planning import PlanResult
    from workshop_sim.planning.turns import TurnPenalty
    from workshop_sim.scenario.model import TaskSpec
    from workshop_sim.sim.breakdown import FailureClock
    from workshop_sim.sim.record_points import RecordPoints
    from workshop_sim.sim.zones import ZoneGate
    from workshop_sim.vehicle.motion import Timetable


class VehicleView(Protocol):
    """What a policy may read of one AGV."""

    @property
    def parked(self) -> bool:
        """Whether it stands without a task."""

    @property
    def route(self) -> Sequence[Cell]:
        """Its remaining route, starting at the cell it stands on (or is leaving)."""

    @property
    def held(self) -> Sequence[Cell]:
        """The cells it holds: one when standing, two while moving."""


class WorkshopView(Protocol):
    """What a policy may read of the workshop (and write: weight attributes of ``graph``).

    ``graph``
        The networkx grid graph.  Edge attribute ``length`` is geometric and
        must never be overwritten; a policy writes its own attribute (for
        example ``balanced_length``) and returns that name from
        :meth:`RoutePolicy.plan_weight`.
    ``record_points``
        The :class:`~workshop_sim.sim.record_points.RecordPoints` passage log.
    ``moves``
        The finished moves so far, in arrival order.
    ``schedules``
        Planned schedule of every dispatched AGV: ``agv id -> [(cell, t_depart), ...]``
        as of its latest plan, assuming no waiting: when it leaves each cell
        (enters the next segment), and for the last cell when it arrives there.
        Without a vehicle model an AGV leaves a cell when it arrives.
    ``by_id``
        ``agv id -> VehicleView``.
    ``held_cells()``
        ``cell -> agv id`` for every cell currently held.
    ``now`` and ``window``
        Current simulation time and the record-point window ``W`` (T).
    """

    @property
    def graph(self) -> nx.Graph: ...

    @property
    def record_points(self) -> RecordPoints: ...

    @property
    def moves(self) -> Sequence[Move]: ...

    @property
    def schedules(self) -> Mapping[str, Sequence[tuple[Cell, float]]]: ...

    @property
    def by_id(self) -> Mapping[str, VehicleView]: ...

    @property
    def now(self) -> float: ...

    @property
    def window(self) -> float: ...

    def held_cells(self) -> dict[Cell, str]: ...


#: A controller's way of driving one AGV one leg, to the goal cell: a SimPy process body.
LegDriver = Callable[["ControlledAgv", Cell], Generator["simpy.Event", Any, None]]


class ControlledAgv(VehicleView, Protocol):
    """What a :class:`MotionController` may read of an AGV and call on it.

    Read: ``id``, ``index`` (declaration order), ``speed``, ``cell``, ``goal``,
    ``task``, ``task_id``, ``idle``, ``heading`` (0-7, :mod:`workshop_sim.vehicle.heading`)
    ``at_speed`` (it passed its cell's centre at speed) and ``standing_until`` (the end
    of its braking after an emergency stop) besides
    :class:`VehicleView`'s.  Call:

    ``serve(task, drive)``
        The core's way of serving a task: each stop is a leg driven by ``drive``,
        then the task is completed.
    ``head_for(route)``
        Say which route it drives now (its first cell the AGV's, its last the goal).
    ``request(cell)``, ``traverse(cell, request, stop=None)``
        Request a neighbouring cell, and drive into it once granted, in the
        motion model's time; ``stop``: whether it brakes to a stop there (None:
        at the end of its route and before a turn, ``stops_at(cell)``).
    ``request_zones(cell)``
        Request a place in each capacity zone a move into ``cell`` enters:
        ``(gate, request)`` pairs, to be granted before the move.
    ``turn_to(heading)``, ``handle(task, stop)``
        Turn on the spot (``turn_start``/``turn_end``), load or unload at a
        stop of ``task`` (``load_*``/``unload_*``): generators that hold the
        AGV's cell and take the vehicle model's time (none when it has none).
    ``halt()``
        Stand still from now (an emergency stop if it passed its cell at speed).
    ``move_duration(cell, stop)``, ``timetable(path)``
        The motion model's time of the next move, and of a route from now.
    ``request_vacant(cell)``, ``depart(cell)``, ``arrive(cell, request, t_depart, at_speed)``
        A move ordered by a controller that times it itself.
    ``complete(task)``
        Log the task completed and tell the dispatcher.
    ``standing(task)``
        Whether the task must end with this AGV parked at its dropoff.
    ``hand_leg(leg, cause)``
        Make an idle AGV drive ``leg`` (a generator), then park again.
    ``failure``, ``break_if_due()``
        Its failure clock (None if it never breaks down), and the cell boundary
        where a failure that fell due takes effect (:mod:`workshop_sim.sim.breakdown`).
    """

    id: str
    index: int
    speed: float
    cell: Cell
    goal: Cell | None
    task: TaskSpec | None
    heading: int
    at_speed: bool
    standing_until: float
    failure: FailureClock | None

    @property
    def idle(self) -> bool: ...

    @property
    def task_id(self) -> str: ...

    def serve(
        self, task: TaskSpec, drive: LegDriver | None = None
    ) -> Generator[simpy.Event, Any, None]: ...

    def head_for(self, route: list[Cell]) -> None: ...

    def request(self, nxt: Cell) -> simpy.Event: ...

    def request_zones(self, nxt: Cell) -> list[tuple[ZoneGate, simpy.Event]]: ...

    def traverse(
        self, nxt: Cell, req: simpy.Event, stop: bool | None = None
    ) -> Generator[simpy.Event, Any, None]: ...

    def stops_at(self, nxt: Cell) -> bool: ...

    def turn_to(self, heading: int) -> Generator[simpy.Event, Any, None]: ...

    def handle(self, task: TaskSpec, stop: str) -> Generator[simpy.Event, Any, None]: ...

    def halt(self) -> None: ...

    def move_duration(self, nxt: Cell, stop: bool) -> float: ...

    def timetable(self, path: Sequence[Cell]) -> Timetable: ...

    def request_vacant(self, nxt: Cell) -> simpy.Event: ...

    def depart(self, nxt: Cell) -> float: ...

    def arrive(
        self, nxt: Cell, req: simpy.Event, t_depart: float, at_speed: bool = False
    ) -> None: ...

    def complete(self, task: TaskSpec) -> None: ...

    def standing(self, task: TaskSpec) -> bool: ...

    def hand_leg(self, leg: Generator[simpy.Event, Any, None], cause: str) -> bool: ...

    def break_if_due(self) -> Generator[simpy.Event, Any, None]: ...


class RoutePolicy(ABC):
    """A policy that chooses what each route the reactive core plans minimises.

    Override:

    :meth:`plan_weight` (required)
        The ``weight=`` of the plan an AGV is about to make.
    :attr:`heuristic`
        The fast search's heuristic for these weights (see
        :meth:`~workshop_sim.planning.grid_search.GridSearch.astar`): ``"exact"``
        pays a distance table per weight version and suits weights that differ
        from ``length`` on much of the map; default ``"geometric"``.
    :meth:`on_planned`
        Hear of every route an AGV adopts, with its planned times.
    :meth:`start`
        Set up once the AGVs stand in the workshop, before time 0 runs.

    It may read the workshop through :class:`WorkshopView` and write weight
    attributes of its graph; it never moves an AGV.  The core calls
    :meth:`propose`, which is not to be overridden.
    """

    #: The name a scenario's ``coordination.policy`` gives it (its registry entry's).
    name: ClassVar[str]
    heuristic: ClassVar[str] = "geometric"

    def start(self, workshop: WorkshopView, seed: int) -> None:
        """Called once the AGVs are in the workshop, before time 0 runs."""
        return

    @abstractmethod
    def plan_weight(self, workshop: WorkshopView, agv_id: str, now: float) -> Weight:
        """The ``weight=`` for the plan that ``agv_id`` is about to make at ``now``."""

    def on_planned(
        self, workshop: WorkshopView, agv_id: str, route: Sequence[Cell], times: Sequence[float]
    ) -> None:
        """Notification: ``agv_id`` will follow ``route``, reaching ``route[k]`` at ``times[k]``."""
        return

    def propose(
        self,
        workshop: Any,
        agv_id: str,
        start: Cell,
        goal: Cell,
        blocked: Collection[Cell],
        heading: int | None = None,
        turn_penalty: TurnPenalty | None = None,
    ) -> PlanResult:
        """A route for ``agv_id`` from ``start`` to ``goal`` on this policy's weight and heuristic.

        The weight is computed only when it can matter
        (:meth:`~workshop_sim.sim.planner_service.PlannerService.plan_on`).  The
        AGV's ``heading`` and ``turn_penalty`` (when turning takes time) go to
        the planner, in the weight's units.
        """
        return workshop.planner.plan_on(
            agv_id,
            start,
            goal,
            lambda: self.plan_weight(workshop, agv_id, workshop.now),
            blocked,
            self.heuristic,
            heading,
            turn_penalty,
        )


class MotionController(ABC):
    """A policy that owns how AGVs move: the AGV process hands it every task.

    Override:

    :meth:`serve` (required)
        How an AGV serves a task, as a SimPy process body: drive it along a
        booked schedule (``reservation``), or let ``agv.serve(task, drive)``
        drive each leg with the controller's own ``drive`` (``pibt``).
    :meth:`start`
        Set up once the AGVs stand in the workshop, before time 0 runs (a
        controller that moves the fleet starts its process here).
    :meth:`on_breakdown`, :meth:`on_repaired`
        Hear of an AGV breaking down on its cell and of its repair.
    :meth:`drive_to`, :meth:`hold`, :meth:`release`, :meth:`stand_by`, :meth:`parked`
        Drive a trip that is no task (a battery's to a charger), keep an AGV
        on its cell while it charges, keep it while it waits for a charger
        (held, by default), and drive what was booked for an AGV that had been
        woken for something else when it parks.
        A trip to a charger may book the charging dwell too (its length from
        ``workshop.charging.dwell``): the AGV is then not held while it charges.

    It changes an AGV only through the methods :class:`ControlledAgv` lists,
    and may hand an idle AGV more to drive (``agv.hand_leg``).  The reactive
    core (waits, re-planning, deadlock resolution, giving way) is never
    involved, so no route policy is consulted under a controller.
    """

    name: ClassVar[str]

    def start(self, workshop: Any, seed: int) -> None:
        """Called once the AGVs are in the workshop, before time 0 runs."""
        return

    @abstractmethod
    def serve(self, agv: ControlledAgv, task: TaskSpec) -> Generator[simpy.Event, Any, None]:
        """Drive ``agv`` through ``task`` until it is completed (``agv.complete``)."""

    def on_breakdown(self, agv: ControlledAgv) -> None:
        """Notification: ``agv`` broke down on its cell now and holds it until repaired.

        Its task, if it went back to the queue, is no longer ``agv.task``
        (:mod:`workshop_sim.sim.breakdown`).
        """
        return

    def on_repaired(self, agv: ControlledAgv) -> None:
        """Notification: ``agv``'s repair ended now; it takes up its task or parks."""
        return

    def drive_to(self, agv: ControlledAgv, goal: Cell) -> Generator[simpy.Event, Any, None]:
        """Drive ``agv`` to ``goal`` on a trip that is no task (to a charger or its queue).

        It stands there, as a parked AGV would, until the caller drives it on.
        """
        raise TypeError(f"policy {self.name!r} drives no trips besides tasks")

    def hold(self, agv: ControlledAgv) -> None:
        """``agv`` must stand on its cell from now (it charges, or waits for a charger)."""
        return

    def release(self, agv: ControlledAgv) -> None:
        """``agv`` may be moved again (the end of :meth:`hold`)."""
        return

    def stand_by(
        self, agv: ControlledAgv, granted: simpy.Event
    ) -> Generator[simpy.Event, Any, None]:
        """``agv`` waits for a charger until ``granted``: held on its cell by default."""
        self.hold(agv)
        yield granted
        self.release(agv)

    def parked(self, agv: ControlledAgv) -> None:
        """``agv`` parks, idle: hand it anything booked while it was busy (``agv.hand_leg``)."""
        return


class ArrivalEstimates(ABC):
    """A controller that knows when each AGV's committed work ends.

    Override :meth:`arrival_times` (required).  The dispatcher then gives each
    task to the AGV with the earliest estimated arrival at its first stop, busy
    or not (:mod:`workshop_sim.sim.tasks`); without it, to the nearest idle AGV.
    """

    @abstractmethod
    def arrival_times(
        self, workshop: Any, agvs: Sequence[ControlledAgv]
    ) -> Callable[[Cell], np.ndarray]:
        """When each of ``agvs`` could reach a cell, counting the work it has committed to.

        Returns a function of the cell giving one time per AGV (an array); it is
        valid until the next booking (the dispatcher asks again on each
        assignment round).
        """


#: Either role: what a workshop runs under.
Policy = RoutePolicy | MotionController
