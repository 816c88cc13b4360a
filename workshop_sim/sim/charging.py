"""Batteries in the workshop: each AGV's state of charge, the chargers, and when AGVs charge.

Every rule of the arithmetic is :mod:`workshop_sim.vehicle.battery`'s; this
module applies it as the simulation goes (docs/energy.md):

* :class:`EnergyMeter`, one per AGV with a battery, keeps its state of charge
  (SoC).  It is settled lazily: standing drains between the moments it is read;
  a move drains its length at its arrival, a handling its power at its end;
  charging adds along the charger's curve.
* :class:`Charger`, one per charger station: a :class:`ChargerQueue` (one AGV
  charges on its cell at a time; the AGVs waiting are served in arrival order,
  but one whose charge would not last its wait goes first), its queue cells
  and its bookings.
* :class:`Charging`, on the workshop: the strategy.  After a job an AGV below
  ``charge_below`` charges until ``charge_until``; a parked AGV goes when its
  standing drain takes it below ``charge_below``; with ``opportunity`` an idle
  AGV charges at a free charger until a job or a waiting AGV needs it; the
  dispatcher never hands an AGV a job it could not finish and still reach a
  charger from with ``reserve`` left (:meth:`Charging.feasible`), and sends it to
  charge instead.

A charging trip is the pseudo-task ``charge:NAME``: its moves carry that task
id, and it is a leg to the charger cell followed by a dwell there.  An AGV
that finds the charger taken waits at the first free cell of its queue, else
where it stands when it decides to charge (the dropoff of its last job, or
where it parks), holding that cell.  An AGV that runs empty gives up its
place at a charger and stands for good, a breakdown never repaired to a
motion controller.  Under a motion controller the controller
drives the trips: it may book the charging dwell with the trip to the charger
(:meth:`Charging.dwell`, ``reservation``), else it holds the AGV on the charger
while it charges; it keeps a waiting AGV as it chooses
(:meth:`~workshop_sim.sim.policy.MotionController.stand_by`: ``reservation``
moves it aside like a parked AGV, ``pibt`` holds it).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import simpy

from workshop_sim.core.trace import CHARGE_TASK_PREFIX, format_detail, is_charge_task
from workshop_sim.scenario.model import TaskSpec
from workshop_sim.sim.agv_state import AgvState
from workshop_sim.sim.messages import Recharge
from workshop_sim.sim.policy import MotionController
from workshop_sim.vehicle.battery import Battery, ChargeCurve, ChargingStrategy

if TYPE_CHECKING:
    from workshop_sim.core.grid import Cell
    from workshop_sim.scenario.model import Scenario, Station
    from workshop_sim.sim.agv import Agv
    from workshop_sim.sim.workshop import Workshop

#: SoC differences below this are rounding, not charge (the trace keeps 6 decimals).
SOC_EPS = 1e-9


class EnergyMeter:
    """The state of charge of one AGV's battery, settled whenever it is read or changes.

    Parameters
    ----------
    battery : Battery
    on_empty : callable
        Called once, at the first settlement that finds the SoC at or below 0.

    Examples
    --------
    >>> m = EnergyMeter(Battery(1.0, initial_soc=0.5, standing_kw=9.0, per_metre_empty=0.25),
    ...                 lambda: None)
    >>> m.soc_at(100.0)  # 100 T standing at 9 kW drain 0.25 kWh
    0.25
    >>> m.spend(m.battery.drive_energy(1.0, loaded=False), 0.0, 1.0); m.soc
    0.25
    >>> m.start_charge(ChargeCurve(9.0), 1.0); m.soc_at(101.0)
    0.5
    """

    def __init__(self, battery: Battery, on_empty: Any) -> None:
        self.battery = battery
        self.soc = battery.initial_soc
        #: Time up to which :attr:`soc` is settled.
        self.t = 0.0
        #: The curve it charges along now, or None.
        self.curve: ChargeCurve | None = None
        #: Whether it drains nothing now (a broken AGV).
        self.off = False
        #: Whether it carries a load (moves drain ``per_metre_loaded``).
        self.loaded = False
        self.empty = False
        self._on_empty = on_empty

    def soc_at(self, now: float) -> float:
        """The SoC at ``now`` (not before :attr:`t`), without settling it."""
        dt = now - self.t
        if self.off or dt <= 0:
            return self.soc
        if self.curve is not None:
            return self.curve.soc_after(self.soc, dt, self.battery.capacity_kwh)
        return self.battery.soc_after_drain(self.soc, self.battery.standing_energy(dt))

    def settle(self, now: float) -> float:
        """Bring the SoC up to ``now``; returns it."""
        self.soc = self.soc_at(now)
        self.t = max(self.t, now)
        self._check()
        return self.soc

    def spend(self, kwh: float, start: float, now: float) -> None:
        """Drain ``kwh`` for an activity from ``start`` to ``now`` (standing before it)."""
        self.settle(start)
        self.soc = self.battery.soc_after_drain(self.soc, kwh)
        self.t = now
        self._check()

    def start_charge(self, curve: ChargeCurve, now: float) -> None:
        self.settle(now)
        self.curve = curve

    def stop_charge(self, now: float) -> float:
        """End charging at ``now``; returns the SoC."""
        soc = self.settle(now)
        self.curve = None
        return soc

    def switch_off(self, now: float) -> None:
        """Drain nothing from ``now`` on (a broken AGV) until :meth:`switch_on`."""
        self.settle(now)
        self.off = True

    def switch_on(self, now: float) -> None:
        self.t = max(self.t, now)
        self.off = False

    def _check(self) -> None:
        if self.soc <= 0 and not self.empty:
            self.empty = True
            self._on_empty()


@dataclass
class Booking:
    """An AGV that holds or waits for a charger: its expected charging time, and its start.

    ``target`` is the SoC it charges to; ``dwell`` the charging time a motion
    controller booked with the trip (:meth:`Charging.dwell`), None if none did;
    ``held`` whether the controller holds it on the charger while it charges.
    """

    agv: Agv
    duration: float
    request: simpy.Event | None = None
    start: float | None = None
    target: float = 1.0
    opportunity: bool = False
    dwell: float | None = None
    held: bool = False

    @property
    def granted(self) -> bool:
        """Whether the charger is this AGV's (it charges, or drives there to)."""
        return self.request is None or self.request.triggered

    def left(self, now: float) -> float:
        """T of charging expected from ``now`` on."""
        return self.duration if self.start is None else max(0.0, self.start + self.duration - now)


