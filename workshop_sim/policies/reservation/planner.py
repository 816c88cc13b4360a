"""Lifelong planning in one reservation table: tasks keep coming, parked AGVs make way.

:class:`ReservationPlanner` knows every AGV and where its committed schedules
end (its *ready* cell and time: it parks there, holding the cell open-ended).
:meth:`ReservationPlanner.plan` gives one AGV a schedule through its waypoints:

1. a first SIPP search ignores other AGVs' open-ended holds; every AGV parked
   (now or by the time it gets there) on a cell that route needs is
   *moved aside*: it gets a short schedule, planned in the same table, to the
   nearest cell off the route where it may stay;
2. the first route is booked if it is now valid (it touches no parked AGV,
   or the asides cleared it, the usual case); otherwise a second search, in
   which every hold counts, gives the schedule, which is booked;
3. if that search fails because a parked AGV's way out passes the
   planning AGV's own cell (say, a dead end behind it), the planning AGV first
   books a move of its own to a cell off that way out, and steps 1-2 are
   repeated from there: the parked AGV is moved aside past it, and it drives in.

Every schedule is timed by the fleet's vehicle model (turns, acceleration)
from the heading its AGV faces where it is ready, and a task's schedule stands
at each waypoint for its handling time (:class:`~workshop_sim.policies.reservation.sipp.Motion`):
the AGV is ready again only when the handling at its last cell is done.

Nothing here depends on SimPy.  Schedules are committed in the order the
calls are made: a later call plans around everything booked before it, so a
caller that plans the most urgent work first gives it precedence.

Examples
--------
A drives along the lower row to B's cell, so B first moves aside to the
upper row; B's own task, planned next, starts where the aside ends and waits
for A to clear the lower row:

>>> from workshop_sim.core.grid import GridMap
>>> planner = ReservationPlanner(GridMap.from_text(".#..\\n....").to_graph())
>>> planner.add("A", (1, 0), 0.0)
>>> planner.add("B", (1, 3), 0.0)
>>> a = planner.plan("A", [(1, 3)], now=0.0)
>>> [m.dst for m in a.schedule.moves], [(c.owner, c.schedule.end) for c in a.asides]
([(1, 1), (1, 2), (1, 3)], [('B', (0, 3))])
>>> b = planner.plan("B", [(1, 0)], now=0.0)
>>> b.schedule.t_start, [(m.dst, round(m.t_depart, 6)) for m in b.schedule.moves]
(1.0, [((0, 2), 1.0), ((1, 2), 3.0), ((1, 1), 4.0), ((1, 0), 5.0)])
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import networkx as nx

from workshop_sim.core.grid import Cell
from workshop_sim.core.trace import agv_holding_intervals
from workshop_sim.core.traffic import Zone
from workshop_sim.planning.base import Weight
from workshop_sim.policies.reservation.reservation_table import (
    DoubleBookingError,
    Hold,
    ReservationTable,
    free_until,
    schedule_holds,
)
from workshop_sim.policies.reservation.schedule import Schedule
from workshop_sim.policies.reservation.sipp import (
    MAX_EXPANSIONS,
    Motion,
    Overlay,
    Roads,
    plan_aside,
    plan_schedule,
)
from workshop_sim.policies.reservation.zones import ZoneMap, zone_stays
from workshop_sim.vehicle.heading import DEFAULT_HEADING
from workshop_sim.vehicle.model import IDEAL, VehicleModel


@dataclass(frozen=True)
class Commitment:
    """A schedule ``owner`` must drive; ``reason`` says why (``task`` or ``aside-for-X``)."""

    owner: str
    schedule: Schedule
    reason: str


@dataclass
class PlanOutcome:
    """What :meth:`ReservationPlanner.plan` booked.

    ``schedule`` is None when no schedule was found (``failure`` says why);
    ``asides`` are the schedules booked for AGVs moved out of the way, in the
    order they were booked, also when the final search failed.
    """

    schedule: Schedule | None
    asides: list[Commitment] = field(default_factory=list)
    failure: str = ""


#: How many levels of parked AGVs may be moved aside for one search (blockers of blockers).
ASIDE_DEPTH = 3

#: Rounds a step-off and the way out it clears may take to settle (each round: two short
#: searches); a search that fails for a reason no step-off can help then stays cheap.
STEP_OFF_ROUNDS = 16


def route_overlay(owner: str, route: Schedule, since: float) -> Overlay:
    """``route``'s holds (its start held from ``since``) as an :class:`Overlay`.

    Examples
    --------
    >>> from workshop_sim.policies.reservation.schedule import PlannedMove
    >>> o = route_overlay("A", Schedule((0, 0), 0.0, (PlannedMove((0, 0), (1, 1), 1.0, 2.5),)), 0.0)
    >>> o.cells[(0, 0)], o.cells[(1, 1)]
    ([Hold(start=0.0, end=2.5, owner='A')], [Hold(start=1.0, end=inf, owner='A')])
    >>> o.blocks[(0, 0)]
    [Hold(start=1.0, end=2.5, owner='A')]
    """
    cell_holds, block_holds = schedule_holds(owner, route, since)
    cells: dict[Cell, list[Hold]] = {}
    blocks: dict[Cell, list[Hold]] = {}
    for book, holds in ((cells, cell_holds), (blocks, block_holds)):
        for key, h in holds:
            book.setdefault(key, []).append(h)
    for book in (cells, blocks):
        for held in book.values():
            held.sort()
    return Overlay(cells, blocks)


class ReservationPlanner:
    """Plans AGVs one after another in one :class:`ReservationTable`.

    Parameters
    ----------
    graph : networkx.Graph
        The road graph (``length`` on every edge).
    stay : bool
        Whether an AGV stays at its last waypoint for good (one-shot MAPF,
        the default) or parks at the nearest cell where it may stay, the last
        waypoint preferred (lifelong: tasks keep coming).
    max_expansions : int
        Limit of each SIPP search.
    suboptimality : float
        Heuristic weight of each task search
        (see :func:`~workshop_sim.policies.reservation.sipp.plan_schedule`).
    vehicle : VehicleModel
        How every AGV turns and changes speed (default: the ideal point).
    zones : iterable of Zone
        The layout's zones: those with a capacity are booked over time (see
        :mod:`~workshop_sim.policies.reservation.zones`); speed limits come
        from the graph's edges.
    detour : float
        T by which a task's route that goes round the parked AGVs may be ready
        later than the first route before it is booked instead of moving them
        aside (0: they are always moved aside).
    """

    def __init__(
        self,
        graph: nx.Graph,
        stay: bool = True,
        max_expansions: int = MAX_EXPANSIONS,
        suboptimality: float = 1.0,
        vehicle: VehicleModel = IDEAL,
        zones: Iterable[Zone] = (),
        detour: float = 0.0,
    ) -> None:
        self.stay = stay
        self.detour = detour
        self.vehicle = vehicle
        self.suboptimality = suboptimality
        self.roads = Roads(graph)
        self.table = ReservationTable(ZoneMap(zones, graph.nodes))
        self.max_expansions = max_expansions
        self.speed: dict[str, float] = {}
        self._ready: dict[str, tuple[Cell, float]] = {}
        self._heading: dict[str, int] = {}
        self.timeline: dict[str, list[Commitment]] = {}
        #: Owners that cannot move (broken down): never moved aside, never stepped around.
        self.fixed: set[str] = set()
        # The route being made way for, while its blockers are moved aside.
        self._overlay: Overlay | None = None

    def add(
        self,
        owner: str,
        cell: Cell,
        t: float = 0.0,
        speed: float = 1.0,
        heading: int = DEFAULT_HEADING,
    ) -> None:
        """Register ``owner`` parked on ``cell`` from ``t``, facing ``heading``."""
        self.table.park(owner, tuple(cell), t)
        self.speed[owner] = speed
        self._ready[owner] = (tuple(cell), t)
        self._heading[owner] = heading
        self.timeline[owner] = []

    def ready(self, owner: str) -> tuple[Cell, float]:
        """Where and when ``owner``'s committed schedules end (handling there included)."""
        return self._ready[owner]

    def cut(self, owner: str, cell: Cell, t: float, heading: int) -> list[str]:
        """Cut ``owner``'s bookings at ``t`` where it stands on ``cell``, facing ``heading``.

        It is ready there from ``t`` and holds the cell open-ended
        (:meth:`ReservationTable.truncate`); returns the owners booked through
        ``cell`` later, whose bookings must be cut too.
        """
        clashes = self.table.truncate(owner, tuple(cell), t)
        self._ready[owner] = (tuple(cell), t)
        self._heading[owner] = heading
        return clashes

    def motion(self, owner: str, handling: Sequence[float] = ()) -> Motion:
        """How ``owner``'s next schedule is timed: from its ready heading, with ``handling``."""
        return Motion(self.vehicle, self._heading[owner], tuple(handling))

    def _book(self, owner: str, schedule: Schedule, since: float, reason: str) -> Commitment:
        self.table.reserve(owner, schedule, since)
        return self.record(owner, schedule, reason)

    def record(self, owner: str, schedule: Schedule, reason: str) -> Commitment:
        """Make ``schedule``, already reserved in the table, ``owner``'s latest commitment."""
        self._ready[owner] = (schedule.end, schedule.t_ready)
        if schedule.heading is not None:
            self._heading[owner] = schedule.end_heading
        done = Commitment(owner, schedule, reason)
        self.timeline[owner].append(done)
        return done

    def search(
        self,
        owner: str,
        start: Cell,
        t0: float,
        waypoints: Sequence[Cell],
        weight: Weight = "length",
        soft: bool = False,
        stay: bool | None = None,
        max_cost: float = math.inf,
        handling: Sequence[float] = (),
    ) -> Schedule | None:
        """One SIPP search for ``owner`` in the table as it is (its own tail lifted).

        ``soft`` ignores other owners' open-ended holds; ``stay`` defaults to
        the planner's; ``max_cost`` as in
        :func:`~workshop_sim.policies.reservation.sipp.plan_schedule`;
        ``handling``: T at each waypoint.  Nothing is booked.
        """
        return plan_schedule(
            self.table,
            self.roads,
            owner,
            start,
            t0,
            waypoints,
            self.speed[owner],
            weight,
            soft_tails=soft,
            stay=self.stay if stay is None else stay,
            max_expansions=self.max_expansions,
            suboptimality=self.suboptimality,
            max_cost=max_cost,
            motion=self.motion(owner, handling),
        )

    def plan(
        self,
        owner: str,
        waypoints: Sequence[Cell],
        now: float,
        weight: Weight = "length",
        stay: bool | None = None,
        handling: Sequence[float] = (),
    ) -> PlanOutcome:
        """Book a schedule for ``owner`` from where it is ready through ``waypoints``.

        It starts at ``max(now, ready time)``.  See the module docs for how
        parked AGVs are moved aside.  ``stay`` (default: the planner's) says
        whether ``owner`` stays at the last waypoint for good; ``handling``
        gives the T it stands at each waypoint (empty: none).
        """
        self.table.release_before(now)
        waypoints = [tuple(w) for w in waypoints]

        def search(
            start: Cell, t0: float, soft: bool, max_cost: float = math.inf
        ) -> Schedule | None:
            return self.search(owner, start, t0, waypoints, weight, soft, stay, max_cost, handling)

        outcome = PlanOutcome(None)
        involved = {owner} | self.fixed
        booked = self._make_way(
            owner, search, set(), now, "task", outcome, ASIDE_DEPTH, involved, self.detour
        )
        if booked is not None:
            # A failure on the way (an aside that could not be planned) did not stop it.
            outcome.schedule, outcome.failure = booked.schedule, ""
        return outcome

    def _make_way(
        self,
        owner: str,
        search: Callable[..., Schedule | None],
        avoid: set[Cell],
        now: float,
        reason: str,
        outcome: PlanOutcome,
        depth: int,
        involved: set[str],
        detour: float = 0.0,
    ) -> Commitment | None:
        """Search for ``owner``, moving parked AGVs out of the way (``depth`` levels deep).

        The first search ignores other owners' open-ended holds; those it runs
        into are moved aside (their own blockers too, while ``depth`` lasts),
        unless a search in which every hold counts finds a route ready at most
        ``detour`` T later (``search`` then takes that limit as a fourth argument).
        The first route is then booked if the table accepts it, and otherwise
        the search is repeated with every hold counting.  Asides are
        appended to ``outcome.asides``; the failure reason goes to ``outcome.failure``.
        """
        start, t_ready = self._ready[owner]
        t0 = max(now, t_ready)
        tail = self.table.lift_tail(owner)
        route = search(start, t0, True)
        if route is None:
            self.table.park(owner, start, tail.start)
            outcome.failure = "no-route"
            return None
        in_the_way = self._blockers(owner, route)
        if not in_the_way:
            return self._book(owner, route, tail.start, reason)
        if detour > 0:
            # Going round or waiting costs this AGV; an aside costs the parked one its
            # moves (and, with turns, the turns off the route and back).
            latest = route.t_ready + detour
            around = search(start, t0, False, latest - t0)
            if around is not None and around.t_ready <= latest:
                return self._book(owner, around, tail.start, reason)
        blockers = [b for b in in_the_way if b not in involved]
        self.table.park(owner, start, tail.start)
        # Off the route, and out of the capacity zones it crosses: a parked AGV keeps its zone.
        keep_off = avoid | set(route.cells) | self._zone_cells(owner, route, tail.start)
        if depth > 0:
            outer = self._overlay
            if outer is None:
                # The asides keep clear of the route as if it were booked: crossing it, or
                # leaving a cell of it too late, would make it unbookable.
                self._overlay = route_overlay(owner, route, tail.start)
            try:
                for other in blockers:
                    self._move_aside(
                        other,
                        keep_off,
                        now,
                        f"aside-for-{owner}",
                        outcome,
                        depth - 1,
                        involved | set(blockers),
                    )
            finally:
                self._overlay = outer
        self.table.lift_tail(owner)
        # Usually the asides cleared the first route: booking it then saves the
        # second search, whose cost otherwise grows with the number of parked AGVs.
        try:
            return self._book(owner, route, tail.start, reason)
        except DoubleBookingError:
            pass
        schedule = search(start, t0, False)
        if schedule is not None:
            return self._book(owner, schedule, tail.start, reason)
        self.table.park(owner, start, tail.start)
        movable = [b for b in in_the_way if b not in self.fixed]
        if depth > 0 and self._step_off(owner, movable, keep_off, now, outcome):
            # Off the exit now: the blockers' way out is clear, search again from there.
            return self._make_way(
                owner, search, avoid, now, reason, outcome, depth - 1, involved, detour
            )
        outcome.failure = "blocked-by-" + ",".join(in_the_way)
        return None

    def _step_off(
        self,
        owner: str,
        blockers: Sequence[str],
        keep_off: set[Cell],
        now: float,
        outcome: PlanOutcome,
    ) -> bool:
        """Book ``owner`` off the way out of the first of ``blockers`` that ``owner`` blocks.

        A parked AGV whose way out passes ``owner``'s own cell cannot be
        moved aside while ``owner`` stands there.  ``owner`` first drives to a
        cell off that way out (an aside of its own, appended to
        ``outcome.asides``) and is planned again from there.  The two are
        chosen together: the blocker's way out (to a cell off ``keep_off``,
        ignoring open-ended holds) and ``owner``'s step-off (respecting them)
        each avoid the cells the other has been found to need, until the
        blocker's way out ends off ``owner``'s path and that path ends off the
        way out, for at most :data:`STEP_OFF_ROUNDS` rounds.  Whether a
        step-off was booked.
        """
        for other in blockers:
            theirs, mine = set(keep_off), set()
            for _round in range(STEP_OFF_ROUNDS):
                way_out = self._plan_aside(other, theirs, now, soft=True)
                if way_out is None or (not mine and owner not in self._blockers(other, way_out)):
                    break
                mine |= set(way_out.cells)
                off = self._plan_aside(owner, mine, now, soft=False)
                if off is None:
                    break
                if way_out.end not in off.cells and off.end not in way_out.cells:
                    since = self.table.lift_tail(owner).start
                    outcome.asides.append(self._book(owner, off, since, f"aside-for-{other}"))
                    return True
                theirs |= set(off.cells)
        return False

    def _plan_aside(self, owner: str, avoid: set[Cell], now: float, soft: bool) -> Schedule | None:
        """``owner``'s aside from where it is ready to a cell off ``avoid`` (nothing booked)."""
        start, t_ready = self._ready[owner]
        held = self.table.lift_tail(owner)
        try:
            return self._aside(owner, start, max(now, t_ready), avoid, soft)
        finally:
            self.table.park(owner, start, held.start)

    def _aside(
        self, owner: str, start: Cell, t0: float, avoid: set[Cell], soft: bool
    ) -> Schedule | None:
        """The earliest schedule of ``owner`` from ``start`` at ``t0`` to a cell off ``avoid``.

        While a route is being made way for, first one that keeps clear of it as
        timed; else (the route may still wait for it) one that does not.
        """
        overlays = (self._overlay, None) if self._overlay is not None else (None,)
        for overlay in overlays:
            found = plan_aside(
                self.table,
                self.roads,
                owner,
                start,
                t0,
                avoid,
                self.speed[owner],
                soft_tails=soft,
                motion=self.motion(owner),
                overlay=overlay,
            )
            if found is not None:
                return found
        return None

    def _zone_cells(self, owner: str, route: Schedule, since: float) -> set[Cell]:
        """The cells of the capacity zones ``route`` (its start held from ``since``) is in."""
        zones = self.table.zones
        if not zones:
            return set()
        return zones.cells({z for z, _t0, _t1 in zone_stays(owner, route, since, zones)})

    def _blockers(self, owner: str, route: Schedule) -> list[str]:
        """Owners of open-ended holds that ``route`` would overlap, in route order; then
        those parked in a capacity zone that ``route`` would find full."""
        table = self.table
        tails = table.tails()
        out: list[str] = []
        for h in agv_holding_intervals(owner, route.start, route.moves):
            other = tails.get(h.cell)
            if other is None or other == owner or other in out:
                continue
            if h.t_to > free_until(table.tail(other)[1].start):
                out.append(other)
        if table.zones:
            since = route.t_start
            for zone, t0, t1 in zone_stays(owner, route, since, table.zones):
                if table.zone_fits(zone, owner, t0, t1):
                    continue
                for h in table.zone_holds(zone):
                    parked = h.end == math.inf and h.owner != owner and h.owner not in out
                    if parked and t1 > free_until(h.start):
                        out.append(h.owner)
        return out

    def _move_aside(
        self,
        owner: str,
        avoid: set[Cell],
        now: float,
        reason: str,
        outcome: PlanOutcome,
        depth: int,
        involved: set[str],
    ) -> None:
        def search(start: Cell, t0: float, soft: bool) -> Schedule | None:
            return self._aside(owner, start, t0, avoid, soft)

        booked = self._make_way(owner, search, avoid, now, reason, outcome, depth, involved)
        if booked is not None:
            outcome.asides.append(booked)
