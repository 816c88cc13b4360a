"""Safe-interval path planning (SIPP) through a :class:`ReservationTable`.

A *safe interval* of a cell is a gap between the holds booked on it; SIPP
searches states ``(cell, safe interval, next waypoint)`` and keeps, for each,
the earliest arrival.  Moving from ``u`` to its neighbour ``v`` takes
``d = length / speed`` and follows the holding rule of
:mod:`~workshop_sim.policies.reservation.reservation_table`: departing at ``t`` the
AGV holds ``v`` from ``t`` and ``u`` until ``t + d``, and a diagonal move
holds its 2x2 block over ``[t, t + d)``.  So ``t`` is the earliest instant,
not before the arrival in ``u``, with ``t + d`` inside ``u``'s interval, ``t``
inside one of ``v``'s and ``[t, t + d)`` inside one of the block's; waiting
in ``u`` until then is a planned wait.  Every cell allows waiting, as in the
simulator (earliest arrival dominates only under that rule).  The graph decides the moves: 4- or
8-connected, corner cutting only where the map allows it, and on a directed graph (one-way
lanes, :mod:`workshop_sim.core.traffic`) only its successors, with heuristic tables of
distances *to* each goal.

**Traffic rules.**  A move a speed zone limits (edge attribute ``speed_limit``)
runs at ``min(speed, limit)``: it takes ``length / min(speed, limit)``, and its
cost under a weight is ``weight / min(speed, limit)``.  The AGV is inside a
capacity zone from its departure into the zone until its arrival out of it
(:mod:`~workshop_sim.policies.reservation.zones`), so a state inside zones also
holds, per zone, the end of the *free gap* it entered in (when fewer than the
capacity of other AGVs are inside): a move into a zone departs within one of its
gaps, and every move from a cell inside must arrive by the end of the gaps it
holds, as a move must arrive by the end of its cell's safe interval.  A state
waits in the zone like on its cell.  A schedule that is not a standing task's
ends outside every capacity zone when it can (a parked AGV keeps its zones
for good), else in zones with room for good; every schedule ends in open-ended
gaps.

The cost is the arrival time when ``weight="length"`` (the search then finds
the earliest-arriving schedule), and otherwise the sum of ``weight / speed``
over the moves plus the waiting time; with such a weight the first schedule
found is feasible but may not be the cheapest.  The heuristic is the exact
distance to the next waypoint plus the rest of the tour, under the weight when
it is an edge attribute and otherwise geometric (one backward Dijkstra per goal,
and per weight version, :class:`~workshop_sim.planning.distances.GoalDistances`).
The route must end in an open-ended safe interval: the AGV stays there.

Ties between states of equal ``f`` go to the smaller heuristic, then to the
state generated first.

**The vehicle model** (:class:`Motion`; :mod:`workshop_sim.vehicle.motion`).  With
a turn time the state also holds the heading: a move that changes it starts
with a turn on the spot, ``turn_duration(steps)`` T standing in ``u`` (which the
AGV holds all along, as it holds it through any wait).  With acceleration the
state also says whether the AGV passes the cell centre at speed or stops there:
a move takes ``move_time(length, speed, model, from_stop, to_stop)``, each move
into a cell is tried both ways, and an AGV passing at speed must leave at the
instant it arrives, straight on when turning takes time.  The AGV stops at every
waypoint it reaches and at the end.  At a waypoint it stands for that
waypoint's handling time before it may leave.  The costs include all of it, so
the earliest schedule is the earliest under the model; the heuristic (distance
at full speed plus the handling still to do) stays admissible.  With a turn time
the distance to the next waypoint is read from the heading too: the least length
plus turn penalties (:func:`~workshop_sim.planning.turns.turn_penalty`, the stop
included), one backward Dijkstra over ``(cell, heading)`` per goal
(:meth:`~workshop_sim.planning.distances.GoalDistances.with_turns`), exact on an
empty table and consistent, so the earliest schedule stays the earliest.  Under the
ideal vehicle without handling the search is exactly the plain one.  A state
standing on a cell is dropped when another on the same cell, interval and leg,
facing elsewhere, costs at most its cost less the turn between the two headings:
that one can turn and then do all it does.
"""

from __future__ import annotations

import heapq
import itertools
import math
from bisect import bisect_left
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from operator import itemgetter

import networkx as nx

