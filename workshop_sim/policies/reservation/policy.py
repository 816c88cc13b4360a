"""The coordination policy ``reservation``: every AGV drives a schedule booked in one table.

When an AGV gets a task it plans, with SIPP in the shared
:class:`~workshop_sim.policies.reservation.planner.ReservationPlanner`, one schedule
through the pickup and the dropoff, waits included, and then parks at the
nearest cell where nobody is booked to pass (the dropoff itself when it can).
It then leaves each cell at its planned time: a wait before a departure is an
``env.timeout`` logged as ``planned_wait``, never a conflict.  The schedule is
timed by the vehicle model (:mod:`workshop_sim.vehicle`), and the AGV drives it
with the simulator's own primitives: at the pickup and at the dropoff it loads
or unloads (:meth:`~workshop_sim.sim.agv.Agv.handle`; the task is completed
when unloading ends), before a move that changes its heading it turns on the
spot (:meth:`~workshop_sim.sim.agv.Agv.turn_to`), then it waits out the rest of
its standing time, and each move brakes into a stop or passes the next cell at
speed as planned.  Because the
table books the same holding intervals the simulator's resources enforce,
every request of a booked move is granted at once.  A request that is not is a
disagreement between the table and the simulator, a bug: it is logged as a
``reservation_miss`` event and an ERROR on the ``workshop_sim.policies.reservation.policy``
logger, and the AGV waits for the cell like any conflict (so the run stays
correct and the miss shows in ``conflict_wait_time``).

Traffic rules (:mod:`workshop_sim.core.traffic`): schedules follow the
directed graph of one-way lanes, a move a speed zone limits takes
``length / min(speed, limit)``, and the table books each capacity zone over
time (:mod:`~workshop_sim.policies.reservation.zones`), so no schedule puts
more AGVs in a zone than its capacity.  Before a move into a zone the AGV takes
its place there (:meth:`~workshop_sim.sim.agv.Agv.request_zones`), granted at
once as booked; one that is not is a ``reservation_miss`` of kind ``zone`` and
the AGV waits for it (``wait_start zone=NAME``) like for a cell.  An AGV parks
outside capacity zones when it can: parked inside, it would keep the zone.

Lifelong operation: an idle AGV holds its cell open-ended in the table.  When
a route needs that cell, the planner books the parked AGV a short schedule
aside, in the same table; the AGV is handed its bookings to drive
(:meth:`~workshop_sim.sim.agv.Agv.hand_leg`) and drives them (``yielded`` event,
``reason=aside-for-ID``).  An AGV still driving gets the aside appended to what
it has booked.  With ``coordination.reservation.detour: D`` a task's route that
goes round the parked AGVs (or waits for them) is booked instead when it is
ready at most D T later.  The reactive core (waiting, re-planning, deadlock
resolution, give-way) is never involved.

Order: tasks are planned when they are assigned, and the dispatcher assigns the
most urgent released tasks first, so within one instant urgent tasks book
first.  It gives each task to the AGV with the earliest estimated arrival at
its first stop (:meth:`ReservationPolicy.arrival_times`), which may be an AGV
still busy: the task then waits in the queue for it.  A more urgent task that
arrives later is planned around the bookings already made: committed schedules
are never re-planned, which is what makes their execution conflict-free.  It is
still assigned before less urgent tasks waiting in the queue.

Failures: when no schedule is found (for instance every way to the goal is
held open-ended by AGVs that cannot move aside), the AGV logs ``plan_failed``
and retries after ``simulation.replan_after`` T; meanwhile it drives anything
booked for it.  Nobody ever waits for a cell, so there is no deadlock.

Batches: with ``coordination.reservation.refine: R`` (R > 0), the AGVs that get their
tasks in the same instant are planned together at the end of that instant
(:func:`~workshop_sim.policies.reservation.batch.plan_batch`: a prioritised pass
that moves nobody aside, then R rounds of refinement that lower the sum of
their ready times), instead of one after another with asides.  Each batch
draws from its own stream of the root seed (``derive_rng(seed, "batch", k)``).
With R = 0 (the default) every task is planned the moment it is assigned.

Breakdowns (:mod:`workshop_sim.sim.breakdown`): the broken AGV's bookings end
where it stands, its cell held open-ended until the repair, and it is never
moved aside meanwhile (the dispatcher does not count on it either).  Every AGV
booked through that cell later has its bookings cut where it next stands still
as booked (the start of its next move not yet begun, at its planned departure;
where it was to pass at speed, after its braking time),
held open-ended there in turn, and so on for the AGVs booked through those
cells; each drives up to its cut and books the rest of its task from there.
This is the one way a committed schedule changes, and it keeps the table
exact: nobody waits for a cell.

Batteries (:mod:`workshop_sim.sim.charging`): a trip to a charger or to its
queue is booked like a task's schedule, ending with the AGV staying there
(:meth:`ReservationPolicy.drive_to`). The trip to the charger books the charging
dwell at its end, as a task books its handling: its length is the charge time
from the charge expected on arrival along the trip booked, so others are planned
around it at once; after it the AGV is an ordinary parked AGV on the charger.
While it waits for the charger it is parked where its trip left it, moved aside
like any parked AGV (:meth:`ReservationPolicy.stand_by`); during an opportunity
charge, which ends when a job comes, it is held as a broken AGV is
(:meth:`ReservationPolicy.hold`). Legs booked for an AGV while it was woken for
something else (a charge that found no charger free) are driven when it parks
again (:meth:`ReservationPolicy.parked`).

A standing task (one-shot MAPF: ``workshop-sim mapf``) is planned to end at
its dropoff for good; any other ends at the nearest cell where the AGV may
park.

With ``coordination.reservation.weights: load-balancing`` the spatial cost of each move is
the balanced length of eqs. 7-9
(:class:`~workshop_sim.policies.load_balancing.policy.LoadBalancingPolicy` computes it
right before each plan), combining the paper's mechanism with time windows.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable, Generator, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import simpy

from workshop_sim.core.grid import Cell, diagonal_block
from workshop_sim.core.seeding import derive_rng
from workshop_sim.core.trace import format_detail
from workshop_sim.planning.base import Weight
from workshop_sim.policies.load_balancing.policy import LoadBalancingPolicy
from workshop_sim.policies.reservation.batch import Request, plan_batch
from workshop_sim.policies.reservation.options import ReservationOptions
from workshop_sim.policies.reservation.planner import Commitment, PlanOutcome, ReservationPlanner
from workshop_sim.policies.reservation.schedule import Schedule
from workshop_sim.sim.breakdown import TaskHandedBack
from workshop_sim.sim.policy import (
    ArrivalEstimates,
    ControlledAgv,
    MotionController,
    WorkshopView,
)
from workshop_sim.sim.tasks import leg_reason
from workshop_sim.vehicle.heading import heading_of

if TYPE_CHECKING:
    from workshop_sim.scenario.model import TaskSpec
    from workshop_sim.sim.workshop import Workshop

log = logging.getLogger("workshop_sim.policies.reservation.policy")

#: Heuristic weight of every task search: schedules cost at most this many times the
#: cheapest, and dense traffic no longer makes each search explore around every wait.
SUBOPTIMALITY = 1.3

#: Planned waits shorter than this (T) are not logged (the clearance between holds).
MIN_LOGGED_WAIT = 1e-6

#: Bookings of one trip to a charger at most, each with the dwell the one before needed.
CHARGE_BOOKING_ROUNDS = 3


class ReservationPolicy(MotionController, ArrivalEstimates):
    """Plan each task's whole schedule ahead in a shared reservation table (see module docs).

    Attributes
    ----------
    planner : ReservationPlanner or None
        The shared table and search, built when the first task is served.
    misses : int
        Requests of booked moves that were not granted at once (0 unless there is a bug).
    failures : int
        Searches that found no schedule (each is retried).
    """

    name = "reservation"

    def __init__(self, options: ReservationOptions | None = None) -> None:
        super().__init__()
        self.options = ReservationOptions() if options is None else options
        balanced = self.options.weights == "load-balancing"
        self._balancer = LoadBalancingPolicy() if balanced else None
        self.planner: ReservationPlanner | None = None
        self._booked: dict[str, deque[Commitment]] = {}
        self._news: dict[str, simpy.Event] = {}
        self.misses = 0
        self.failures = 0
        self.refine = self.options.refine
        self._seed = 0
        self._batch: list[Request] = []
        self._batch_done: simpy.Event | None = None
        self._batches = 0
        # Breakdowns: the booking each AGV drives and the index of its next move not yet
        # started; where its drive must stop (booking, move index, time); the heading it
        # turned to for that move; how many visits of its task are done; and the visit
        # each task booking starts at (by id: a re-planned rest of a task starts later).
        self._progress: dict[str, tuple[Commitment, int]] = {}
        self._cut: dict[str, tuple[Commitment, int, float]] = {}
        self._facing: dict[str, int] = {}
        self._visited: dict[str, int] = {}
        self._first_visit: dict[int, int] = {}
        #: AGVs waiting for a charger: parked, but not counted on by the dispatcher.
        self._waiting: set[str] = set()

    def start(self, workshop: Workshop, seed: int) -> None:
        self.ws = workshop
        self._seed = seed

    # -- weights ----------------------------------------------------------------------
    def _weight(self, workshop: WorkshopView, agv_id: str, now: float) -> Weight:
        """The spatial weight of ``agv_id``'s next schedule: ``length`` or the balanced one."""
        if self._balancer is None:
            return "length"
        return self._balancer.plan_weight(workshop, agv_id, now)

    # -- dispatch ---------------------------------------------------------------------
    def arrival_times(
        self, workshop: Workshop, agvs: Sequence[ControlledAgv]
    ) -> Callable[[Cell], np.ndarray]:
        """Where and when each AGV's bookings end, plus the shortest drive from there.

        Waits for other AGVs are not counted: these are the estimates the
        dispatcher compares, not bookings.

        Examples
        --------
        >>> from workshop_sim.run.simulation import build_simulation
        >>> from workshop_sim.run.testing import tiny_scenario
        >>> policy = ReservationPolicy()
        >>> scenario = tiny_scenario(".....", [("A", (0, 0)), ("B", (0, 4))], [])
        >>> ws = build_simulation(scenario, policy=policy).workshop
        >>> policy.arrival_times(ws, ws.agvs)((0, 3)).tolist()
        [3.0, 1.0]
        """
        planner = self._attach(workshop)
        distances = planner.roads.distances
        ready = [planner.ready(a.id) for a in agvs]
        # One array gather per cell: the dispatcher asks for many cells per round.
        at = np.array([distances.index[cell] for cell, _t in ready], dtype=np.intp)
        starts = np.maximum(workshop.now, np.array([t for _cell, t in ready]))
        if planner.fixed or self._waiting:
            # A broken-down AGV is ready again only when repaired, one waiting for a
            # charger when charged: nobody knows when.
            away = planner.fixed | self._waiting
            starts[[a.id in away for a in agvs]] = np.inf
        speeds = np.array([a.speed for a in agvs])

        def times(cell: Cell) -> np.ndarray:
            return starts + distances.to(cell)[at] / speeds

        return times

    # -- booking ------------------------------------------------------------------------
    def _attach(self, ws: Workshop) -> ReservationPlanner:
        if self.planner is None:
            self.planner = ReservationPlanner(
                ws.graph,
                stay=False,
                suboptimality=SUBOPTIMALITY,
                vehicle=ws.vehicle,
                zones=[gate.zone for gate in ws.gates.by_name.values()],
                detour=self.options.detour,
            )
            for agv in ws.agvs:
                self.planner.add(agv.id, agv.cell, ws.now, agv.speed, agv.heading)
                self._booked[agv.id] = deque()
        return self.planner

    def _failed(
        self, ws: Workshop, agv_id: str, task_id: str, reason: object, attempt: int
    ) -> simpy.Event:
        """Count and log ``agv_id``'s failed plan; the event that wakes it before its retry."""
        self.failures += 1
        ws.log(
            agv_id,
            task_id,
            "plan_failed",
            format_detail(reason=reason, attempt=attempt, retry_in=ws.replan_after),
        )
        self._news[agv_id] = news = ws.env.event()
        return news

    def _deliver(self, ws: Workshop, commitments: list[Commitment]) -> None:
        """Queue each booked schedule for its AGV and make sure the AGV gets to drive it."""
        for c in commitments:
            self._booked[c.owner].append(c)
            agv = ws.by_id[c.owner]
            news = self._news.get(c.owner)
            if agv.hand_leg(self._drive_booked(agv), "booked"):
                continue
            if news is not None and not news.triggered:
                news.succeed()

    def serve(self, agv: ControlledAgv, task: TaskSpec) -> Generator[simpy.Event, Any, None]:
        """Book a schedule for ``task`` (retrying until one is found), then drive it.

        When a breakdown cuts the AGV's bookings (its own or one in its way),
        the rest of the task is booked again from where the cut leaves it.
        """
        self._visited[agv.id] = 0
        yield from self._book_task(agv, task)
        if self._short_of_charge(agv, task):
            # Withdrawn as a breakdown and its repair withdraw bookings, then handed back.
            self.on_breakdown(agv)
            self.on_repaired(agv)
            charging = self.ws.charging
            assert charging is not None
            charging.hand_back(agv)
            raise TaskHandedBack
        # Drive up to the dropoff; what is booked after it (the way to a
        # parking cell, asides) is driven as a parked AGV, so that the
        # dispatcher may give this AGV its next task at once.
        queue = self._booked[agv.id]
        while agv.task is task:
            if not any(c.reason == "task" for c in queue):
                yield from self._book_task(agv, task)
                continue
            yield from self._drive(agv, queue.popleft())
        if queue:
            self.ws.env.process(self._resume(agv))

    def _book_task(self, agv: ControlledAgv, task: TaskSpec) -> Generator[simpy.Event, Any, None]:
        """Book the visits of ``task`` not yet done (retrying until a schedule is found)."""
        ws = self.ws
        planner = self._attach(ws)
        offset = self._visited[agv.id]
        stops = list(task.visits)[offset:]
        handling = self._handling(task)[offset:]
        attempt = 0
        while True:
            weight = self._weight(ws, agv.id, ws.now)
            stay = agv.standing(task)
            if self.refine:
                outcome, own = yield from self._plan_in_batch(
                    ws, Request(agv.id, tuple(stops), task.priority, weight, stay, handling)
                )
            else:
                outcome = planner.plan(agv.id, stops, ws.now, weight, stay, handling)
                own = None
                self._deliver(ws, outcome.asides)
            if outcome.schedule is not None:
                break
            attempt += 1
            news = self._failed(ws, agv.id, task.id, outcome.failure, attempt)
            if self._booked[agv.id]:
                # Booked for it before it failed (an aside from its own batch): drive it now.
                news.succeed()
            yield ws.env.timeout(ws.replan_after) | news
            del self._news[agv.id]
            yield from self._drive_booked(agv)
        s = outcome.schedule
        self._log_leg(agv, task, s, 0, offset)
        if own is None:
            own = Commitment(agv.id, s, "task")
            self._deliver(ws, [own])
        if offset:
            self._first_visit[id(own)] = offset

    def _short_of_charge(self, agv: ControlledAgv, task: TaskSpec) -> bool:
        """Whether the schedule booked for ``task`` leaves ``agv`` too little charge.

        The dispatcher judged the job on the shortest routes; the schedule
        booked may be longer and wait on the way.  Its drain is reckoned as the
        meter will drain it (what is booked before it too): when it would leave
        the AGV, at the dropoff, with less than the way to the nearest charger
        and half the reserve (:meth:`~workshop_sim.sim.charging.Charging.floor`),
        the job is handed back and the AGV charges first; not when it is
        charged to ``charge_until`` already (no charge would help it then).
        """
        charging, meter = self.ws.charging, agv.energy
        if charging is None or meter is None:
            return False
        now = self.ws.now
        soc = meter.soc_at(now)
        if soc >= charging.strategy.charge_until - 1e-9:
            return False
        b = meter.battery
        edges = self.ws.graph.edges
        handling = self._handling(task) or (0.0,) * len(task.visits)
        t = now
        for booking in self._booked[agv.id]:
            s = booking.schedule
            own = booking.reason == "task"
            # A task's schedule: up to its dropoff (it parks after), loaded from its pickup.
            last = s.reached[-1] if own else len(s.moves)
            loaded_from = s.reached[0] if own and task.pickup is not None else last
            for k, m in enumerate(s.moves[:last]):
                if own and k in s.reached:
                    dwell = handling[s.reached.index(k)]
                    soc = b.soc_after_drain(soc, b.handling_energy(dwell))
                    t += dwell
                soc = b.soc_after_drain(soc, b.standing_energy(max(0.0, m.t_depart - t)))
                drive = b.drive_energy(edges[m.src, m.dst]["length"], k >= loaded_from)
                soc = b.soc_after_drain(soc, drive)
                t = m.t_arrive
            if own:
                soc = b.soc_after_drain(soc, b.handling_energy(handling[-1]))
                return soc < charging.floor(agv, s.cells[last])
        return False

    def _handling(self, task: TaskSpec) -> tuple[float, ...]:
        """T of handling at each visit of ``task``, in order; empty when it has none.

        It loads at the pickup and unloads at the dropoff; the stops between
        take no handling.
        """
        load = () if task.pickup is None else (self.ws.handling(task, "pickup") or 0.0,)
        unload = self.ws.handling(task, "dropoff") or 0.0
        times = (*load, *(0.0 for _ in task.stops), unload)
        return times if any(times) else ()

    def _plan_in_batch(
        self, ws: Workshop, request: Request
    ) -> Generator[simpy.Event, Any, tuple[PlanOutcome, Commitment | None]]:
        """Join this instant's batch; its outcome for ``request.owner``, and the task's booking.

        The batch has queued everything it booked (asides included) for every
        AGV, so the booking returned is already in the AGV's queue.
        """
        self._batch.append(request)
        if self._batch_done is None:
            self._batch_done = ws.env.event()
            ws.env.process(self._run_batch(ws))
        outcomes, owns = yield self._batch_done
        return outcomes[request.owner], owns.get(request.owner)

    def _run_batch(self, ws: Workshop) -> Generator[simpy.Event, Any, None]:
        # Every AGV given a task in this instant joins before this timeout fires.
        yield ws.env.timeout(0)
        requests, done = self._batch, self._batch_done
        self._batch, self._batch_done = [], None
        rng = derive_rng(self._seed, "batch", self._batches)
        self._batches += 1
        planner = self._attach(ws)
        known = {owner: len(timeline) for owner, timeline in planner.timeline.items()}
        outcomes = plan_batch(planner, requests, ws.now, self.refine, rng)
        # Each AGV drives its bookings in the order they were made (an AGV the
        # fallback moved aside before its own task was planned drives the aside first).
        owns: dict[str, Commitment] = {}
        for owner, timeline in planner.timeline.items():
            booked = timeline[known[owner] :]
            self._deliver(ws, booked)
            owns.update((c.owner, c) for c in booked if c.reason == "task")
        done.succeed((outcomes, owns))

    def _resume(self, agv: ControlledAgv) -> Generator[simpy.Event, Any, None]:
        # After the AGV has parked and the dispatcher has had its chance, in this instant.
        yield self.ws.env.timeout(0)
        if self._booked[agv.id]:
            agv.hand_leg(self._drive_booked(agv), "booked")

    # -- driving ---------------------------------------------------------------------
    def _drive_booked(self, agv: ControlledAgv) -> Generator[simpy.Event, Any, None]:
        """Drive everything booked for ``agv``, in booking order."""
        queue = self._booked[agv.id]
        while queue:
            yield from self._drive(agv, queue.popleft())

    def _drive(self, agv: ControlledAgv, booking: Commitment) -> Generator[simpy.Event, Any, None]:
        """Drive ``booking``'s schedule, or its part up to where a breakdown cut it."""
        try:
            yield from self._drive_schedule(agv, booking)
        finally:
            self._progress.pop(agv.id, None)
            self._facing.pop(agv.id, None)

    def _drive_schedule(
        self, agv: ControlledAgv, booking: Commitment
    ) -> Generator[simpy.Event, Any, None]:
        ws = self.ws
        env = ws.env
        s = booking.schedule
        task = agv.task if booking.reason == "task" else None
        offset = self._first_visit.pop(id(booking), 0)
        done_at = s.reached[-1] if task is not None else -1
        # Where each leg after the first starts: the move index at which its stop is reached.
        legs: dict[int, list[int]] = {}
        for leg, at in enumerate(s.reached[:-1] if task is not None else ()):
            legs.setdefault(at, []).append(leg + 1)
        turning = ws.vehicle.turning
        if agv.cell != s.start:
            self._miss(agv, "misplaced", cell=agv.cell, planned=s.start)
        if booking.reason.startswith("aside"):
            ws.log(
                agv.id,
                "",
                "yielded",
                format_detail(reason=booking.reason, **{"from": s.start}, to=s.end),
            )
        cells = s.cells
        departs = [m.t_depart for m in s.moves] + [s.t_end]
        ws.schedules[agv.id] = list(zip(cells, departs, strict=True))
        agv.head_for(cells)
        progress = self._progress
        for k, m in enumerate(s.moves):
            progress[agv.id] = (booking, k)
            self._facing.pop(agv.id, None)
            yield from self._at_stop(agv, task, s, legs.get(k, ()), k == done_at, offset)
            if self._cut_here(agv, booking, k):
                yield from self._stand_until_cut(agv)
                return
            if k == done_at:
                rest = Schedule(m.src, env.now, s.moves[k:])
                self._booked[agv.id].appendleft(Commitment(agv.id, rest, "park"))
                return
            if turning:
                # Turn first, then wait: the planned departure is when it may move off.
                self._facing[agv.id] = heading_of(m.src, m.dst)
                yield from agv.turn_to(self._facing[agv.id])
            if m.t_depart > env.now:
                if m.t_depart - env.now > MIN_LOGGED_WAIT:
                    ws.log(
                        agv.id,
                        agv.task_id,
                        "planned_wait",
                        format_detail(cell=m.src, until=float(m.t_depart)),
                    )
                yield env.timeout(m.t_depart - env.now)
            elif m.t_depart < env.now - MIN_LOGGED_WAIT:
                self._miss(agv, "late", cell=m.src, by=float(env.now - m.t_depart))
            # A failure that fell due while it stood (the clock clock) stops it here.
            yield from agv.break_if_due()
            if self._cut_here(agv, booking, k):
                yield from self._stand_until_cut(agv)
                return
            if ws.gates:
                yield from self._enter_zones(agv, m.dst)
            req = agv.request(m.dst)
            if not req.triggered:
                holder = ws.holder(m.dst)
                self._miss(agv, "held", cell=m.dst, holder=holder.id if holder else "")
                agv.halt()
                yield from self._wait_granted(agv, req, m.dst)
            if m.diagonal and ws.block(m.src, m.dst).users:
                self._miss(agv, "block", cell=m.dst, block=diagonal_block(m.src, m.dst))
            progress[agv.id] = (booking, k + 1)
            yield from agv.traverse(m.dst, req, m.to_stop)
            agv.head_for(cells[k + 1 :])
        progress[agv.id] = (booking, len(s.moves))
        yield from self._at_stop(
            agv, task, s, legs.get(len(s.moves), ()), done_at == len(s.moves), offset
        )
        if self._cut_here(agv, booking, len(s.moves)):
            del self._cut[agv.id]

    # -- trips and holds (batteries) ------------------------------------------------------
    def drive_to(self, agv: ControlledAgv, goal: Cell) -> Generator[simpy.Event, Any, None]:
        """Book a trip of ``agv`` to ``goal`` to stay there (a charger, its queue), and drive it.

        A trip to the charger it charges at books the charging dwell at the end
        (:meth:`~workshop_sim.sim.charging.Charging.dwell`), as a task's
        schedule books its handling, also when the AGV already stands there.
        What was booked for the AGV before the trip is driven first; what is
        booked after it (an aside once the dwell is over) is driven after the
        charge, as by a parked AGV.  Retried like a task until a schedule is
        found; a breakdown that cuts it (or the dwell) is booked again from the cut.
        """
        ws = self.ws
        planner = self._attach(ws)
        queue = self._booked[agv.id]
        charging = ws.charging
        dwelling = charging is not None and charging.dwell(agv, goal) is not None
        attempt = 0
        trip: Commitment | None = None
        while True:
            if trip is not None and not any(c is trip for c in queue):
                # The trip is driven: done at the goal once its dwell (if any) is booked;
                # what is booked after it waits.  Else a cut ended it short.
                if agv.cell == goal and (not dwelling or self._dwell_booked(agv)):
                    return
                trip = None
            if queue:
                yield from self._drive(agv, queue.popleft())
                continue
            if agv.cell == goal and not dwelling:
                return
            weight = self._weight(ws, agv.id, ws.now)
            if dwelling:
                outcome = self._book_charge(agv, goal, weight)
            else:
                outcome = planner.plan(agv.id, [goal], ws.now, weight, stay=True)
                self._deliver(ws, outcome.asides)
            if outcome.schedule is not None:
                trip = Commitment(agv.id, outcome.schedule, "trip")
                self._deliver(ws, [trip])
                continue
            attempt += 1
            news = self._failed(ws, agv.id, agv.task_id, outcome.failure, attempt)
            yield ws.env.timeout(ws.replan_after) | news
            del self._news[agv.id]

    def _dwell_booked(self, agv: ControlledAgv) -> bool:
        """Whether the charging dwell booked with ``agv``'s trip still stands."""
        charging = self.ws.charging
        return charging is not None and charging.booked_dwell(agv) is not None

    def _book_charge(self, agv: ControlledAgv, charger: Cell, weight: Weight) -> PlanOutcome:
        """Book ``agv``'s trip to ``charger`` with the charging dwell at its end (not delivered).

        The dwell is first the one after the shortest route; when the trip booked
        drains more (it waits on the way, or detours), the dwell it needs is
        longer: the trip is taken back and booked again with that dwell, a few
        times at most (then the charge ends a little short of its target).
        """
        ws = self.ws
        planner = self._attach(ws)
        charging = ws.charging
        assert charging is not None
        lengths = ws.graph.edges
        dwell = charging.dwell(agv, charger)
        assert dwell is not None
        start, t_ready = planner.ready(agv.id)
        heading = planner.motion(agv.id).heading
        for last in range(CHARGE_BOOKING_ROUNDS - 1, -1, -1):
            outcome = planner.plan(agv.id, [charger], ws.now, weight, stay=True, handling=(dwell,))
            self._deliver(ws, outcome.asides)
            s = outcome.schedule
            if s is None:
                return outcome
            trip = [(m.t_depart, m.t_arrive, lengths[m.src, m.dst]["length"]) for m in s.moves]
            needed = charging.dwell(agv, charger, trip)
            assert needed is not None
            if not last or needed <= dwell + MIN_LOGGED_WAIT:
                break
            # Taken back: it stands where it was ready, as before it was booked.
            planner.cut(agv.id, start, max(ws.now, t_ready), heading)
            dwell = needed
        charging.booked(agv, dwell)
        return outcome

    def hold(self, agv: ControlledAgv) -> None:
        """Keep ``agv`` on its cell, open-ended, never moved aside (charging, or waiting to)."""
        self.on_breakdown(agv)

    def release(self, agv: ControlledAgv) -> None:
        """``agv`` is ready where it stands from now and may be moved aside again."""
        self.on_repaired(agv)

    def stand_by(
        self, agv: ControlledAgv, granted: simpy.Event
    ) -> Generator[simpy.Event, Any, None]:
        """``agv`` waits for a charger until ``granted``, parked where its trip left it.

        Unlike a broken or charging AGV it may be moved aside meanwhile (it
        drives each aside as soon as it is booked, and waits on where it ends),
        so that an AGV waiting on an aisle or at a dropoff blocks nobody.
        """
        env = self.ws.env
        self._waiting.add(agv.id)
        try:
            while not granted.triggered:
                self._news[agv.id] = news = env.event()
                if self._booked[agv.id]:
                    news.succeed()
                yield granted | news
                del self._news[agv.id]
                yield from self._drive_booked(agv)
        finally:
            self._waiting.discard(agv.id)

    def parked(self, agv: ControlledAgv) -> None:
        """``agv`` parks: it drives now what was booked for it while it was woken."""
        if self._booked.get(agv.id):
            agv.hand_leg(self._drive_booked(agv), "booked")

    # -- breakdowns --------------------------------------------------------------------
    def on_breakdown(self, agv: ControlledAgv) -> None:
        """``agv`` broke down: its bookings end where it stands, and so do those in its way.

        Its cell is held open-ended from now, its later bookings are withdrawn,
        and it is never moved aside until repaired.  Every AGV booked through
        that cell later has its bookings cut where it next stands still as
        booked (the start of its next move not yet begun, at its planned
        departure), held open-ended there too, and so on for the AGVs booked
        through those cells.  Each cut AGV drives up to its cut and books the
        rest of its task from there; one that was only parking parks there.
        """
        ws = self.ws
        planner = self._attach(ws)
        planner.fixed.add(agv.id)
        seen = {agv.id}
        work = [(agv, agv.cell, ws.now)]
        while work:
            other, cell, t = work.pop()
            progress = self._progress.get(other.id)
            if progress is not None:
                self._cut[other.id] = (*progress, t)
            for withdrawn in self._booked[other.id]:
                # Keyed by id(): a stale key could be a later booking's.
                self._first_visit.pop(id(withdrawn), None)
            self._booked[other.id].clear()
            if ws.charging is not None:
                # A charging dwell booked but not begun may no longer be: book it again.
                ws.charging.booked(other, None)
            heading = self._facing.get(other.id, other.heading)
            for owner in planner.cut(other.id, cell, t, heading):
                if owner in seen:
                    continue
                seen.add(owner)
                nxt = ws.by_id[owner]
                work.append((nxt, *self._cut_point(nxt)))

    def on_repaired(self, agv: ControlledAgv) -> None:
        """``agv`` may move again: ready where it stands from now, or once it has braked
        if it broke down at speed (it books its rest then)."""
        planner = self._attach(self.ws)
        planner.fixed.discard(agv.id)
        ready = max(self.ws.now, agv.standing_until)
        planner.cut(agv.id, agv.cell, ready, agv.heading)

    def _cut_point(self, agv: ControlledAgv) -> tuple[Cell, float]:
        """Where and when ``agv`` next stands still as booked, to cut its bookings there.

        The start of its next move not yet begun, at its planned departure (the
        end of the schedule it drives when it has begun them all); an AGV about
        to drive a booking stands at its start until its first departure.  Where
        it was booked to pass at speed it stops unforeseen (an emergency stop)
        and stands its braking time first (:meth:`~workshop_sim.sim.agv.Agv.halt`).
        """
        progress = self._progress.get(agv.id)
        if progress is None:
            queue = self._booked[agv.id]
            if not queue:
                return agv.cell, self.ws.now
            progress = (queue[0], 0)
        booking, k = progress
        s = booking.schedule
        if k < len(s.moves):
            m = s.moves[k]
            t = m.t_depart if m.from_stop else m.t_depart + self.ws.vehicle.stop_time(agv.speed)
            return s.cells[k], max(self.ws.now, t)
        return s.end, max(self.ws.now, s.t_ready)

    def _cut_here(self, agv: ControlledAgv, booking: Commitment, k: int) -> bool:
        """Whether ``agv``'s drive of ``booking`` ends before its move ``k`` (a cut is there)."""
        cut = self._cut.get(agv.id)
        return cut is not None and cut[0] is booking and cut[1] == k

    def _stand_until_cut(self, agv: ControlledAgv) -> Generator[simpy.Event, Any, None]:
        """Stand where the drive was cut until the cut's time, as the booking had it."""
        ws = self.ws
        _booking, _k, t = self._cut.pop(agv.id)
        # Arrived at speed, it stops now: the cut's time counts its braking.
        agv.halt()
        if t - ws.now > MIN_LOGGED_WAIT:
            ws.log(
                agv.id,
                agv.task_id,
                "planned_wait",
                format_detail(cell=agv.cell, until=float(t)),
            )
        if t > ws.now:
            yield ws.env.timeout(t - ws.now)

    def _at_stop(
        self,
        agv: ControlledAgv,
        task: TaskSpec | None,
        s: Schedule,
        legs: Sequence[int],
        done: bool,
        offset: int = 0,
    ) -> Generator[simpy.Event, Any, None]:
        """Where ``s`` reaches stops of ``task``: load at the pickup, start each leg ``legs``
        from there, and at the dropoff (``done``) unload and complete the task.

        ``s`` was planned through the visits of ``task`` from visit ``offset`` on.
        """
        for leg in legs:
            if offset + leg == 1 and task.pickup is not None:
                yield from agv.handle(task, "pickup")
                yield from agv.break_if_due()
            self._visited[agv.id] = offset + leg
            self._log_leg(agv, task, s, leg, offset)
        if done:
            yield from agv.handle(task, "dropoff")
            yield from agv.break_if_due()
            agv.complete(task)

    def _log_leg(
        self, agv: ControlledAgv, task: TaskSpec, s: Schedule, leg: int, offset: int = 0
    ) -> None:
        """The ``planned`` event of leg ``leg`` (0: to the first stop), as the reactive core's.

        The whole schedule was booked at once; the dropoff leg's event is logged
        when the pickup is reached, where that leg starts (so ``planned
        reason=dropoff`` marks the loaded leg for every policy).  ``s`` was
        planned through the visits of ``task`` from visit ``offset`` on.
        """
        first = s.reached[leg - 1] if leg else 0
        last = s.reached[leg]
        t0 = s.moves[first - 1].t_arrive if first else s.t_start
        t1 = s.moves[last - 1].t_arrive if last else s.t_start
        driving = sum(m.t_arrive - m.t_depart for m in s.moves[first:last])
        stops = task.visits
        visit = offset + leg
        reason = leg_reason(task, visit)
        self.ws.log(
            agv.id,
            task.id,
            "planned",
            format_detail(
                reason=reason,
                to=tuple(stops[visit]),
                cells=last - first + 1,
                length=float(t1 - t0),
                wait=float(t1 - t0 - driving),
            ),
        )

    def _enter_zones(self, agv: ControlledAgv, cell: Cell) -> Generator[simpy.Event, Any, None]:
        """Take the booked place in each capacity zone the move into ``cell`` enters."""
        for gate, req in agv.request_zones(cell):
            if not req.triggered:
                holders = gate.holders()
                holder = holders[0].id if holders else ""
                self._miss(agv, "zone", zone=gate.name, cell=cell, holder=holder)
                agv.halt()
                yield from self._wait_granted(agv, req, cell, gate.name, holder)

    def _wait_granted(
        self,
        agv: ControlledAgv,
        req: simpy.Event,
        cell: tuple[int, int],
        zone: str | None = None,
        holder: str = "",
    ) -> Generator[simpy.Event, Any, None]:
        # Only reached after a miss: wait like a conflict, so that the trace stays valid.
        ws = self.ws
        t0 = ws.now
        where: dict[str, Any] = {"cell": cell}
        if zone is None:
            held = ws.holder(cell)
            holder = held.id if held else ""
        else:
            where = {"zone": zone, "cell": cell}
        ws.log(agv.id, agv.task_id, "wait_start", format_detail(**where, holder=holder))
        yield req
        ws.log(
            agv.id,
            agv.task_id,
            "wait_end",
            format_detail(**where, waited=float(ws.now - t0), outcome="granted"),
        )

    def _miss(self, agv: ControlledAgv, kind: str, **fields: Any) -> None:
        self.misses += 1
        detail = format_detail(kind=kind, **fields)
        self.ws.log(agv.id, agv.task_id, "reservation_miss", detail)
        log.error("%.6f %s: table and simulator disagree: %s", self.ws.now, agv.id, detail)
