"""An AGV as a SimPy process: park, take a task, drive cell by cell, give way.

Motion follows the hold-request-release rule.  The AGV holds the cell it
stands on; to move it requests the next cell (priority key ``(task priority,
AGV index)``, lower first), holds both cells while it moves, and releases the
cell it left on arrival.  A request that cannot be granted at once is a
conflict: the AGV waits until it is granted, until ``replan_after`` T have
passed (it then re-plans around the cells held by others), or until the
deadlock resolver tells it to give way.

A move takes the motion model's time (:func:`workshop_sim.vehicle.motion.move_time`:
``length / speed`` for the ideal point).  With a vehicle model the AGV also
turns on the spot before a move that points elsewhere (:meth:`Agv.turn_to`),
loads and unloads at the stops of a job (:meth:`Agv.handle`), holding its cell
all the while, and brakes into every stop it foresees; a stop it did not
foresee is an emergency stop (:meth:`Agv.halt`).

What the AGV is doing is an :class:`~workshop_sim.sim.agv_state.AgvState`;
what it is told and what its waits end with are the typed messages of
:mod:`workshop_sim.sim.messages`.  The state machine is drawn in
``docs/simulation.md``.

Under a motion controller (:class:`~workshop_sim.sim.policy.MotionController`)
the AGV hands each task to the controller instead, which moves it only through
the methods :class:`~workshop_sim.sim.policy.ControlledAgv` lists
(:meth:`Agv.head_for`, :meth:`Agv.traverse`, :meth:`Agv.complete`,
:meth:`Agv.hand_leg`, ...).
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Generator, Sequence, Set
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import simpy

from workshop_sim.core.cell import format_cell
from workshop_sim.core.grid import Cell, diagonal_block
from workshop_sim.core.trace import DetailValue, Move, format_detail
from workshop_sim.planning import PlanResult, path_length
from workshop_sim.planning.turns import turn_penalty
from workshop_sim.sim.agv_state import AgvState
from workshop_sim.sim.breakdown import TaskHandedBack, break_down
from workshop_sim.sim.fleet import busy_routes, parked_cells, queued_cells, retreat_route
from workshop_sim.sim.messages import (
    BackOff,
    BreakdownDue,
    DriveLeg,
    GiveWay,
    GiveWayOrder,
    Granted,
    Recharge,
    Replan,
    TaskAssigned,
    Timeout,
    UnknownMessageError,
    WaitOutcome,
)
from workshop_sim.sim.policy import MotionController
from workshop_sim.sim.zones import ZoneGate, move_speed, route_speeds
from workshop_sim.vehicle.heading import heading_name, heading_of, turn_steps
from workshop_sim.vehicle.motion import Timetable, move_time, route_times

if TYPE_CHECKING:
    from workshop_sim.scenario.model import AgvSpec, TaskSpec
    from workshop_sim.sim.breakdown import FailureClock
    from workshop_sim.sim.deadlock import DeadlockResolver
    from workshop_sim.sim.policy import LegDriver
    from workshop_sim.sim.tasks import Dispatcher
    from workshop_sim.sim.workshop import Workshop

#: State transitions go to this logger at DEBUG level (never into the event log).
transitions = logging.getLogger("workshop_sim.sim.transitions")

#: A blocked AGV's patience doubles at most this many times (``replan_after * 2**16`` T).
PATIENCE_DOUBLINGS = 16

#: How often a boxed-in parked AGV tries to move aside, ``backoff_delay`` apart.
ASIDE_ATTEMPTS = 5

Key = tuple[float, int]


@dataclass
class PendingWait:
    """A request for ``cell``, or for a place in the capacity zone ``zone`` that a move
    into ``cell`` enters, that was not granted at once.

    ``order`` is the give-way order that interrupted the wait, from the moment
    it is sent until the AGV's process receives it (the AGV is then about to
    cancel its request, so it no longer counts as waiting for a cycle).
    """

    cell: Cell
    request: simpy.Event
    order: GiveWayOrder | None = None
    zone: ZoneGate | None = None


@dataclass(frozen=True)
class AsideRoute:
    """Where a parked AGV moves aside to, with which request key and patience per wait."""

    path: list[Cell]
    key: Key
    patience: float


class Agv:
    """One vehicle and its process.

    Parameters
    ----------
    workshop : Workshop
    spec : AgvSpec
    index : int
        Declaration order, the tie-breaking part of the request key.
    dispatcher : Dispatcher
        Told when this AGV parks (``assign``) and completes a task.
    deadlocks : DeadlockResolver
        Asked at the start of every wait whether it closes a cycle.

    Attributes
    ----------
    cell : cell
        Where it stands (or the cell it is leaving while moving).
    held : list of cells
        Cells it holds: one when standing, two while moving.
    state : AgvState
        What it is doing; changed only by :meth:`_become`.
    wait : PendingWait or None
        Its request for a cell that was not granted at once.
    route : list of cells
        Its remaining route, starting at ``cell``.
    goal : cell or None
        Where the current leg ends.
    aside_key : (float, int) or None
        Its request key while moving aside (the waiter's, or the front of the queue).
    heading : int
        Where it faces (:mod:`workshop_sim.vehicle.heading`): its spec's
        ``start_heading``, then the direction of its latest move or turn.
    at_speed : bool
        Whether it passed the centre of its cell at speed: its latest move did
        not brake into a stop there, and it has not stopped since (always
        False without acceleration, where stopping takes no time).
    failure : FailureClock or None
        When it next breaks down (:mod:`workshop_sim.sim.breakdown`); None if it never does.
    broken_from : AgvState
        What it was doing when it last broke down (it takes that up once repaired).
    standing_until : float
        The time before which it may not leave its cell: the end of its braking
        after an emergency stop (:meth:`halt`).
    carrying : bool
        Whether it carries its task's load (from the pickup until the task is completed).
    """

    def __init__(
        self,
        workshop: Workshop,
        spec: AgvSpec,
        index: int,
        dispatcher: Dispatcher,
        deadlocks: DeadlockResolver,
    ) -> None:
        self.ws = workshop
        self.dispatcher = dispatcher
        self.deadlocks = deadlocks
        self.id = spec.id
        self.index = index
        self.speed = spec.speed
        self.cell: Cell = tuple(spec.start)  # type: ignore[assignment]
        self.held: list[Cell] = [self.cell]
        self.task: TaskSpec | None = None
        self._state = AgvState.PARKED
        self.wait: PendingWait | None = None
        self.route: list[Cell] = [self.cell]
        self.goal: Cell | None = None
        self.aside_key: Key | None = None
        self.heading = spec.start_heading
        self.at_speed = False
        self.failure: FailureClock | None = None
        self.broken_from = AgvState.PARKED
        self.carrying = False
        self.standing_until = 0.0
        penalty = turn_penalty(workshop.vehicle, self.speed)
        self._turn_penalty = None if penalty.zero else penalty
        # Scenario validation guarantees distinct start cells, so this is granted at once.
        self._hold = workshop.cells[self.cell].request(priority=self.key)
        self._hold.agv = self
        #: Zone name -> the granted request of its place, for each capacity zone it is in.
        self.zones: dict[str, simpy.Event] = {}
        # Validation refuses more starts in a zone than its capacity: granted at once too.
        for gate in workshop.gates.at(self.cell):
            self.zones[gate.name] = self._zone_request(gate)
        self.wake = workshop.env.event()
        self._pause = workshop.env.event()
        # Whom the current pause after a back-off is for, and back-offs in this leg.
        self._pausing_for: Sequence[Agv] = ()
        self._backoffs = 0
        #: While it waits for a charger: the event an AGV that needs its cell triggers.
        self.charger_wait: simpy.Event | None = None
        #: The state of charge of its battery (None: it has none).
        charging = workshop.charging
        self.energy = (
            None if spec.battery is None or charging is None else charging.meter(self, spec.battery)
        )
        self.process = workshop.env.process(self.run())

    def __repr__(self) -> str:
        return f"Agv({self.id!r} at {self.cell}, {self.state.value})"

    @property
    def state(self) -> AgvState:
        return self._state

    @property
    def parked(self) -> bool:
        """Whether it stands without a task (and may be asked to move aside)."""
        return self._state is AgvState.PARKED

    @property
    def idle(self) -> bool:
        """Whether it is parked and nobody has woken it yet (it may get a task or a leg)."""
        return self._state is AgvState.PARKED and not self.wake.triggered

    @property
    def key(self) -> Key:
        """Request priority: (task priority, AGV index); parked AGVs come last."""
        if self.aside_key is not None:
            return self.aside_key
        return (self.task.priority if self.task else math.inf, self.index)

    @property
    def task_id(self) -> str:
        return self.task.id if self.task else ""

    @property
    def waiting_for(self) -> Cell | None:
        """The cell it has requested and is waiting for (or waits to enter a zone by)."""
        return self.wait.cell if self.wait is not None else None

    @property
    def waiting_zone(self) -> ZoneGate | None:
        """The full capacity zone it waits for a place in, if that is what it waits for."""
        return self.wait.zone if self.wait is not None else None

    @property
    def giving_way(self) -> bool:
        """Whether this AGV has been told to abandon its wait and has not yet done so."""
        return self.wait is not None and self.wait.order is not None

    def _become(self, state: AgvState, cause: str) -> None:
        """The one place the state changes; logs the transition at DEBUG level."""
        if not self._state.can_become(state):
            raise RuntimeError(f"{self.id}: no transition {self._state.value} -> {state.value}")
        if transitions.isEnabledFor(logging.DEBUG):
            transitions.debug(
                "%.6f %s %s -> %s (%s)", self.ws.now, self.id, self._state.value, state.value, cause
            )
        self._state = state

    def become(self, state: AgvState, cause: str) -> None:
        """Change the state from outside the AGV's own steps (a breakdown and its repair)."""
        self._become(state, cause)

    def break_if_due(self) -> Generator[simpy.Event, Any, None]:
        """At a cell boundary: break down if a failure has fallen due, and stand the repair.

        Raises :class:`~workshop_sim.sim.breakdown.TaskHandedBack` after the
        repair when the task went back to the queue (``on_failure: requeue``).
        """
        if self.failure is not None and self.failure.due(self.ws.now):
            handed_back = yield from break_down(self)
            if handed_back:
                raise TaskHandedBack

    # -- the process -------------------------------------------------------------
    def run(self) -> Generator[simpy.Event, Any, None]:
        """Park until the dispatcher assigns a task or someone needs this cell."""
        while True:
            self.route = [self.cell]
            self.goal = None
            if self.failure is not None and self.failure.due(self.ws.now):
                yield from break_down(self)
            self.dispatcher.assign()
            charging = self.ws.charging
            if self.energy is None or charging is None:
                message = yield self.wake
            else:
                message = yield from charging.park(self)
            self.wake = self.ws.env.event()
            match message:
                case TaskAssigned(task=task):
                    self._become(AgvState.DRIVING, "assigned")
                    self.task = task
                    try:
                        yield from self._serve(task)
                    except TaskHandedBack:
                        # Repaired, it stands parked where it broke down; or, low on
                        # charge, it still drives: to a charger (sim/charging.py).
                        if self.state is AgvState.DRIVING and charging is not None:
                            yield from charging.recharge(self, charging.strategy.charge_until)
                            self._become(AgvState.PARKED, "charged")
                        continue
                    if self.energy is not None and charging is not None:
                        yield from charging.after_job(self)
                    self._become(AgvState.PARKED, "completed")
                case BreakdownDue():
                    # A controller may have broken it down since (pibt: a push's arrival).
                    if self.failure is not None and self.failure.due(self.ws.now):
                        yield from break_down(self)
                case Recharge(target=target, opportunity=opportunity) if charging is not None:
                    self._become(AgvState.DRIVING, "to charger")
                    yield from charging.recharge(self, target, opportunity)
                    self._become(AgvState.PARKED, "charged")
                case DriveLeg(leg=leg, cause=cause):
                    self._become(AgvState.MOVING_ASIDE, cause)
                    yield from leg
                    self._become(AgvState.PARKED, "aside")
                case GiveWay(waiter=waiter, avoid=avoid):
                    self._become(AgvState.MOVING_ASIDE, f"yield for {waiter.id}")
                    yield from self.move_aside(waiter, avoid)
                    self._become(AgvState.PARKED, "aside")
                case _:
                    raise UnknownMessageError(message)

    def _serve(self, task: TaskSpec) -> Generator[simpy.Event, Any, None]:
        """Serve ``task`` as the policy's role says: a motion controller's way, or the core's."""
        policy = self.ws.policy
        if isinstance(policy, MotionController):
            yield from policy.serve(self, task)
        else:
            yield from self.serve(task)

    def serve(
        self, task: TaskSpec, drive: LegDriver | None = None
    ) -> Generator[simpy.Event, Any, None]:
        """Drive to the pickup (if any) and load, through the stops, then to the dropoff and
        unload; completed then.

        Loading and unloading take the task's handling times (:meth:`handle`;
        none by default, and then the task is completed on arrival).  Each leg
        is driven by ``drive(agv, goal)`` (a motion controller's), by default
        by the reactive core (:meth:`drive`).
        """
        if task.pickup is not None:
            yield from self.drive(tuple(task.pickup), "pickup", drive)
            yield from self.handle(task, "pickup")
            yield from self.break_if_due()
        for stop in task.stops:
            yield from self.drive(tuple(stop), "stop", drive)
        yield from self.drive(tuple(task.dropoff), "dropoff", drive)
        yield from self.handle(task, "dropoff")
        yield from self.break_if_due()
        self.complete(task)

    def complete(self, task: TaskSpec) -> None:
        """Log ``task`` completed where the AGV stands, tell the dispatcher, drop the task."""
        self.ws.log(self.id, task.id, "completed", format_detail(at=self.cell))
        self.dispatcher.completed(task, self)
        self.task = None
        self.carrying = False

    def standing(self, task: TaskSpec) -> bool:
        """Whether ``task`` must end with this AGV parked at its dropoff (one-shot MAPF)."""
        return self.dispatcher.is_standing(task)

    def assign(self, task: TaskSpec) -> None:
        """Wake this parked AGV with ``task`` (the dispatcher's call)."""
        self.wake.succeed(TaskAssigned(task))

    def hand_leg(self, leg: Generator[simpy.Event, Any, None], cause: str) -> bool:
        """Make this AGV, if :attr:`idle`, drive ``leg`` now and park again; whether it will.

        A motion controller's call, for what it booked for a parked AGV
        (``cause`` names it in the state log).
        """
        if not self.idle:
            return False
        self.wake.succeed(DriveLeg(leg, cause))
        return True

    def head_for(self, route: list[Cell]) -> None:
        """Drive ``route`` now: its first cell is where the AGV stands, its last the goal.

        A motion controller's call, before a leg and after each move of it, so
        that others read where the AGV is going (:attr:`route`).
        """
        self.route = route
        self.goal = route[-1]

    def interrupt_wait(self, order: GiveWayOrder) -> bool:
        """Make this AGV abandon its pending cell request and carry out ``order``.

        Only a wait that is still pending is interrupted (never a move), and
        at most one order is in flight; returns whether it was sent.
        """
        wait = self.wait
        if wait is None or wait.request.triggered or wait.order is not None:
            return False
        wait.order = order
        self.process.interrupt(order)
        return True

    def ask_to_yield(self, waiter: Agv, avoid: Set[Cell] | None = None) -> bool:
        """Ask a parked AGV to move out of ``waiter``'s way; returns whether it was asked.

        It moves to a cell outside ``avoid``, by default ``waiter``'s remaining
        route and the capacity zones that route passes through.  An AGV pausing
        after a back-off ends its pause instead, unless ``waiter`` is one it
        backed off for (it would only drive back into the same conflict): then,
        if ``waiter`` waits for the very cell it pauses on, it retreats further,
        off ``waiter``'s route, when it can (:meth:`_further_off`).  Any other
        AGV ignores the request.
        """
        if self._state is AgvState.PARKED and not self.wake.triggered:
            if avoid is None:
                avoid = set(waiter.route) | set(waiter.held) | self.ws.zone_cells_on(waiter.route)
            self.wake.succeed(GiveWay(waiter, avoid))
            return True
        asked = self.charger_wait
        if asked is not None and not asked.triggered:
            # Waiting for a charger, it makes way as a parked AGV does (sim/charging.py).
            avoid = set(waiter.route) | set(waiter.held) | self.ws.zone_cells_on(waiter.route)
            asked.succeed(GiveWay(waiter, avoid))
            return True
        if self._state is AgvState.PAUSING and not self._pause.triggered:
            if waiter not in self._pausing_for:
                self._pause.succeed()
                return True
            further = self._further_off(waiter)
            if further is not None:
                self._pause.succeed(further)
                return True
        return False

    def _further_off(self, waiter: Agv) -> list[Cell] | None:
        """A retreat off ``waiter``'s route, if ``waiter`` waits for this pausing AGV's cell.

        The pause was for ``waiter`` to pass, but where the AGV stands it only
        blocks it (the back-off found no cell off its route then): a cell off
        the route reachable now ends the stand-off.
        """
        if waiter.waiting_for not in self.held:
            return None
        ws = self.ws
        avoid = set(waiter.route) | set(waiter.held)
        path = retreat_route(ws, self, avoid, busy_routes(ws, self), fallback=True)
        return path if len(path) >= 2 else None

    # -- planning ---------------------------------------------------------------------
    def propose(self, goal: Cell, blocked: set[Cell] | Sequence[Cell] = ()) -> PlanResult:
        """Ask the route policy for a route to ``goal`` (not yet adopted).

        When turning takes time the planner also weighs the turns from the AGV's
        heading (:func:`~workshop_sim.planning.turns.turn_penalty` at its speed).
        A route avoids the cells of broken-down AGVs where one does (they stand
        there until repaired); where none does, the AGV queues behind them.
        """
        if self.ws.broken:
            around = self.ws.routes.propose(
                self.ws,
                self.id,
                self.cell,
                goal,
                {*blocked, *self.ws.broken.values()},
                self.heading,
                self._turn_penalty,
            )
            if around.success:
                return around
        return self.ws.routes.propose(
            self.ws, self.id, self.cell, goal, blocked, self.heading, self._turn_penalty
        )

    def adopt(self, path: list[Cell], event: str, reason: str) -> list[Cell]:
        """Take ``path`` as the route: log it and tell the policy the planned times.

        The times are the motion model's timetable of ``path`` from now
        (:meth:`timetable`): the policy hears when the AGV reaches each cell,
        and the schedule others read says when it leaves each one.
        """
        plan = self.timetable(path)
        times = list(plan.arrive)
        self.ws.schedules[self.id] = list(zip(path, plan.depart, strict=True))
        self.ws.routes.on_planned(self.ws, self.id, path, times)
        self.route = path
        self.ws.log(
            self.id,
            self.task_id,
            event,
            format_detail(
                reason=reason, to=path[-1], cells=len(path), length=float(times[-1] - times[0])
            ),
        )
        return path

    def drive_time(self, path: Sequence[Cell]) -> float:
        """How long driving ``path`` from its cell now takes this AGV, without hindrance.

        Its length over the speed for an ideal point; with turning, acceleration or speed
        zones, the motion model's timetable, since a retreat that starts with a turn on the
        spot takes that much longer, and whoever waits for it must wait that long.
        """
        ws = self.ws
        if ws.vehicle.ideal and not ws.speed_limited:
            return path_length(ws.graph, path) / self.speed
        return self.timetable(path).duration

    def timetable(self, path: Sequence[Cell]) -> Timetable:
        """When this AGV, driving ``path`` from its cell now without hindrance, is where.

        The motion model's timetable (:func:`~workshop_sim.vehicle.motion.route_times`)
        from the AGV's heading, and at speed if it passed its cell at speed.
        """
        graph = self.ws.graph
        lengths = [graph.edges[a, b]["length"] for a, b in itertools.pairwise(path)]
        return route_times(
            path,
            lengths,
            self.speed,
            self.ws.vehicle,
            heading=self.heading,
            moving=self.at_speed,
            start=self.ws.now,
            speeds=route_speeds(graph, path, self.speed) if self.ws.speed_limited else None,
        )

    def plan_route(
        self, goal: Cell, event: str, reason: str, avoid_others: bool = False
    ) -> list[Cell]:
        """Plan and adopt a route to ``goal``; with ``avoid_others``, around the cells it
        cannot enter now first (:meth:`~workshop_sim.sim.workshop.Workshop.closed_to`)."""
        if avoid_others:
            result = self.propose(goal, self.ws.closed_to(self))
            if result.success and len(result.path) > 1:
                return self.adopt(result.path, event, reason + "-around")
        result = self.propose(goal)
        if not result.success:
            self.ws.log(
                self.id, self.task_id, event, format_detail(reason=reason, to=goal, none=True)
            )
            return []
        return self.adopt(result.path, event, reason)

    def replan_after_timeout(self, goal: Cell, path: list[Cell]) -> list[Cell]:
        """Re-plan around the cells held by others (and full capacity zones), if the detour is
        worth it.

        A detour is taken only when it is at most ``replan_after * speed``
        metres longer than the route being waited on (about what another wait
        would cost); otherwise the AGV re-plans on the free map, which usually
        means it keeps waiting for the same cell.  Without this rule two AGVs
        can chase each other around a pillar for ever, each detouring in turn.
        Around a broken-down AGV any detour is taken: it stands there until it
        is repaired, and it never chases anyone.
        """
        around = self.propose(goal, self.ws.closed_to(self))
        if around.success and len(around.path) > 1:
            extra = path_length(self.ws.graph, around.path) - path_length(self.ws.graph, path)
            holder = self.ws.holder(path[1])
            broken = holder is not None and holder.state is AgvState.BROKEN
            if broken or extra <= self.ws.replan_after * self.speed:
                return self.adopt(around.path, "replanned", "timeout-around")
        return self.plan_route(goal, "replanned", "timeout")

    # -- driving ---------------------------------------------------------------------
    def drive(
        self, goal: Cell, leg: str, driver: LegDriver | None = None
    ) -> Generator[simpy.Event, Any, None]:
        """Drive to ``goal`` whatever happens on the way (the time cap ends hopeless runs).

        ``driver(agv, goal)`` drives the leg instead of the reactive core, when given.

        Re-planning is bounded: each wait that times out without the AGV
        having moved doubles its patience for the next one (``replan_after``,
        then twice, four times that, ... up to ``2**PATIENCE_DOUBLINGS`` times),
        and a granted move resets it.  A timeout while the cell's holder is
        moving re-plans nothing: the holder is about to free the cell or to
        stand in it, and the next timeout will tell which.  Without this, a
        congested fleet would re-plan every ``replan_after`` T for ever.
        """
        self.goal = goal
        policy = self.ws.policy
        if driver is None and isinstance(policy, MotionController):
            # A trip that is no task (to a charger): the controller books and drives it,
            # also from the goal itself (what it booked before is driven first).
            yield from policy.drive_to(self, goal)
            return
        if self.cell == goal:
            return
        if driver is not None:
            yield from driver(self, goal)
            return
        doublings = self._backoffs = 0
        path = self.plan_route(goal, "planned", leg)
        while self.cell != goal:
            patience = self.ws.replan_after * 2**doublings
            if len(path) < 2:
                self.halt()
                yield self.ws.env.timeout(patience)
                doublings = min(doublings + 1, PATIENCE_DOUBLINGS)
                path = self.plan_route(goal, "replanned", "retry", avoid_others=True)
                continue
            outcome = yield from self.step(path[1], patience)
            match outcome:
                case Granted():
                    doublings = 0
                    path = path[1:]
                    self.route = path
                case Replan(path=detour):
                    path = self.adopt(detour, "replanned", "deadlock")
                case BackOff():
                    yield from self.back_off(outcome)
                    path = self.plan_route(goal, "replanned", "backoff")
                case Timeout():
                    doublings = min(doublings + 1, PATIENCE_DOUBLINGS)
                    if not self.ws.in_motion(path[1]):
                        path = self.replan_after_timeout(goal, path)
                case _:
                    raise UnknownMessageError(outcome)

    def step(self, nxt: Cell, patience: float) -> Generator[simpy.Event, Any, WaitOutcome]:
        """Move one segment to the neighbouring cell ``nxt``; :class:`Granted` once moved.

        The AGV first faces ``nxt`` (:meth:`turn_to`), holding only its own
        cell.  A request not granted at once stops it (:meth:`halt`) and waits
        at most ``patience`` T; any other outcome of that wait is returned
        without moving.
        """
        # A failure that fell due while it stood (the clock clock) stops it before it sets off.
        yield from self.break_if_due()
        if self.ws.vehicle.turning:
            yield from self.turn_to(heading_of(self.cell, nxt))
        entered: list[str] = []
        if self.ws.gates:
            outcome = yield from self._enter_zones(nxt, patience, entered)
            if not isinstance(outcome, Granted):
                return outcome
        req = self.request(nxt)
        if not req.triggered:
            self.halt()
            outcome = yield from self._wait(req, nxt, patience)
            if not isinstance(outcome, Granted):
                self._leave_zones(entered)
                return outcome
        yield from self.traverse(nxt, req)
        return Granted()

    def _enter_zones(
        self, nxt: Cell, patience: float, entered: list[str]
    ) -> Generator[simpy.Event, Any, WaitOutcome]:
        """Take a place in each capacity zone the move into ``nxt`` enters, waiting at most
        ``patience`` T for each; the names taken are appended to ``entered``.

        On any outcome but :class:`Granted` the places taken are given back.
        """
        for gate in self.ws.gates.entered(self.zones, nxt):
            req = self._zone_request(gate)
            if not req.triggered:
                self.halt()
                outcome = yield from self._wait(req, nxt, patience, gate)
                if not isinstance(outcome, Granted):
                    self._leave_zones(entered)
                    return outcome
            self.zones[gate.name] = req
            entered.append(gate.name)
        return Granted()

    def _zone_request(self, gate: ZoneGate) -> simpy.Event:
        req = gate.resource.request(priority=self.key)
        req.agv = self
        return req

    def _leave_zones(self, names: Sequence[str]) -> None:
        """Give back the places of the zones ``names``."""
        gates = self.ws.gates.by_name
        for name in names:
            gates[name].resource.release(self.zones.pop(name))

    def request_zones(self, nxt: Cell) -> list[tuple[ZoneGate, simpy.Event]]:
        """Request a place, now, in each capacity zone the move into ``nxt`` enters.

        For a controller that booked the places (the AGV waits for any request
        not granted at once before it moves); each place is the AGV's from the
        request and is given back on arrival outside its zone.
        """
        out = []
        for gate in self.ws.gates.entered(self.zones, nxt):
            req = self.zones[gate.name] = self._zone_request(gate)
            out.append((gate, req))
        return out

    def request(self, nxt: Cell) -> simpy.Event:
        """Request the neighbouring cell ``nxt`` with this AGV's key (granted at once if free)."""
        req = self.ws.cells[nxt].request(priority=self.key)
        req.agv = self
        return req

    def traverse(
        self, nxt: Cell, req: simpy.Event, stop: bool | None = None
    ) -> Generator[simpy.Event, Any, None]:
        """Drive into ``nxt``, whose request ``req`` is granted: block, move, release, log.

        The AGV faces ``nxt`` first if it does not yet (:meth:`turn_to`, holding
        both cells), and an AGV that made an emergency stop stands out its
        braking time.  ``stop`` says whether it brakes to a stop in ``nxt``
        (None: as its route says, :meth:`stops_at`); a controller that plans a
        wait there passes True.
        """
        ws = self.ws
        env = ws.env
        self.held.append(nxt)
        src = self.cell
        model = ws.vehicle
        if model.turning:
            yield from self.turn_to(heading_of(src, nxt))
        block = block_req = None
        if src[0] != nxt[0] and src[1] != nxt[1]:
            # Holders of a block are moving, so this wait is always short.
            block = ws.block(src, nxt)
            block_req = block.request(priority=self.key)
            block_req.agv = self
            if not block_req.triggered:
                self.halt()
                yield from self._wait_block(block_req, src, nxt)
        if self.standing_until > env.now:
            yield env.timeout(self.standing_until - env.now)
        if stop is None:
            # Without acceleration a stop costs nothing, and none is ever unforeseen.
            stop = self.stops_at(nxt) if model.accelerating else True
        t_depart = self.depart(nxt)
        yield env.timeout(self.move_duration(nxt, stop))
        if block is not None:
            block.release(block_req)
        self.arrive(nxt, req, t_depart, at_speed=not stop)
        if self.energy is not None:
            if self.energy.empty:
                yield env.event()  # stranded: it stands here for the rest of the run
            charging = ws.charging
            if charging is not None and charging.hands_back(self):
                raise TaskHandedBack  # low on charge: the job goes back, the AGV to charge
        yield from self.break_if_due()

    def stops_at(self, nxt: Cell) -> bool:
        """Whether the AGV, about to move into ``nxt``, foresees a stop there.

        It stops at the end of its route, and before a heading change when
        turning takes time (it turns on the spot); it goes on at speed
        otherwise.  A move to a cell that is not next on its route ends in a stop.
        """
        route = self.route
        if len(route) < 3 or route[0] != self.cell or route[1] != nxt:
            return True
        return self.ws.vehicle.turning and heading_of(nxt, route[2]) != heading_of(self.cell, nxt)

    def move_duration(self, nxt: Cell, stop: bool) -> float:
        """T of the move from the AGV's cell to ``nxt``, braking to a stop there if ``stop``.

        The motion model's move time (:func:`~workshop_sim.vehicle.motion.move_time`):
        from a stop unless the AGV passed its cell at speed.
        """
        graph = self.ws.graph
        length = graph.edges[self.cell, nxt]["length"]
        speed = self.speed
        if self.ws.speed_limited:
            speed = move_speed(graph, self.cell, nxt, speed)
        return move_time(length, speed, self.ws.vehicle, not self.at_speed, stop)

    def halt(self) -> None:
        """Stand still on the cell from now: an AGV that passed it at speed stops at once.

        Such a stop was not foreseen (the AGV did not brake into it): with
        acceleration it is an ``emergency_stop``, and the AGV stands at least
        its braking time ``v / (2b)`` before it leaves the cell.
        """
        if not self.at_speed:
            return
        self.at_speed = False
        model = self.ws.vehicle
        if model.accelerating:
            self._log("emergency_stop", at=self.cell)
            self.standing_until = self.ws.now + model.stop_time(self.speed)

    def turn_to(self, heading: int) -> Generator[simpy.Event, Any, None]:
        """Face ``heading``: when turning takes time, stop and turn on the spot, holding the cell.

        The turn takes ``turn_time`` per 90 degrees (the shorter way round), between
        the events ``turn_start`` and ``turn_end``.  Without turn time the AGV
        just faces ``heading``.
        """
        model = self.ws.vehicle
        steps = turn_steps(self.heading, heading)
        if steps and model.turning:
            self.halt()
            self._log(
                "turn_start",
                at=self.cell,
                from_=heading_name(self.heading),
                to=heading_name(heading),
            )
            duration = model.turn_duration(steps)
            yield self.ws.env.timeout(duration)
            if self.failure is not None:
                self.failure.count(duration)
            self.heading = heading
            self._log("turn_end", at=self.cell, heading=heading_name(heading))
        self.heading = heading

    def handle(self, task: TaskSpec, stop: str) -> Generator[simpy.Event, Any, None]:
        """Load (``stop="pickup"``) or unload (``"dropoff"``) ``task`` where the AGV stands.

        Takes the task's handling time there (the workshop's ``handling``),
        between ``load_start``/``load_end`` or ``unload_start``/``unload_end``,
        standing on and holding the cell.  Nothing happens, and nothing is
        logged, where the task has no handling.
        """
        if stop == "pickup":
            self.carrying = True
        duration = self.ws.handling(task, stop)
        if duration is None:
            if self.energy is not None:
                self.energy.loaded = stop == "pickup"
            return
        self.halt()
        kind = "load" if stop == "pickup" else "unload"
        ws = self.ws
        ws.log(self.id, task.id, f"{kind}_start", format_detail(at=self.cell, duration=duration))
        t0 = ws.now
        yield ws.env.timeout(duration)
        if self.failure is not None:
            self.failure.count(duration)
        ws.log(self.id, task.id, f"{kind}_end", format_detail(at=self.cell))
        if self.energy is not None:
            self.energy.spend(self.energy.battery.handling_energy(duration), t0, ws.now)
            self.energy.loaded = stop == "pickup"
            if self.energy.empty:
                yield ws.env.event()  # stranded: it stands here for the rest of the run

    def depart(self, nxt: Cell) -> float:
        """Start the move to ``nxt`` (already granted and held); returns the departure time."""
        self.ws.record_points.record(self.cell, nxt, self.id, self.ws.now)
        return self.ws.now

    def arrive(self, nxt: Cell, req: simpy.Event, t_depart: float, at_speed: bool = False) -> None:
        """End the move to ``nxt``: leave the old cell, hold ``req``'s, log the move.

        The AGV then faces along the move, and passes ``nxt`` at speed if
        ``at_speed`` (the move did not brake into a stop there).
        """
        src = self.cell
        self.ws.cells[src].release(self._hold)
        self.held.remove(src)
        self._hold = req
        self.cell = nxt
        self.heading = heading_of(src, nxt)
        self.at_speed = at_speed
        self.ws.moves.append(Move(self.id, self.task_id, src, nxt, t_depart, self.ws.now))
        if self.zones:
            # Out of a zone on arrival outside it: its place is free again.
            self._leave_zones([n for n in self.zones if nxt not in self.ws.gates.by_name[n]])
        if self.failure is not None:
            self.failure.count(self.ws.now - t_depart)
        if self.energy is not None:
            length = self.ws.graph.edges[src, nxt]["length"]
            drain = self.energy.battery.drive_energy(length, self.energy.loaded)
            self.energy.spend(drain, t_depart, self.ws.now)

    def request_vacant(self, nxt: Cell) -> simpy.Event:
        """Take the vacant cell ``nxt`` at once, for a move a traffic controller ordered."""
        req = self.request(nxt)
        if not req.triggered:
            # The controller only moves into cells vacant at the start of a tick.
            req.cancel()
            raise RuntimeError(f"{self.id}: cell {format_cell(nxt)} is not vacant")
        self.held.append(nxt)
        return req

    def _log(self, event: str, **detail: DetailValue) -> None:
        """Log ``event`` of the current task; ``detail`` as in :func:`format_detail`."""
        self.ws.log(self.id, self.task_id, event, format_detail(**detail))

    def _wait(
        self, req: simpy.Event, nxt: Cell, patience: float, gate: ZoneGate | None = None
    ) -> Generator[simpy.Event, Any, WaitOutcome]:
        """Wait at most ``patience`` for ``req``: the cell ``nxt``, or a place in ``gate``.

        A parked holder is asked to make room: off this AGV's route, and for a
        zone out of the zone.
        """
        ws = self.ws
        env = ws.env
        self.wait = PendingWait(nxt, req, zone=gate)
        t0 = env.now
        if gate is None:
            holder = ws.holder(nxt)
            self._log("wait_start", cell=nxt, holder=holder.id if holder else "")
            if holder is not None:
                holder.ask_to_yield(self)
        else:
            holders = gate.holders()
            self._log("wait_start", zone=gate.name, cell=nxt, holder=holders[0].id)
            avoid = set(self.route) | set(self.held) | ws.zone_cells_on(self.route) | gate.cells
            for holder in holders:
                holder.ask_to_yield(self, avoid)
        order = self.deadlocks.on_wait(self)
        if order is None:
            try:
                yield req | env.timeout(patience)
            except simpy.Interrupt as interrupt:
                match interrupt.cause:
                    case Replan() | BackOff():
                        order = interrupt.cause
                    case _:
                        raise UnknownMessageError(interrupt.cause) from None
        self.wait = None
        outcome: WaitOutcome
        if req.triggered:
            outcome = Granted()
        else:
            req.cancel()
            outcome = order or Timeout()
        where = {"cell": nxt} if gate is None else {"zone": gate.name, "cell": nxt}
        self._log("wait_end", **where, waited=float(env.now - t0), outcome=outcome.name)
        return outcome

    def _wait_block(
        self, req: simpy.Event, src: Cell, nxt: Cell
    ) -> Generator[simpy.Event, Any, None]:
        # Only AGVs in motion hold a block, so this wait cannot deadlock.
        ws = self.ws
        t0 = ws.now
        user = ws.block(src, nxt).users[0]
        block = diagonal_block(src, nxt)
        self._log("wait_start", block=block, holder=user.agv.id)
        yield req
        self._log("wait_end", block=block, waited=float(ws.now - t0), outcome=Granted.name)

    def _follow(self, path: list[Cell], patience: float) -> Generator[simpy.Event, Any, None]:
        """Step along ``path`` until its end or the first step that does not move."""
        self.route = path
        for nxt in path[1:]:
            outcome = yield from self.step(nxt, patience)
            if not isinstance(outcome, Granted):
                return
            self.route = self.route[1:]

    # -- giving way --------------------------------------------------------------------
    def back_off(self, order: BackOff) -> Generator[simpy.Event, Any, None]:
        """Retreat along ``order.path`` (to break a deadlock or let a parked AGV out), then pause.

        The pause lasts ``backoff_delay`` T and then goes on, in steps of
        ``backoff_delay``, while one of ``order.others`` still has a cell this
        AGV left on its remaining route, up to ``4 * replan_after`` in total,
        doubled for every earlier back-off in the same leg (so that two AGVs
        that can never pass each other give up ever more slowly instead of
        taking turns for ever), so never longer than
        ``4 * replan_after * 2**PATIENCE_DOUBLINGS`` T.  It ends early when
        another AGV waits for this AGV's cell.  When one of ``order.others``
        waits for the cell the AGV pauses on and a cell off its route can be
        reached, the AGV retreats there and pauses on within the same bound.
        """
        ws = self.ws
        ws.log(
            self.id,
            self.task_id,
            "yielded",
            format_detail(reason=order.reason, **{"from": self.cell}, to=order.path[-1]),
        )
        self._become(AgvState.BACKING_OFF, order.reason)
        vacated = set(self.held)
        yield from self._follow(order.path, ws.replan_after)
        vacated.difference_update(self.held)
        self._become(AgvState.PAUSING, "retreated")
        self._pausing_for = order.others
        limit = 4 * ws.replan_after * 2 ** min(self._backoffs, PATIENCE_DOUBLINGS)
        self._backoffs += 1
        waited = 0.0
        while True:
            further, waited = yield from self._pause_for(order.others, vacated, limit, waited)
            if further is None:
                break
            ws.log(
                self.id,
                self.task_id,
                "yielded",
                format_detail(reason="pause", from_=self.cell, to=further[-1]),
            )
            self._become(AgvState.BACKING_OFF, "off its way")
            left = set(self.held)
            yield from self._follow(further, ws.replan_after)
            vacated |= left - set(self.held)
            self._become(AgvState.PAUSING, "retreated")
        self._pausing_for = ()
        self._become(AgvState.DRIVING, "pause over")

    def _pause_for(
        self, others: Sequence[Agv], vacated: set[Cell], limit: float, waited: float
    ) -> Generator[simpy.Event, Any, tuple[list[Cell] | None, float]]:
        """Pause until ``limit`` T have been waited (``waited`` already), or it may go on.

        Returns a retreat further off the way of one of ``others`` if one is to
        be driven first (:meth:`_further_off`), and the time waited so far.
        """
        ws = self.ws
        while waited < limit:
            self._pause = ws.env.event()
            # Past the first 4 * replan_after, look ever less often (a long pause is a stand-off).
            step = ws.backoff_delay if waited < 4 * ws.replan_after else waited
            step = min(step, limit - waited)
            t0 = ws.now
            yield self._pause | ws.env.timeout(step)
            if self._pause.triggered:
                return self._pause.value, waited + (ws.now - t0)
            waited += step
            if not any(c in o.route for o in others if not o.parked for c in vacated):
                break
            for other in others:
                further = self._further_off(other)
                if further is not None:
                    return further, waited
        return None, waited

    def move_aside(self, waiter: Agv, avoid: Set[Cell]) -> Generator[simpy.Event, Any, None]:
        """Leave this parking cell for a nearby vacant cell outside ``avoid``.

        A cell off every busy AGV's route is preferred.  When the way out is
        blocked (a parked AGV at the end of a dead end), the blockers make
        room: parked AGVs on the way out move aside too, and AGVs queued on it
        (the waiter, and those behind it) back off, the farthest first, while
        this AGV queues for the first cell out ahead of everyone.  After
        :data:`ASIDE_ATTEMPTS` tries, ``backoff_delay`` apart, it gives up (the
        waiter re-plans after ``replan_after``).
        """
        aside = yield from self._aside_route(waiter, set(avoid))
        if aside is None:
            self.route = [self.cell]
            return
        self.ws.log(
            self.id,
            "",
            "yielded",
            format_detail(
                reason="parked", **{"for": waiter.id, "from": self.cell}, to=aside.path[-1]
            ),
        )
        self.aside_key = aside.key
        self.goal = aside.path[-1]
        try:
            yield from self._follow(aside.path, aside.patience)
        finally:
            self.aside_key = None

    def _aside_route(
        self, waiter: Agv, avoid: set[Cell]
    ) -> Generator[simpy.Event, Any, AsideRoute | None]:
        """Up to :data:`ASIDE_ATTEMPTS` searches for a cell to move aside to, or a way out."""
        ws = self.ws
        key = waiter.key
        for attempt in range(ASIDE_ATTEMPTS):
            if attempt:
                yield ws.env.timeout(ws.backoff_delay)
            path = retreat_route(ws, self, avoid, busy_routes(ws, self), fallback=True)
            if len(path) >= 2:
                return AsideRoute(path, key, ws.replan_after)
            way_out = self._way_out(avoid, parked_cells(ws, self), queued_cells(ws, self))
            if way_out is not None:
                return way_out
        return None

    def _way_out(
        self, avoid: set[Cell], parked: set[Cell], queued: dict[Cell, Agv]
    ) -> AsideRoute | None:
        """A way out through parked and queued AGVs whose queued ones were told to back off.

        Each first step is tried in turn (a way out may exist on one side
        only).  Parked AGVs on a way out are asked to move aside in any case.
        The way out is queued for at the front of the queue, so that nobody
        else slips into the gap the blockers leave.
        """
        ws = self.ws
        first_steps = list(ws.graph.neighbors(self.cell))
        for first in first_steps:
            others = set(first_steps) - {first}
            exit_path = retreat_route(
                ws,
                self,
                avoid,
                busy_routes(ws, self),
                fallback=True,
                passable=parked | set(queued),
                closed=others,
            )
            if len(exit_path) < 2:
                continue
            self.route = exit_path
            for cell in exit_path[1:]:
                holder = ws.holder(cell)
                if holder is not None and cell not in queued:
                    holder.ask_to_yield(self, avoid | set(exit_path))
            # AGVs queued on the way out back off, the farthest first.
            blockers = list(dict.fromkeys(queued[c] for c in exit_path[:0:-1] if c in queued))
            patience = self._let_out(blockers, exit_path) if blockers else None
            if patience is not None:
                return AsideRoute(exit_path, (-math.inf, self.index), patience)
        return None

    def _let_out(self, blockers: list[Agv], exit_path: list[Cell]) -> float | None:
        """Tell the waiting ``blockers`` (farthest out first) to back off ``exit_path``.

        Each gets a retreat off the way out to a distinct cell, through cells
        that are vacant or held by blockers farther out (they move first).  A
        retreat out of the capacity zones the way out crosses is preferred: a
        blocker that stays inside one keeps its place there, and the way out
        would wait for it.  Nobody is told anything unless every blocker has a
        retreat.  Returns how long to wait for each cell of the way out (as long
        as the slowest retreat takes, and then some), or None if nobody was told.
        """
        ws = self.ws
        exit_cells = set(exit_path)
        plans = None
        zones = ws.zone_cells_on(exit_path)
        if zones:
            plans = self._let_out_plans(blockers, exit_cells | zones)
        if plans is None:
            plans = self._let_out_plans(blockers, exit_cells)
        if plans is None:
            return None
        sent = False
        for blocker, route in plans:
            order = BackOff(route, [self], f"let-out-{self.id}")
            sent = blocker.interrupt_wait(order) or sent
        if not sent:
            return None
        return ws.replan_after + max(blocker.drive_time(route) for blocker, route in plans)

    def _let_out_plans(
        self, blockers: list[Agv], avoid: set[Cell]
    ) -> list[tuple[Agv, list[Cell]]] | None:
        """A retreat for every blocker to a distinct cell outside ``avoid``, or None."""
        ws = self.ws
        reserved: set[Cell] = set()
        ahead: set[Cell] = set()
        plans = []
        for blocker in blockers:
            route = retreat_route(
                ws,
                blocker,
                avoid | reserved,
                busy_routes(ws, blocker),
                fallback=True,
                passable=ahead - reserved,
                closed=reserved,
            )
            if not route:
                return None
            reserved.add(route[-1])
            ahead.update(blocker.held)
            plans.append((blocker, route))
        return plans