from workshop_sim.core.grid import Cell, diagonal_block
from workshop_sim.planning.base import Weight, weight_function
from workshop_sim.planning.distances import GoalDistances
from workshop_sim.planning.speed import planning_speed
from workshop_sim.planning.turns import turn_penalty
from workshop_sim.policies.reservation.reservation_table import (
    CLEARANCE,
    Hold,
    ReservationTable,
)
from workshop_sim.policies.reservation.schedule import PlannedMove, Schedule
from workshop_sim.vehicle.heading import DEFAULT_HEADING, heading_of, turn_steps
from workshop_sim.vehicle.model import IDEAL, VehicleModel
from workshop_sim.vehicle.motion import move_time

INF = math.inf

#: The safe intervals of a cell nobody holds.
_ALWAYS = ((-INF, INF),)

#: States a search expands at most before it gives up (it then returns None).
MAX_EXPANSIONS = 200_000

#: A search that has expanded more than ``ESCALATE_BASE + ESCALATE_PER_METRE * d`` states,
#: ``d`` the metres of its tour alone on the map, doubles its heuristic's weight (and that
#: budget), up to ``ESCALATE_MAX`` times the weight it was given: in dense traffic a route
#: that must wait otherwise makes weighted A* expand every state around each wait.  The
#: states expanded grow with the waits, and the waits with the fleet: past a budget of about
#: one state per metre the search buys little but CPU (at 400 AGVs on the warehouse map a
#: quarter less for a makespan about 5 % longer than with 256 + 4 per metre).
ESCALATE_BASE = 64
ESCALATE_PER_METRE = 1.0
ESCALATE_MAX = 8.0


class Roads:
    """The road graph as SIPP reads it: per cell ``(neighbour, length, block or None, heading)``.

    ``heading`` is the move's (:func:`~workshop_sim.vehicle.heading.heading_of`).

    Parameters
    ----------
    graph : networkx.Graph
        The workshop's grid graph (edge attribute ``length``).

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> roads = Roads(GridMap.from_text("..\\n..").to_graph())
    >>> roads.adjacent[(0, 0)]
    (((0, 1), 1.0, None, 2), ((1, 0), 1.0, None, 4), ((1, 1), 1.4142135623730951, (0, 0), 3))
    """

    def __init__(self, graph: nx.Graph) -> None:
        self.graph = graph
        self.adjacent: dict[Cell, tuple[tuple[Cell, float, Cell | None, int], ...]] = {}
        #: ``(u, v) -> m/T`` of every move a speed zone limits (edge attribute ``speed_limit``).
        self.limits: dict[tuple[Cell, Cell], float] = {}
        for u in sorted(graph.nodes):
            out = []
            for v, data in sorted(graph.adj[u].items()):
                block = diagonal_block(u, v) if u[0] != v[0] and u[1] != v[1] else None
                out.append((v, float(data["length"]), block, heading_of(u, v)))
                if data.get("speed_limit") is not None:
                    self.limits[(u, v)] = float(data["speed_limit"])
            self.adjacent[u] = tuple(out)
        self.distances = GoalDistances(graph)
        #: Whether the planners read this graph's weights as time-equivalent lengths
        #: (:mod:`workshop_sim.planning.speed`).
        self.factored = planning_speed(graph) is not None


def safe_intervals(
    holds: Sequence[Hold], t_from: float, t_until: float, ignore_tails_except: str | None = None
) -> list[tuple[float, float]]:
    """The safe intervals ``(lo, hi)`` between ``holds`` that reach into ``[t_from, t_until]``.

    A hold of another owner may span ``[lo, hi]`` only if it ends by
    ``free_until(...)``; see :func:`~workshop_sim.policies.reservation.reservation_table.free_from`.
    With ``ignore_tails_except`` set, an open-ended hold of any other owner is
    ignored (the planner may ask that AGV to move aside).

    Examples
    --------
    >>> holds = [Hold(2.0, 3.0, "A"), Hold(5.0, math.inf, "B")]
    >>> [(round(lo, 3), round(hi, 3)) for lo, hi in safe_intervals(holds, 0.0, 9.0)]
    [(-inf, 2.0), (3.0, 5.0)]
    >>> [(round(lo, 3), hi) for lo, hi in safe_intervals(holds, 4.0, 9.0, "A")]
    [(3.0, inf)]
    """
    n = len(holds)
    if ignore_tails_except is not None and n and holds[-1].end == INF:
        n -= holds[-1].owner != ignore_tails_except
    # Holds starting before t_from end their gap before it: skip them by
    # bisection (a 1-tuple sorts before every hold with that start).  The
    # bounds are exactly free_from(end) and free_until(start), inlined for speed.
    i = bisect_left(holds, (t_from,), 0, n)
    lo = -INF if i == 0 else holds[i - 1].end + CLEARANCE
    out = []
    while i < n:
        if lo > t_until:
            return out
        h = holds[i]
        hi = h.start - CLEARANCE
        if hi > t_from and lo < hi:
            out.append((lo, hi))
        lo = h.end + CLEARANCE
        i += 1
    if lo <= t_until:
        out.append((lo, INF))
    return out