class ChargerQueue(simpy.Resource):
    """A charger's resource (capacity 1) that, when it falls free, grants the request that
    comes first in ``order(queue)`` (the requests waiting, in arrival order), not the first.

    Examples
    --------
    >>> env = simpy.Environment()
    >>> urgent = set()
    >>> q = ChargerQueue(env, lambda queue: sorted(queue, key=lambda r: r not in urgent))
    >>> first, early, late = q.request(), q.request(), q.request()
    >>> urgent.add(late)
    >>> _ = q.release(first); env.run()
    >>> late.triggered, early.triggered
    (True, False)
    """

    def __init__(
        self,
        env: simpy.Environment,
        order: Callable[[list[simpy.Event]], list[simpy.Event]],
    ) -> None:
        super().__init__(env, capacity=1)
        self.order = order

    def _trigger_put(self, get_event: Any) -> None:
        if len(self.put_queue) > 1 and len(self.users) < self.capacity:
            # The turns change as the waiting AGVs drain: ranked when the charger is free.
            self.put_queue[:] = self.order(list(self.put_queue))
        super()._trigger_put(get_event)


@dataclass
class Charger:
    """One charger station as a SimPy resource, with its queue cells and bookings."""

    station: Station
    resource: ChargerQueue
    #: Queue cell -> the AGV waiting there.
    places: dict[Cell, Agv] = field(default_factory=dict)
    bookings: list[Booking] = field(default_factory=list)
    #: The opportunity charge going on now: the event that ends it early.
    stop_opportunity: simpy.Event | None = None

    @property
    def name(self) -> str:
        return self.station.name

    @property
    def cell(self) -> Cell:
        return self.station.cell

    @property
    def curve(self) -> ChargeCurve:
        assert self.station.charging is not None
        return self.station.charging

    @property
    def free(self) -> bool:
        """Whether nobody charges here, comes to charge or waits."""
        return self.resource.count == 0 and not self.resource.queue

    def free_at(self, now: float, before: Callable[[Booking], bool] | None = None) -> float:
        """When the charger is expected to be free for a newcomer: after the charge of the
        AGV granted it and of each AGV waiting that ``before`` says goes first (every one
        when None), in turn."""
        t = now
        for b in self.bookings:
            if b.granted or before is None or before(b):
                t += b.left(now)
        return t

    def place_for(self) -> Cell | None:
        """The first queue cell nobody waits on, or None."""
        for cell in self.station.queue:
            if cell not in self.places:
                return cell
        return None


