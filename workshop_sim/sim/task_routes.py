"""Routes of the queued tasks, one per AGV, kept from round to round (``dispatch.routes``).

Once every task is released, the tasks still queued are a known, finite set, and the
rest of the run is a routing of the fleet through them.  A round of ``matching`` looks
one task ahead.  Here each AGV has an ordered route of queued tasks, from where and
when its committed work ends, and a parked AGV takes the first task of its own route.
The routes aim at the makespan, the latest route end.

Routes are built by list scheduling (:func:`list_schedule`: the AGV whose route ends
first takes the task whose first stop is nearest), and the last
:data:`LONGEST_LAST` tasks per AGV longest first, as the LPT rule of makespan
scheduling does: the short tasks come last, where they even out the route ends.
They are then improved by moving one task at a time to the place, in its own route or
another, where the sum of the squared route ends falls most (:func:`improve`).  Each
round starts from the routes of the round before: the tasks taken since leave them,
and the AGVs' ready times and cells are read again, so that the routes follow the run.

Costs are route lengths on the map without the other AGVs: a plan, not a booking.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from workshop_sim.core.cell import Cell

__all__ = ["LONGEST_LAST", "LONG_TRADE", "Fleet", "TaskRoutes", "improve", "list_schedule"]

#: Per AGV, how many of the last tasks placed are chosen longest first.
LONGEST_LAST = 3
#: There, cells of empty drive a task may cost more per cell of its own route to come first.
LONG_TRADE = 0.3


@dataclass
class Fleet:
    """The data of one round: ``n`` tasks and ``m`` AGVs.

    ``reach[x, y]``: the empty drive from the end of node ``x`` to the first stop of
    task ``y``, where nodes ``0 .. n-1`` are the tasks (their ends: their dropoffs) and
    ``n .. n+m-1`` the AGVs (their ends: where they are ready); column ``n`` is "no next
    task", 0 from every node.  ``own[y]``: task ``y``'s own route.  ``ready[k]``: when
    AGV ``k`` is ready (T from now).
    """

    reach: np.ndarray
    own: np.ndarray
    ready: np.ndarray

    @property
    def n(self) -> int:
        return len(self.own)

    @property
    def m(self) -> int:
        return len(self.ready)


def list_schedule(fleet: Fleet, routes: list[list[int]], todo: Sequence[int]) -> None:
    """Append ``todo`` to ``routes``: the AGV whose route ends first takes the task of
    ``todo`` nearest to that end, until none is left.

    Once no more than :data:`LONGEST_LAST` tasks per AGV are left, each cell of a
    task's own route counts :data:`LONG_TRADE` cells of empty drive in its favour.

    Examples
    --------
    One AGV; task 0 is 1 cell away and 2 long, task 1 is 2 cells away and 8 long:
    the longer goes first (2 - 0.3 * 8 < 1 - 0.3 * 2), the nearer last.

    >>> reach = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 2.0, 0.0]])
    >>> fleet = Fleet(reach, own=np.array([2.0, 8.0]), ready=np.array([0.0]))
    >>> routes = [[]]
    >>> list_schedule(fleet, routes, [0, 1])
    >>> routes
    [[1, 0]]
    """
    n = fleet.n
    own = np.append(fleet.own, 0.0)
    left = np.zeros(n + 1, dtype=bool)
    left[list(todo)] = True
    if not left.any():
        return
    ends = [route[-1] if route else n + k for k, route in enumerate(routes)]
    times = [_finish(fleet, k, route) for k, route in enumerate(routes)]
    heap = [(times[k], k) for k in range(len(routes)) if np.isfinite(times[k])]
    heapq.heapify(heap)
    while heap and left.any():
        t, k = heapq.heappop(heap)
        empty = np.where(left, fleet.reach[ends[k]], np.inf)
        if left.sum() <= LONGEST_LAST * len(routes):
            j = int(np.argmin(empty - LONG_TRADE * own))
        else:
            j = int(np.argmin(empty))
        if not np.isfinite(empty[j]):
            continue  # nothing this AGV can reach
        left[j] = False
        routes[k].append(j)
        ends[k] = j
        heapq.heappush(heap, (t + float(empty[j]) + float(fleet.own[j]), k))


def _finish(fleet: Fleet, k: int, route: Sequence[int]) -> float:
    t = float(fleet.ready[k])
    at = fleet.n + k
    for j in route:
        t += float(fleet.reach[at, j] + fleet.own[j])
        at = j
    return t


def improve(fleet: Fleet, routes: list[list[int]], sweeps: int = 4) -> None:
    """Move single tasks, within a route or to another, while the objective falls, in place.

    The objective is the sum of the squared route ends: it falls with every move that
    shortens the routes in all, and with every move that takes work from a later route
    to an earlier one, so the latest end (the makespan) falls as the total does.  Each
    sweep tries every task in turn at every place of every route, and makes the best
    move that lowers the objective.

    Examples
    --------
    Two AGVs at 0 and at 10 on a line, three tasks of no length at 1, 2 and 9: from
    the routes ``[[0, 2, 1], []]`` the task at 9 moves to the second AGV.

    >>> at = np.array([1.0, 2.0, 9.0, 0.0, 10.0])
    >>> reach = np.abs(at[:, None] - at[None, :3])
    >>> reach = np.hstack([reach, np.zeros((5, 1))])
    >>> fleet = Fleet(reach, own=np.zeros(3), ready=np.zeros(2))
    >>> routes = [[0, 2, 1], []]
    >>> improve(fleet, routes)
    >>> routes
    [[0, 1], [2]]
    """
    n = fleet.n
    for _ in range(sweeps):
        moved = False
        state = _State(fleet, routes)
        for j in range(n):
            if j not in state.where:
                continue
            a, i = state.where[j]
            delta, b, prior = _best_move(fleet, state, routes[a], j)
            if delta < -1e-6:
                del routes[a][i]
                target = routes[b]
                target.insert(0 if prior >= n else target.index(prior) + 1, j)
                moved = True
                state = _State(fleet, routes)
        if not moved:
            return


def _best_move(fleet: Fleet, state: _State, route: list[int], j: int) -> tuple[float, int, int]:
    """The best place for task ``j`` (now in ``route``): the change of the objective, the
    route it goes into and the node it goes after."""
    n, reach, own = fleet.n, fleet.reach, fleet.own
    a, i = state.where[j]
    u = n + a if i == 0 else route[i - 1]
    v = route[i + 1] if i + 1 < len(route) else n
    # Taking j out of route a ends it earlier by `gain`.
    gain = reach[u, j] + own[j] + reach[j, v] - reach[u, v]
    # The places: every edge src -> dst of the other routes and of route a without j
    # (its edges but the two at j, and u -> v), in route `into`.
    keep = (state.edge_route != a) | ((state.src != j) & (state.dst != j))
    src = np.append(state.src[keep], u)
    dst = np.append(state.dst[keep], v)
    into = np.append(state.edge_route[keep], a)
    add = reach[src, j] + own[j] + reach[j, dst] - reach[src, dst]
    fa, fa_out = state.finish[a], state.finish[a] - gain
    ends = state.finish[into]
    # Into route a: its end goes from fa to fa_out + add; into route b: b's end grows by
    # add and a's falls by gain.
    delta = np.where(
        into == a,
        (fa_out + add) ** 2 - fa**2,
        (ends + add) ** 2 - ends**2 + fa_out**2 - fa**2,
    )
    # No route (inf, or inf - inf) is no place.
    delta = np.where(np.isfinite(delta), delta, np.inf)
    best = int(np.argmin(delta))
    return float(delta[best]), int(into[best]), int(src[best])


class _State:
    """The routes' ends and places (every edge between two nodes of a route, the last
    node's to "no next task"), read again after each move."""

    def __init__(self, fleet: Fleet, routes: list[list[int]]) -> None:
        n = fleet.n
        self.where = {j: (k, i) for k, route in enumerate(routes) for i, j in enumerate(route)}
        self.finish = np.array([_finish(fleet, k, r) for k, r in enumerate(routes)])
        nodes = [[n + k, *route] for k, route in enumerate(routes)]
        self.src = np.array([x for ns in nodes for x in ns], dtype=np.intp)
        self.dst = np.array([y for ns in nodes for y in [*ns[1:], n]], dtype=np.intp)
        self.edge_route = np.repeat(np.arange(len(routes)), [len(ns) for ns in nodes])


@dataclass
class TaskRoutes:
    """What is kept between rounds: the routes, by AGV id and task id, and the route
    lengths read for them (``rows[source][columns[target]]``), since every round asks for
    the same cells again, more of them than the distance tables' cache holds."""

    routes: dict[str, list[str]] = field(default_factory=dict)
    columns: dict[Cell, int] = field(default_factory=dict)
    rows: dict[Cell, np.ndarray] = field(default_factory=dict)