def _earliest_in(holds: Sequence[Hold], t: float, d: float, latest: float) -> float | None:
    """The earliest ``t' >= t``, at most ``latest``, with ``[t', t' + d)`` between ``holds``."""
    for lo, hi in safe_intervals(holds, t, latest):
        t2 = max(t, lo)
        if t2 > latest:
            return None
        if t2 + d <= hi:
            return t2
    return None


@dataclass(frozen=True)
class Target:
    """What a search looks for: the goal test, the heuristic and the waypoint bookkeeping.

    ``advance(cell, leg)`` is the next waypoint's index after standing on
    ``cell`` with ``leg`` next; ``is_goal(cell, leg, hi)`` gets the end ``hi`` of
    the safe interval reached; ``heuristic(cell, leg, heading)`` gets the heading
    the AGV faces there (None when turning takes no time).
    """

    is_goal: Callable[[Cell, int, float], bool]
    heuristic: Callable[[Cell, int, int | None], float] = lambda cell, leg, heading: 0.0
    advance: Callable[[Cell, int], int] = lambda cell, leg: leg
    #: The only cells where ``advance`` can change the leg.
    stops: frozenset[Cell] = frozenset()


@dataclass(frozen=True)
class Motion:
    """How one AGV's own motion is timed in a search (see the module docs).

    ``model`` is the fleet's vehicle model, ``heading`` where the AGV faces at
    the start, and ``handling`` the T it stands at each waypoint, in order
    (empty: none).

    Examples
    --------
    >>> Motion().ideal, Motion(handling=(2.0,)).ideal, Motion(VehicleModel(turn_time=1)).ideal
    (True, False, False)
    """

    model: VehicleModel = IDEAL
    heading: int = DEFAULT_HEADING
    handling: tuple[float, ...] = ()

    @property
    def ideal(self) -> bool:
        """Whether nothing here changes a plain search's times."""
        return self.model.ideal and not any(self.handling)

    def dwell_sums(self, legs: int) -> list[float]:
        """``out[k]``: the handling T at the first ``k`` of ``legs`` waypoints."""
        out = [0.0] * (legs + 1)
        for k in range(legs):
            out[k + 1] = out[k] + (self.handling[k] if k < len(self.handling) else 0.0)
        return out


#: The plain search: the ideal vehicle, no handling.
PLAIN = Motion()

#: Per capacity zone a state's cell is in: (zone index, end of the free gap it holds).
_ZoneGapEnds = tuple[tuple[int, float], ...]
#: A search node (see :func:`_search`) and the key of a state.
_Node = tuple[Cell, int, float, float, int, "int | None", bool, float, _ZoneGapEnds]
_State = tuple[Cell, float, int, "int | None", bool, _ZoneGapEnds]


