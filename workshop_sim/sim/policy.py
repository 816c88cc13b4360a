"""The coordination-policy hook: how a multi-AGV strategy steers route planning.

A policy is consulted by the planner service right before every route is
planned and is told about every route that was planned.  It never moves AGVs
itself; it only chooses the edge weight the planner uses.  It reads the
workshop only through :class:`WorkshopView` (the simulation's
:class:`~workshop_sim.sim.workshop.Workshop` is one), so a policy can be tested
against a hand-made view.  Registered policies are in
:data:`workshop_sim.policies.registry.POLICIES`.
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

from workshop_sim.core.grid import Cell
from workshop_sim.planning.base import Weight
from workshop_sim.sim.messages import Booked, UnknownMessageError

if TYPE_CHECKING:
    import networkx as nx
    import numpy as np
    import simpy

    from workshop_sim.core.trace import Move
    from workshop_sim.scenario.model import TaskSpec
    from workshop_sim.sim.agv import Agv
    from workshop_sim.sim.record_points import RecordPoints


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
        :meth:`Policy.plan_weight`.
    ``record_points``
        The :class:`~workshop_sim.sim.record_points.RecordPoints` passage log.
    ``moves``
        The finished moves so far, in arrival order.
    ``schedules``
        Planned schedule of every dispatched AGV: ``agv id -> [(cell, t_arrive), ...]``
        as of its latest plan, assuming no waiting.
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


class Policy:
    """The default policy ``"none"``: plan every route on geometric lengths.

    Subclasses override :meth:`plan_weight` and :meth:`on_planned`.

    Examples
    --------
    >>> Policy().plan_weight(None, "AGV1", 0.0)
    'length'
    """

    name = "none"
    #: Whether the policy moves the AGVs itself (a traffic controller) instead of routes.
    controls_motion = False
    #: Whether the policy knows when each AGV's committed work ends (:meth:`arrival`);
    #: otherwise the dispatcher gives tasks to idle AGVs only, the nearest first.
    plans_ahead = False
    #: The fast search's heuristic for this policy's plans (see
    #: :meth:`~workshop_sim.planning.grid_search.GridSearch.astar`): ``"exact"`` pays a
    #: distance table per weight version and suits weights that differ from ``length``
    #: on much of the map.
    heuristic = "geometric"

    def start(self, workshop: Any, seed: int) -> None:
        """Called once the AGVs are in the workshop, before time 0 runs (a controller starts)."""

    def drive(self, agv: Any, goal: Cell) -> Generator[Any, Any, None]:
        """A controlling policy's leg of ``agv`` to ``goal``: returns once it is there."""
        raise NotImplementedError(f"policy {self.name!r} does not move AGVs")
        yield

    def plan_weight(self, workshop: WorkshopView, agv_id: str, now: float) -> Weight:
        """The ``weight=`` for the plan that ``agv_id`` is about to make at ``now``."""
        return "length"

    def on_planned(
        self, workshop: WorkshopView, agv_id: str, route: Sequence[Cell], times: Sequence[float]
    ) -> None:
        """Notification: ``agv_id`` will follow ``route``, reaching ``route[k]`` at ``times[k]``."""

    def arrival_times(self, workshop: Any, agvs: Sequence[Agv]) -> Callable[[Cell], np.ndarray]:
        """A :attr:`plans_ahead` policy's estimates: when each of ``agvs`` could reach a cell.

        Returns a function of the cell giving one time per AGV (an array), counting the
        work each has committed to; it is valid until the next booking (the
        dispatcher asks again on each assignment round, see
        :mod:`workshop_sim.sim.tasks`).
        """
        raise NotImplementedError(f"policy {self.name!r} does not estimate arrivals")

    def serve(self, agv: Agv, task: TaskSpec) -> Generator[simpy.Event, Any, None]:
        """How ``agv`` serves ``task``: by default the reactive core's :meth:`Agv.serve`.

        A policy that plans motion itself (``reservation``) drives the AGV here.
        """
        yield from agv.serve(task)

    def drive_booked(self, agv: Agv) -> Generator[simpy.Event, Any, None]:
        """Drive what this policy booked for the parked ``agv`` (after a ``Booked`` message)."""
        raise UnknownMessageError(Booked())
        yield  # pragma: no cover - makes this a generator