class Charging:
    """The chargers of a workshop and its charging strategy (``workshop.charging``).

    Examples
    --------
    >>> from workshop_sim.run.simulation import build_simulation
    >>> from workshop_sim.scenario.load import load_scenario_text
    >>> s = load_scenario_text('''
    ... name: d
    ... map: {grid: "...."}
    ... battery: {capacity: 1, initial: 0.3, per_metre_empty: 0.1}
    ... stations: [{name: C, cell: [0, 3], kind: charger, charging: {power: 3.6}}]
    ... agvs: [{id: A, start: [0, 0]}]
    ... tasks: [{id: J, dropoff: [0, 2]}]
    ... ''')
    >>> sim = build_simulation(s)
    >>> charging, agv = sim.workshop.charging, sim.workshop.agvs[0]
    >>> round(charging.need(agv, s.tasks[0]), 6)  # 2 m to the dropoff, 1 m on, the reserve
    0.35
    >>> charging.feasible(agv, s.tasks[0]), charging.choose(agv).name
    (False, 'C')
    """

    def __init__(self, ws: Workshop, scenario: Scenario) -> None:
        from workshop_sim.planning.grid_search import grid_search_for

        self.ws = ws
        self.strategy: ChargingStrategy = scenario.charging
        self.chargers = [
            Charger(s, ChargerQueue(ws.env, functools.partial(self._order, k)))
            for k, s in enumerate(scenario.chargers)
        ]
        self._search = grid_search_for(ws.graph)
        # Distances from every cell to each charger: a table per charger, kept for the run.
        self._to_charger = np.array([self._search.distances(c.cell) for c in self.chargers])
        self._nearest_charger = self._to_charger.min(axis=0)
        self._legs: dict[str, tuple[float, float, float]] = {}

    @classmethod
    def of(cls, ws: Workshop, scenario: Scenario) -> Charging | None:
        """The charging of ``scenario`` in ``ws``, or None when no AGV has a battery."""
        return cls(ws, scenario) if scenario.batteries else None

    def meter(self, agv: Agv, battery: Battery) -> EnergyMeter:
        """A new meter for ``agv``: it logs ``battery_empty`` when the SoC reaches 0."""

        def empty() -> None:
            self.ws.log(agv.id, agv.task_id, "battery_empty", format_detail(at=agv.cell))
            self._strand(agv)

        return EnergyMeter(battery, empty)

    def _strand(self, agv: Agv) -> None:
        """``agv`` ran empty: it stands where it is for good.

        It gives up its place at any charger (granted or waiting: a stranded
        AGV would keep the charger from everyone after it), and a motion
        controller hears of it as of a breakdown never repaired, so that it
        plans everyone round its cell.
        """
        for charger in self.chargers:
            for b in charger.bookings:
                if b.agv is agv and b.request is not None:
                    if b.request.triggered:
                        charger.resource.release(b.request)
                    else:
                        b.request.cancel()
            charger.bookings = [b for b in charger.bookings if b.agv is not agv]
            for cell in [c for c, waiter in charger.places.items() if waiter is agv]:
                del charger.places[cell]
        if self._controller is not None:
            self._controller.on_breakdown(agv)

    # -- distances and energy ---------------------------------------------------------
    @property
    def _controller(self) -> MotionController | None:
        """The motion controller that drives the AGVs, if one does (reservation, pibt)."""
        policy = self.ws.policy
        return policy if isinstance(policy, MotionController) else None

    def distance(self, src: Cell, dst: Cell) -> float:
        """Route length (m) from ``src`` to ``dst`` on the free map."""
        return float(self._search.distances(dst)[self._search.index[src]])

    def to_charger(self, cell: Cell) -> float:
        """Route length (m) from ``cell`` to the nearest charger."""
        return float(self._nearest_charger[self._search.index[cell]])

    def _task_legs(self, task: TaskSpec) -> tuple[float, float, float]:
        """(metres from the first stop to the dropoff, from the dropoff to the nearest
        charger, T of handling) of ``task``, computed once per task."""
        legs = self._legs.get(task.id)
        if legs is None:
            visits = task.visits
            along = sum(self.distance(a, b) for a, b in itertools.pairwise(visits))
            handling = sum(self.ws.handling(task, stop) or 0.0 for stop in ("pickup", "dropoff"))
            legs = self._legs[task.id] = (along, self.to_charger(task.dropoff), handling)
        return legs

    def needs(self, agv: Agv, tasks: Sequence[TaskSpec], first: np.ndarray) -> np.ndarray:
        """The SoC ``agv`` needs to do each of ``tasks`` and reach a charger after it, with
        the reserve; ``first`` holds the route lengths from the AGV to each task's first stop.

        Routes count on their shortest lengths on the free map, handling at its
        power; waiting on the way, and detours, are what the reserve is for.
        """
        meter = agv.energy
        assert meter is not None
        b = meter.battery
        legs = np.array([self._task_legs(t) for t in tasks], dtype=float).reshape(-1, 3)
        along, after, handling = legs.T
        # A job without pickup carries no load (docs/energy.md).
        rate = np.where(
            [t.pickup is not None for t in tasks], b.per_metre_loaded, b.per_metre_empty
        )
        empty = first + after
        reach = np.isfinite(empty) & np.isfinite(along)
        # No route: an infinite need (inf x 0 kWh/m would be nan).
        kwh = np.where(reach, 0.0, np.inf)
        kwh[reach] += b.drive_energy(empty[reach], loaded=False) + (rate * along)[reach]
        return b.fraction(kwh + b.handling_energy(handling)) + self.strategy.reserve

    def need(self, agv: Agv, task: TaskSpec) -> float:
        """The SoC ``agv`` needs to do ``task`` from where it is (:meth:`needs`)."""
        first = np.array([self.distance(agv.cell, task.visits[0])])
        return float(self.needs(agv, [task], first)[0])

    def spare(self, agv: Agv, k: int) -> float:
        """The SoC ``agv`` has to spare now once it has driven to charger ``k`` from its cell."""
        meter = agv.energy
        assert meter is not None
        b = meter.battery
        trip = b.empty_trip(self._to_charger[k, self._search.index[agv.cell]])
        return meter.soc_at(self.ws.now) - trip

    def _turns(self, k: int, newcomer: Agv | None = None) -> list[tuple[Booking | None, tuple]]:
        """Each AGV waiting at charger ``k`` (and ``newcomer``, asking now, last) with its
        turn, least first: one whose charge would not outlast its wait in arrival order
        with the reserve left (:meth:`spare` less the standing drain of that wait) goes
        first, least spare first; the rest keep arrival order."""
        charger = self.chargers[k]
        now = self.ws.now
        t = charger.free_at(now, lambda b: False)
        waiting: list[tuple[Booking | None, Agv]] = [
            (b, b.agv) for b in charger.bookings if not b.granted
        ]
        if newcomer is not None:
            waiting.append((None, newcomer))
        turns = []
        for i, (booking, agv) in enumerate(waiting):
            meter = agv.energy
            assert meter is not None
            spare = self.spare(agv, k)
            left = meter.battery.soc_after_drain(spare, meter.battery.standing_energy(t - now))
            turns.append((booking, (0, spare, i) if left < self.strategy.reserve else (1, 0.0, i)))
            if booking is not None:
                t += booking.left(now)
        return turns

    def _order(self, k: int, queue: list[simpy.Event]) -> list[simpy.Event]:
        """The requests waiting at charger ``k`` by their turns (:meth:`_turns`; a request
        of nobody's booking yet, the one being made, last)."""
        turns = {id(b.request): turn for b, turn in self._turns(k) if b is not None}
        return sorted(queue, key=lambda r: turns.get(id(r), (2, 0.0, 0)))

    def _fits(self, agv: Agv, need: np.ndarray) -> np.ndarray:
        """Whether ``agv``'s charge now meets each ``need``; a need above a full battery is met
        by a full one (no charge could do more), an infinite one (no route) by any."""
        assert agv.energy is not None
        soc = agv.energy.soc_at(self.ws.now)
        return ~np.isfinite(need) | (soc >= np.minimum(need, 1.0) - SOC_EPS)

    def feasible(self, agv: Agv, task: TaskSpec) -> bool:
        """Whether ``agv`` (with a battery or not) may take ``task`` now."""
        if agv.energy is None:
            return True
        return bool(self._fits(agv, np.array([self.need(agv, task)]))[0])

    def hands_back(self, agv: Agv) -> bool:
        """Whether ``agv``, on a job in the reactive core, hands it back to charge now
        (:meth:`low_on_the_way`); the job goes back to the queue (:meth:`hand_back`)."""
        if isinstance(self.ws.policy, MotionController):
            return False  # a controller's bookings are its own; it hands back itself
        if not self.low_on_the_way(agv):
            return False
        self.hand_back(agv)
        return True

    def low_on_the_way(self, agv: Agv) -> bool:
        """Whether ``agv``, driving on a job, should hand it back to charge now.

        It should when waiting and detours have eaten half the reserve: its
        charge would only just take it to the nearest charger from here
        (:meth:`floor`); never at the job's dropoff itself.
        """
        task, meter = agv.task, agv.energy
        if task is None or meter is None or is_charge_task(task.id):
            return False
        if agv.state is not AgvState.DRIVING:
            return False  # backing off: it hands back when it drives on
        if agv.cell == tuple(task.dropoff):
            return False  # it delivers here
        return meter.soc_at(self.ws.now) < self.floor(agv, agv.cell)

    def floor(self, agv: Agv, cell: Cell) -> float:
        """The least SoC ``agv`` may have on ``cell`` on a job: enough to drive to the nearest
        charger from there empty with half the reserve left (:meth:`low_on_the_way`)."""
        meter = agv.energy
        assert meter is not None
        b = meter.battery
        trip = b.empty_trip(self.to_charger(cell))
        return trip + self.strategy.reserve / 2

    def hand_back(self, agv: Agv) -> None:
        """``agv`` hands its job back to the queue (``requeued``) to charge first."""
        task, meter = agv.task, agv.energy
        assert task is not None and meter is not None
        self.ws.log(agv.id, task.id, "requeued", format_detail(task=task.id))
        agv.task = None
        agv.carrying = False
        meter.loaded = False
        agv.dispatcher.requeue(task)

    def charge_first(self, agv: Agv, task: TaskSpec) -> None:
        """Send the idle ``agv``, which cannot do ``task``, to charge enough for it."""
        target = max(self.strategy.charge_until, min(self.need(agv, task), 1.0))
        agv.wake.succeed(Recharge(target))

    def feasible_mask(
        self, idle: Sequence[Agv], tasks: Sequence[TaskSpec], first: np.ndarray
    ) -> np.ndarray:
        """``[k, j]``: whether idle AGV ``k`` may take task ``j`` (:meth:`feasible`), given
        ``first[k, j]``, the route length from AGV ``k`` to task ``j``'s first stop."""
        out = np.ones(first.shape, dtype=bool)
        for k, agv in enumerate(idle):
            if agv.energy is not None:
                out[k] = self._fits(agv, self.needs(agv, tasks, first[k]))
        return out

    # -- the strategy ----------------------------------------------------------------
    def dwell(
        self, agv: Agv, goal: Cell, trip: Sequence[tuple[float, float, float]] | None = None
    ) -> float | None:
        """The charging time a controller books at the end of ``agv``'s trip to ``goal``.

        None unless ``goal`` is the charger of ``agv``'s charge under way and the
        charge ends at its target (an opportunity charge ends when a job comes).
        The time is from the charge on arrival after ``trip``, the moves booked
        to ``goal`` as ``(departure, arrival, metres)``, drained as the meter will
        drain them (standing before each departure); without ``trip``, after the
        shortest route without a stop.  Once the controller has booked a dwell it
        says so (:meth:`booked`): the AGV then charges until its target or the
        end of that dwell, whichever comes first.

        Examples
        --------
        >>> from workshop_sim.run.simulation import build_simulation
        >>> from workshop_sim.scenario.load import load_scenario_text
        >>> s = load_scenario_text('''
        ... name: d
        ... map: {grid: "...."}
        ... battery: {capacity: 1, initial: 0.5, per_metre_empty: 0.1, standing_power: 3.6}
        ... stations: [{name: C, cell: [0, 3], kind: charger, charging: {power: 3.6}}]
        ... agvs: [{id: A, start: [0, 0]}]
        ... ''')
        >>> sim = build_simulation(s)
        >>> charging, agv = sim.workshop.charging, sim.workshop.agvs[0]
        >>> booking = Booking(agv, 0.0, target=0.9)
        >>> charging.chargers[0].bookings.append(booking)
        >>> round(charging.dwell(agv, (0, 3)), 6)  # 3 m at 0.1: from 0.2 to 0.9 at 0.001/T
        700.0
        >>> round(charging.dwell(agv, (0, 3), [(0, 1, 1), (2, 3, 1), (3, 4, 1)]), 6)  # 1 T standing
        701.0
        >>> charging.booked(agv, 701.0); booking.dwell
        701.0
        """
        for charger in self.chargers:
            for booking in charger.bookings:
                if booking.agv is not agv:
                    continue
                if booking.opportunity or goal != charger.cell:
                    return None
                meter = agv.energy
                assert meter is not None
                b = meter.battery
                t = self.ws.now
                soc = meter.soc_at(t)
                if trip is None:
                    trip = [(t, t, self.distance(agv.cell, goal))]
                for depart, arrive, metres in trip:
                    soc = b.soc_after_drain(soc, b.standing_energy(max(0.0, depart - t)))
                    soc = b.soc_after_drain(soc, b.drive_energy(metres, loaded=False))
                    t = arrive
                return charger.curve.charge_time(soc, booking.target, b.capacity_kwh)
        return None

    def booked(self, agv: Agv, dwell: float | None) -> None:
        """A controller booked ``agv`` ``dwell`` T of charging at the end of its trip
        (None: the dwell booked before was taken back)."""
        for booking in self._bookings_of(agv):
            booking.dwell = dwell

    def booked_dwell(self, agv: Agv) -> float | None:
        """The charging dwell booked for ``agv``'s charge under way (:meth:`booked`), or None."""
        return next((b.dwell for b in self._bookings_of(agv) if b.dwell is not None), None)

    def _bookings_of(self, agv: Agv) -> list[Booking]:
        return [b for c in self.chargers for b in c.bookings if b.agv is agv]

    def choose(self, agv: Agv, only_free: bool = False) -> Charger | None:
        """The charger ``agv`` goes to, by the strategy's ``choice`` (None: none free, when
        ``only_free``)."""
        i = self._search.index[agv.cell]
        dist = self._to_charger[:, i]
        order = sorted(range(len(self.chargers)), key=lambda k: (dist[k], k))
        order = [k for k in order if math.isfinite(dist[k])]
        # Only chargers the AGV still has the charge to reach (the nearest if none).
        meter = agv.energy
        if meter is not None and order:
            soc = meter.soc_at(self.ws.now)
            within = [k for k in order if meter.battery.empty_trip(dist[k]) < soc]
            order = within or order[:1]
        free = [k for k in order if self.chargers[k].free]
        if only_free:
            return self.chargers[free[0]] if free else None
        if not order:
            return None
        if self.strategy.choice == "shortest-wait":
            now = self.ws.now

            def cost(k: int) -> tuple[float, int]:
                travel = dist[k] / agv.speed
                return (max(travel, self.expected_start(agv, k) - now), k)

            return self.chargers[min(order, key=cost)]
        return self.chargers[(free or order)[0]]

    def expected_start(self, agv: Agv, k: int) -> float:
        """When ``agv`` may expect to start charging at charger ``k`` if it asked now: after
        the charge under way and those of the AGVs waiting there whose turn comes first
        (:meth:`_turns`), its own trip aside."""
        *others, (_, mine) = self._turns(k, agv)
        first = {id(b) for b, turn in others if turn < mine}
        return self.chargers[k].free_at(self.ws.now, lambda b: id(b) in first)

    def after_job(self, agv: Agv) -> Generator[simpy.Event, Any, None]:
        """After a job: charge until ``charge_until`` if the SoC is below ``charge_below``."""
        meter = agv.energy
        assert meter is not None
        if meter.soc_at(self.ws.now) < self.strategy.charge_below:
            yield from self.recharge(agv, self.strategy.charge_until)

    def park(self, agv: Agv) -> Generator[simpy.Event, Any, Any]:
        """Stand parked until woken; returns the message.

        Meanwhile the AGV charges on if it parks at the end of an opportunity
        charge, and wakes itself to charge (:class:`Recharge`) when standing
        takes it below ``charge_below``, or, with ``opportunity``, when it is
        below ``charge_until`` and a charger is free.
        """
        env = self.ws.env
        meter = agv.energy
        assert meter is not None
        s = self.strategy
        if self._controller is not None:
            # Legs booked for it while it was woken for something else (a charge that
            # found no charger free) are driven now, as planned.
            self._controller.parked(agv)
        while True:
            charge = self._charge_under_way(agv)
            if charge is not None:
                charger, stop = charge
                if not agv.wake.triggered:  # a job may have come as it parked
                    left = charger.curve.charge_time(
                        meter.soc_at(env.now), s.charge_until, meter.battery.capacity_kwh
                    )
                    yield agv.wake | stop | env.timeout(left)
                self._end_charge(agv, charger)
                if not agv.wake.triggered:
                    agv.dispatcher.assign()  # a job it could not do before may fit now
                continue
            if agv.wake.triggered:
                break
            if self.choose(agv) is None:
                yield agv.wake  # no charger from here: nothing to go to
                continue
            soc = meter.soc_at(env.now)
            low = meter.battery.standing_time_to(soc, s.charge_below)
            if soc < s.charge_below or self._opportunity(agv, soc):
                # Jobs released at this instant go first.
                yield agv.wake | env.timeout(0)
                if not agv.wake.triggered:
                    soc = meter.soc_at(env.now)
                    if soc < s.charge_below:
                        agv.wake.succeed(Recharge(s.charge_until))
                    elif self._opportunity(agv, soc):
                        agv.wake.succeed(Recharge(s.charge_until, opportunity=True))
            elif math.isfinite(low):
                yield agv.wake | env.timeout(low)
                if not agv.wake.triggered:
                    agv.wake.succeed(Recharge(s.charge_until))
            else:
                yield agv.wake
        return (yield agv.wake)

    def _opportunity(self, agv: Agv, soc: float) -> bool:
        """Whether ``agv``, idle with ``soc``, charges meanwhile: a charger is free for it."""
        s = self.strategy
        return (
            s.opportunity and soc < s.charge_until - SOC_EPS and self.choose(agv, True) is not None
        )

    def _charge_under_way(self, agv: Agv) -> tuple[Charger, simpy.Event] | None:
        for c in self.chargers:
            if c.stop_opportunity is not None and c.bookings and c.bookings[0].agv is agv:
                return c, c.stop_opportunity
        return None

    def recharge(
        self, agv: Agv, target: float, opportunity: bool = False
    ) -> Generator[simpy.Event, Any, None]:
        """Drive to a charger (waiting for it if taken) and charge to ``target``.

        An opportunity charge goes only to a charger free now, and starts a
        charge that the AGV, parked on the charger, ends when it is woken or
        when another AGV comes to charge (:meth:`park`).
        """
        ws, env, meter = self.ws, self.ws.env, agv.energy
        assert meter is not None
        charger = self.choose(agv, only_free=opportunity)
        if charger is None:
            return
        soc = meter.settle(env.now)
        if meter.empty:
            yield env.event()  # stranded: it stands here for the rest of the run
        duration = charger.curve.charge_time(soc, target, meter.battery.capacity_kwh)
        if duration <= 0:
            return
        task = TaskSpec(CHARGE_TASK_PREFIX + charger.name, dropoff=charger.cell)
        agv.task = task
        booking = Booking(agv, duration, target=target, opportunity=opportunity)
        charger.bookings.append(booking)
        if charger.stop_opportunity is not None and not opportunity:
            charger.stop_opportunity.succeed()
        request = booking.request = charger.resource.request()
        ws.log(agv.id, task.id, "to_charger", format_detail(charger=charger.name, soc=soc))
        try:
            if not request.triggered:
                yield from self._wait_for(agv, charger, request)
            yield from agv.drive(charger.cell, "charger")
            start = env.now
            soc = meter.settle(start)
            booking.start = start
            booking.duration = charger.curve.charge_time(soc, target, meter.battery.capacity_kwh)
            if booking.dwell is not None:
                # Booked with the trip: it may stand there no longer.
                booking.duration = min(booking.duration, booking.dwell)
            ws.log(
                agv.id,
                task.id,
                "charge_start",
                format_detail(at=agv.cell, charger=charger.name, soc=soc),
            )
            meter.start_charge(charger.curve, start)
            if self._controller is not None and booking.dwell is None:
                self._controller.hold(agv)  # nobody moves it off the charger meanwhile
                booking.held = True
            if opportunity:
                if charger.resource.queue:
                    self._end_charge(agv, charger)
                else:
                    charger.stop_opportunity = env.event()
                return
            yield env.timeout(booking.duration)
            self._end_charge(agv, charger)
        finally:
            agv.task = None

    def _wait_for(
        self, agv: Agv, charger: Charger, request: simpy.Event
    ) -> Generator[simpy.Event, Any, None]:
        """Wait for ``charger`` at its first free queue cell, else where the AGV stands."""
        ws = self.ws
        place = charger.place_for()
        if place is not None:
            charger.places[place] = agv
        else:
            place = agv.cell
        try:
            if self._controller is None or charger.places.get(place) is agv:
                # Under a controller an AGV that waits where it stands drives nothing
                # more there: what it had booked would take it off and back again.
                yield from agv.drive(place, "charger-queue")
            if request.triggered:
                return
            t0 = ws.now
            ws.log(
                agv.id,
                agv.task_id,
                "charger_wait_start",
                format_detail(charger=charger.name, at=agv.cell),
            )
            controller = self._controller
            if controller is not None:
                # A motion controller keeps it meanwhile (and may move it aside).
                yield from controller.stand_by(agv, request)
            while not request.triggered:
                # It makes way for an AGV that needs its cell, as a parked AGV does.
                asked = agv.charger_wait = ws.env.event()
                yield request | asked
                agv.charger_wait = None
                if asked.triggered and not request.triggered:
                    yield from agv.move_aside(asked.value.waiter, asked.value.avoid)
            ws.log(
                agv.id,
                agv.task_id,
                "charger_wait_end",
                format_detail(charger=charger.name, waited=float(ws.now - t0)),
            )
        finally:
            if charger.places.get(place) is agv:
                del charger.places[place]

    def _end_charge(self, agv: Agv, charger: Charger) -> None:
        """Log ``charge_end``, free the charger and drop ``agv``'s booking."""
        meter = agv.energy
        assert meter is not None
        soc = meter.stop_charge(self.ws.now)
        self.ws.log(
            agv.id,
            CHARGE_TASK_PREFIX + charger.name,
            "charge_end",
            format_detail(at=agv.cell, soc=soc),
        )
        charger.stop_opportunity = None
        mine = [b for b in charger.bookings if b.agv is agv]
        if self._controller is not None and any(b.held for b in mine):
            self._controller.release(agv)
        charger.bookings = [b for b in charger.bookings if b.agv is not agv]
        for b in mine:
            charger.resource.release(b.request)