def _search(
    table: ReservationTable,
    roads: Roads,
    owner: str,
    start: Cell,
    t_start: float,
    speed: float,
    target: Target,
    weight: Weight = "length",
    soft_tails: bool = False,
    max_expansions: int = MAX_EXPANSIONS,
    max_cost: float = INF,
    h_weight: float = 1.0,
    motion: Motion = PLAIN,
    dwell: Sequence[float] = (),
    overlay: Overlay | None = None,
) -> tuple[Schedule, list[int]] | None:
    """The search of the module docs; ``dwell[k]``: handling T at the first ``k`` waypoints;
    ``overlay``: holds kept clear of besides the table's (:class:`Overlay`)."""
    soft = owner if soft_tails else None
    cell_holds: Mapping[Cell, list[Hold]] = table.cell_book
    block_holds: Mapping[Cell, list[Hold]] = table.block_book
    if overlay is not None:
        cell_holds = _Merged(cell_holds, overlay.cells, soft_tails)
        block_holds = _Merged(block_holds, overlay.blocks, soft_tails)
    # States whose cost plus the unweighted (admissible) heuristic exceeds max_cost
    # can only lead to schedules costing more: they are never generated.
    h_unweight = 1.0 / h_weight
    is_goal, heuristic, advance = target.is_goal, target.heuristic, target.advance
    stops = target.stops
    first = next(
        (
            (lo, hi)
            for lo, hi in safe_intervals(cell_holds.get(start, ()), t_start, t_start, soft)
            if lo <= t_start < hi
        ),
        None,
    )
    if first is None:
        return None
    zones = table.zones
    zone_of = zones.of
    gaps_of = _ZoneGaps(table, owner, soft_tails)
    # Per state, (zone, end of its free gap) of each capacity zone its cell is in.
    zint0: _ZoneGapEnds = ()
    for z in zone_of.get(start, ()):
        gap = next(((lo, hi) for lo, hi in gaps_of(z) if lo <= t_start < hi), None)
        if gap is None:
            return None
        zint0 += ((z, gap[1]),)
    limits = roads.limits
    factored = roads.factored
    model = motion.model
    turning, accelerating = model.turning, model.accelerating
    turn_cost = [model.turn_duration(k) for k in range(5)]
    # turn_between[a][b]: T to turn from heading a to b on the spot.
    turn_between = [[turn_cost[turn_steps(a, b)] for b in range(8)] for a in range(8)]
    # Standing on one cell in one interval for one leg, facing a at cost g beats facing b at
    # cost g' >= g + turn_between[a][b]: it can turn to b and do all b does.  Per place,
    # the cost of each heading reached standing there (turn times obey the triangle rule).
    facing: dict[tuple[Cell, float, int], dict[int, float]] = {}
    handles = any(dwell)
    wfn = None if weight == "length" else weight_function(roads.graph, weight)
    adj = roads.graph.adj
    # Per node: (cell, leg, arrival, departure from parent, parent node, heading or None,
    # at speed, earliest departure, zone gaps).  Headings are tracked only when turning
    # takes time; "at speed" (passing the centre without stopping) only when speed changes
    # take time; zone gaps only in capacity zones.
    nodes: list[_Node] = []
    leg0 = advance(start, 0)
    free0 = t_start + dwell[leg0] if handles else t_start
    nodes.append(
        (
            start,
            leg0,
            t_start,
            t_start,
            -1,
            motion.heading if turning else None,
            False,
            free0,
            zint0,
        )
    )
    h0 = heuristic(start, leg0, nodes[0][5])
    # The cost counts up to the earliest departure: handling done is part of it.
    g0 = free0 - t_start
    heap = [(g0 + h0, h0, 0, g0, first[1], 0)]
    closed: set[_State] = set()
    best: dict[_State, float] = {}
    expansions = 0
    # Past this many expansions the heuristic's weight grows (see ESCALATE_BASE).
    boost = 1.0
    budget = ESCALATE_BASE + ESCALATE_PER_METRE * h0 * h_unweight * speed
    while heap:
        if expansions > budget and boost < ESCALATE_MAX:
            boost, budget = _escalate(heap, boost, budget)
        _f, _h, _seq, g, hi_u, k = heapq.heappop(heap)
        u, leg, a, _dep, _parent, h_u, moving, free, zint = nodes[k]
        key = (u, hi_u, leg, h_u, moving, zint)
        if key in closed:
            continue
        closed.add(key)
        # Inside a zone the AGV must be out (its move out arrived) by the end of its gap.
        hi_lim = hi_u
        for _z, hi_z in zint:
            if hi_z < hi_lim:
                hi_lim = hi_z
        if not moving and is_goal(u, leg, hi_lim):
            return _reconstruct(nodes, k)
        expansions += 1
        if expansions > max_expansions:
            return None
        for v, length, block, heading in roads.adjacent[u]:
            ready, h_v = free, None
            if turning:
                h_v = heading
                if h_v != h_u:
                    if moving:
                        continue  # passing at speed: straight on only
                    ready = free + turn_between[h_u][h_v]
            cost = length if wfn is None else wfn(u, v, adj[u][v])
            if cost is None:
                continue
            # In a speed zone the move runs at min(speed, limit), as the simulator drives it.
            pace = speed
            if limits:
                limit = limits.get((u, v))
                if limit is not None and limit < speed:
                    pace = limit
            base = length / pace
            # A weight read through a speed-limited graph is already a time-equivalent length.
            cost_pace = speed if factored else pace
            if accelerating:
                # Arriving at speed first: it is the earlier arrival, when it works out.
                variants = (
                    (move_time(length, pace, model, not moving, False), True),
                    (move_time(length, pace, model, not moving, True), False),
                )
            else:
                variants = ((base, False),)
            entering: tuple[int, ...] = ()
            carried = zint
            if zint or zone_of:
                in_v = zone_of.get(v)
                if in_v:
                    entering = zones.entering(u, v)
                    carried = tuple(p for p in zint if p[0] in in_v)
                else:
                    carried = ()
            holds = cell_holds.get(v)
            for d, passing in variants:
                latest = hi_lim - d
                if ready > latest:
                    continue
                # Most cells have no holds at all: one interval, no search.
                gaps = _ALWAYS if not holds else safe_intervals(holds, ready, latest, soft)
                for lo_v, hi_v in gaps:
                    t = ready if ready >= lo_v else lo_v
                    top = hi_v - d if hi_v - d < latest else latest
                    if t > top:
                        continue
                    if entering:
                        choices = _enter_zones(entering, gaps_of, t, top, d, carried)
                    else:
                        choices = ((t, top, carried),)
                    for t, top, zint_v in choices:
                        if block is not None:
                            bh = block_holds.get(block)
                            if bh:
                                t = _earliest_in(bh, t, d, top)
                                if t is None:
                                    continue
                        if moving and t != a:
                            continue  # at speed it cannot wait
                        new_leg = advance(v, leg) if v in stops else leg
                        if passing and new_leg != leg:
                            continue  # it stops at every waypoint
                        state = (v, hi_v, new_leg, h_v, passing, zint_v)
                        if state in closed:
                            continue
                        g2 = g + (t - free) + (base if wfn is None else cost / cost_pace)
                        if accelerating:
                            g2 += d - base
                        arrive = free_v = t + d
                        if handles and new_leg != leg:
                            handled = dwell[new_leg] - dwell[leg]
                            free_v += handled
                            g2 += handled
                        if best.get(state, INF) <= g2:
                            continue
                        if turning and not passing:
                            place = (v, hi_v, new_leg, zint_v)
                            seen = facing.get(place)
                            if seen is None:
                                seen = facing[place] = {}
                            elif any(c + turn_between[f][h_v] <= g2 for f, c in seen.items()):
                                continue
                        h = heuristic(v, new_leg, h_v)
                        if h == INF or g2 + h * h_unweight > max_cost:
                            continue
                        best[state] = g2
                        if turning and not passing:
                            seen[h_v] = g2
                        nodes.append((v, new_leg, arrive, t, k, h_v, passing, free_v, zint_v))
                        h *= boost
                        heapq.heappush(heap, (g2 + h, h, len(nodes), g2, hi_v, len(nodes) - 1))
    return None


@dataclass(frozen=True)
class Overlay:
    """Holds a search keeps clear of as if they were booked: ``cells`` and ``blocks`` map a
    cell or a 2x2 block to holds sorted by start (say, a route about to be booked, whose
    cells the parked AGVs moved out of its way must leave in time and not cross)."""

    cells: Mapping[Cell, list[Hold]]
    blocks: Mapping[Cell, list[Hold]]


class _Merged:
    """A table's book with an :class:`Overlay`'s holds merged in, computed per key when
    first asked for.

    The table's open-ended hold of a key stays last.  A search that counts it gets
    only the overlay holds that end before it starts (after it nothing gets in);
    one that ignores it (``soft``) gets them all before it.  An overlay's open-ended
    hold is no parked AGV that could be moved aside: listed last, it is listed twice,
    so that a search ignoring the last open-ended hold still counts it.
    """

    def __init__(
        self, book: Mapping[Cell, list[Hold]], extra: Mapping[Cell, list[Hold]], soft: bool
    ) -> None:
        self.book, self.extra, self.soft = book, extra, soft
        self.known: dict[Cell, list[Hold] | None] = {}

    def get(self, key: Cell, default: Sequence[Hold] | None = None) -> Sequence[Hold] | None:
        if key in self.known:
            merged = self.known[key]
            return default if merged is None else merged
        holds = self.book.get(key)
        more = self.extra.get(key)
        if not more:
            self.known[key] = holds
            return default if holds is None else holds
        holds = holds or []
        tail = holds[-1:] if holds and holds[-1].end == INF else []
        if tail and not self.soft:
            more = [h for h in more if h.end + CLEARANCE <= tail[0].start]
        merged = []
        # An aside booked without the overlay may overlap it: overlapping holds are
        # joined, since the safe intervals are read between holds in order.
        for h in sorted([*holds[: len(holds) - len(tail)], *more]):
            if merged and h.start < merged[-1].end:
                last = merged[-1]
                if h.end > last.end:
                    merged[-1] = Hold(last.start, h.end, last.owner)
            else:
                merged.append(h)
        if not tail and merged[-1].end == INF:
            tail = merged[-1:]
        merged += tail
        self.known[key] = merged
        return merged


def _escalate(heap: list, boost: float, budget: float) -> tuple[float, float]:
    """Double the heuristic's weight in every entry of ``heap`` (re-heaped) and the budget."""
    heap[:] = [(g + 2.0 * h, 2.0 * h, seq, g, hi, k) for _f, h, seq, g, hi, k in heap]
    heapq.heapify(heap)
    return 2.0 * boost, 2.0 * budget


class _ZoneGaps:
    """The free gaps of each capacity zone for one search, computed when first asked for."""

    def __init__(self, table: ReservationTable, owner: str, soft: bool) -> None:
        self.table, self.owner, self.soft = table, owner, soft
        self.known: dict[int, list[tuple[float, float]]] = {}

    def __call__(self, zone: int) -> list[tuple[float, float]]:
        gaps = self.known.get(zone)
        if gaps is None:
            gaps = self.known[zone] = self.table.zone_gaps(zone, self.owner, self.soft)
        return gaps


def _enter_zones(
    entering: Sequence[int],
    gaps_of: Callable[[int], list[tuple[float, float]]],
    t: float,
    top: float,
    d: float,
    carried: _ZoneGapEnds,
) -> list[tuple[float, float, _ZoneGapEnds]]:
    """Each way to enter the zones ``entering`` by a move of ``d`` T departing in ``[t, top]``.

    The AGV is inside each from its departure: a choice picks one free gap per
    zone that the departure lies in and the arrival ends by, and gives the
    departure window ``(t, top)`` left and the zone gaps of the state reached,
    ``carried`` (those of zones it stays in) included, in zone order.
    """
    out = [(t, top, carried)]
    for z in entering:
        later = []
        for t0, top0, zint in out:
            gaps = gaps_of(z)
            # Gaps are disjoint and in order: skip those ending before the arrival.
            for lo, hi in gaps[bisect_left(gaps, t0 + d, key=itemgetter(1)) :]:
                if lo > top0:
                    break
                t1 = t0 if t0 >= lo else lo
                top1 = hi - d if hi - d < top0 else top0
                if t1 <= top1:
                    later.append((t1, top1, (*zint, (z, hi))))
        out = later
    return [(t1, top1, tuple(sorted(zint))) for t1, top1, zint in out]


def _reconstruct(nodes: list[_Node], k: int) -> tuple[Schedule, list[int]]:
    chain = []
    while k != -1:
        chain.append(nodes[k])
        k = nodes[k][4]
    chain.reverse()
    moves = tuple(
        PlannedMove(prev[0], cur[0], cur[3], cur[2], not prev[6], not cur[6])
        for prev, cur in itertools.pairwise(chain)
    )
    legs = [n[1] for n in chain]
    start = chain[0]
    return Schedule(start[0], start[2], moves, heading=start[5]), legs


def plan_schedule(
    table: ReservationTable,
    roads: Roads,
    owner: str,
    start: Cell,
    t_start: float,
    waypoints: Sequence[Cell],
    speed: float = 1.0,
    weight: Weight = "length",
    soft_tails: bool = False,
    stay: bool = True,
    max_expansions: int = MAX_EXPANSIONS,
    suboptimality: float = 1.0,
    max_cost: float = INF,
    motion: Motion = PLAIN,
) -> Schedule | None:
    """The earliest schedule from ``start`` at ``t_start`` through ``waypoints`` in order.

    Parameters
    ----------
    table : ReservationTable
        Other owners' holds; ``owner``'s own tail must be lifted.
    roads : Roads
        The road graph.
    owner : str
        Who plans (its own holds never block it).
    start : cell
        Where the AGV stands at ``t_start``; it may wait there.
    waypoints : sequence of cells
        Visited in order (e.g. pickup, dropoff).
    speed : float
        m/T.
    weight : str or callable
        Spatial cost of a move, as networkx's ``weight=``; see the module docs.
    soft_tails : bool
        Ignore other owners' open-ended holds (to find whom to move aside).
    stay : bool
        End at the last waypoint for good (one-shot MAPF).  Otherwise the
        schedule ends at the nearest cell, the last waypoint preferred, where
        the AGV may stay: it is at the last waypoint at the earliest time
        and moves on only if someone is booked to pass there later.
    max_expansions : int
        Give up (return None) after expanding this many states.
    suboptimality : float
        Heuristic weight ``w >= 1`` (weighted A*): 1 finds the cheapest
        schedule; ``w`` finds one costing at most ``w`` times as much, usually
        expanding far fewer states when traffic makes AGVs wait.
    max_cost : float
        Give up (return None) rather than return a schedule costing more
        (with ``weight="length"``: ready later than ``t_start + max_cost``);
        the search then stops as soon as it knows.
    motion : Motion
        The vehicle model, the start heading and the handling time at each
        waypoint (default: the ideal vehicle, no handling).

    Returns
    -------
    Schedule or None
        None when no schedule exists within the limits.  ``reached[k]`` is the
        number of moves done when waypoint ``k`` is first reached.

    Examples
    --------
    On a crossing, B drives from the west arm to the east arm through the
    centre, holding the centre over [0, 2); A, going north to south, waits:

    >>> from workshop_sim.core.grid import GridMap
    >>> roads = Roads(GridMap.from_text("#.#\\n...\\n#.#").to_graph())
    >>> table = ReservationTable()
    >>> table.reserve("B", Schedule((1, 0), 0.0, (PlannedMove((1, 0), (1, 1), 0.0, 1.0),
    ...     PlannedMove((1, 1), (1, 2), 1.0, 2.0))), since=0.0)
    >>> s = plan_schedule(table, roads, "A", (0, 1), 0.0, [(2, 1)])
    >>> [(m.dst, round(m.t_depart, 6), round(m.t_arrive, 6)) for m in s.moves]
    [((1, 1), 2.0, 3.0), ((2, 1), 3.0, 4.0)]
    >>> round(s.planned_wait, 6), s.reached
    (2.0, (2,))

    Nothing gets to B's cell for good while B stays there:

    >>> plan_schedule(table, roads, "A", (0, 1), 0.0, [(1, 2)]) is None
    True

    Once B has gone on to the east arm, A's goal is the centre; B passes it
    again from 5 to 7 T.  Staying there for good, A arrives after B has gone;
    with ``stay=False`` it arrives at 1 T and parks back in the north arm:

    >>> b = table.lift_tail("B")
    >>> table.reserve("B", Schedule((1, 2), 2.0, (PlannedMove((1, 2), (1, 1), 5.0, 6.0),
    ...     PlannedMove((1, 1), (1, 0), 6.0, 7.0))), since=b.start)
    >>> round(plan_schedule(table, roads, "A", (0, 1), 2.0, [(1, 1)]).t_end, 6)
    8.0
    >>> s = plan_schedule(table, roads, "A", (0, 1), 2.0, [(1, 1)], stay=False)
    >>> s.cells, s.reached, round(s.t_end, 6)
    ([(0, 1), (1, 1), (0, 1)], (1,), 4.0)

    With a turn time of 2 T per 90 degrees, A (facing east) turns south for 2 T
    before its first move, and unloads for 3 T at the end, ready again at 7 T:

    >>> m = Motion(VehicleModel(turn_time=2.0), heading=2, handling=(3.0,))
    >>> s = plan_schedule(ReservationTable(), roads, "A", (0, 1), 0.0, [(2, 1)], motion=m)
    >>> [(mv.dst, mv.t_depart, mv.t_arrive) for mv in s.moves], s.t_ready
    ([((1, 1), 2.0, 3.0), ((2, 1), 3.0, 4.0)], 7.0)
    """
    goals = [tuple(w) for w in waypoints]
    if not goals or start not in roads.adjacent or any(g not in roads.adjacent for g in goals):
        return None
    done = len(goals)  # the leg after the last waypoint
    dist = roads.distances
    index = dist.index
    # Distances under the weight itself (an edge attribute): waits only add to a move's
    # weight / speed, so they are a lower bound, and a far better one than the geometric
    # distances once a balancer has lengthened much of the map.
    tables = [dist.listed(g, weight if isinstance(weight, str) else "length") for g in goals]
    rest = [0.0] * (done + 1)
    for k in range(done - 2, -1, -1):
        rest[k] = rest[k + 1] + tables[k + 1][index[goals[k]]]
    # After the last waypoint: back to it (stay) or anywhere to park (h = 0).
    tables.append(tables[-1] if stay else [0.0] * len(index))
    scale = suboptimality / speed
    dwell = motion.dwell_sums(done)
    to_handle = [(dwell[done] - d) * suboptimality for d in dwell]

    def advance(cell: Cell, leg: int) -> int:
        while leg < done and cell == goals[leg]:
            leg += 1
        return leg

    def heuristic(cell: Cell, leg: int, heading: int | None) -> float:
        return (tables[leg][index[cell]] + rest[leg]) * scale

    if motion.model.turning:
        # The current leg's turns too (the table over (cell, heading)): with the cell
        # distance alone every turn raises f, so the search expands the states around each
        # turn first, and in traffic its weight escalates sooner.
        penalty = turn_penalty(motion.model, speed)
        kind = weight if isinstance(weight, str) else "length"
        turns: list[Sequence[float]] = [dist.with_turns(g, penalty, kind) for g in goals]
        turns.append(turns[-1] if stay else [0.0] * (9 * len(index)))

        def heuristic(cell: Cell, leg: int, heading: int | None) -> float:
            return (turns[leg][9 * index[cell] + heading] + rest[leg]) * scale + to_handle[leg]

    elif dwell[done]:
        # The handling still to do is spent whatever the route.
        def heuristic(cell: Cell, leg: int, heading: int | None) -> float:
            return (tables[leg][index[cell]] + rest[leg]) * scale + to_handle[leg]

    def search(may_park: Callable[[Cell], bool]) -> tuple[Schedule, list[int]] | None:
        def is_goal(cell: Cell, leg: int, hi: float) -> bool:
            return leg == done and hi == INF and (cell == goals[-1] if stay else may_park(cell))

        return _search(
            table,
            roads,
            owner,
            start,
            t_start,
            speed,
            Target(is_goal, heuristic, advance, frozenset(goals)),
            weight,
            soft_tails,
            max_expansions,
            max_cost,
            suboptimality,
            motion,
            dwell,
        )

    found = _parking_first(table, search, not stay)
    if found is None:
        return None
    schedule, legs = found
    reached = tuple(next(i for i, leg in enumerate(legs) if leg > k) for k in range(done))
    handling = tuple(dwell[k + 1] - dwell[k] for k in range(done)) if dwell[done] else ()
    return Schedule(
        schedule.start, schedule.t_start, schedule.moves, reached, handling, schedule.heading
    )


def plan_aside(
    table: ReservationTable,
    roads: Roads,
    owner: str,
    start: Cell,
    t_start: float,
    avoid: Collection[Cell],
    speed: float = 1.0,
    max_expansions: int = 20_000,
    soft_tails: bool = False,
    motion: Motion = PLAIN,
    overlay: Overlay | None = None,
) -> Schedule | None:
    """The earliest schedule from ``start`` to any cell outside ``avoid`` where it may stay.

    Used to move a parked AGV out of another's way (``owner``'s tail lifted).
    ``soft_tails`` and ``motion`` (its handling ignored) as in :func:`plan_schedule`;
    the holds of ``overlay`` are kept clear of as well.

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> roads = Roads(GridMap.from_text("...").to_graph())
    >>> s = plan_aside(ReservationTable(), roads, "P", (0, 1), 2.0, {(0, 1), (0, 2)})
    >>> s.moves
    (PlannedMove(src=(0, 1), dst=(0, 0), t_depart=2.0, t_arrive=3.0),)
    """
    banned = set(avoid)

    def search(may_park: Callable[[Cell], bool]) -> tuple[Schedule, list[int]] | None:
        def is_goal(cell: Cell, leg: int, hi: float) -> bool:
            return hi == INF and cell not in banned and may_park(cell)

        return _search(
            table,
            roads,
            owner,
            start,
            t_start,
            speed,
            Target(is_goal),
            soft_tails=soft_tails,
            max_expansions=max_expansions,
            motion=motion,
            overlay=overlay,
        )

    found = _parking_first(table, search)
    return None if found is None else found[0]


def _anywhere(cell: Cell) -> bool:
    return True


def _parking_first(
    table: ReservationTable,
    search: Callable[[Callable[[Cell], bool]], tuple[Schedule, list[int]] | None],
    parks: bool = True,
) -> tuple[Schedule, list[int]] | None:
    """``search(may_park)`` ending where :meth:`ZoneMap.may_park` allows, else (no such
    schedule) anywhere a zone has room for good: a parked AGV is better in a zone than
    in the way."""
    if not parks or not table.zones:
        return search(_anywhere)
    found = search(table.zones.may_park)
    return search(_anywhere) if found is None else found
