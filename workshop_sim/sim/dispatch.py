"""Dispatching rules and the task pool: which free AGV takes which released task, and when.

The scenario's ``dispatch.rule`` chooses the rule (:data:`DISPATCH_RULES`):

``task-order`` (the default)
    The released tasks in priority and release order, each to the AGV that
    would reach its first stop first (:class:`~workshop_sim.sim.tasks.Dispatcher`).
``nearest-task``
    Each free AGV in index order takes the most urgent released task whose
    first stop is nearest to it, by route length on the map (ties: the earlier
    release).  This is the token-passing rule of lifelong MAPD: when tasks
    arrive faster than they are served, empty travel decides the service time.
``matching``
    The free AGVs and the released tasks of one instant are paired by a
    minimum-cost assignment (:func:`scipy.optimize.linear_sum_assignment`),
    the cost being the empty route length, with a more urgent priority always
    served before a less urgent one.

Under ``nearest-task`` only parked AGVs are free, whatever the policy.  Under
``matching``, a policy that plans ahead (an
:class:`~workshop_sim.sim.policy.ArrivalEstimates`, ``reservation``) puts every
AGV into the assignment, costed by its estimated arrival (when its committed
work ends, then the route from there), as ``task-order`` does; a task paired
with a busy AGV stays queued for the next round, so it is not handed to a
farther free AGV meanwhile.  A task fixed to an AGV (``agv:``) goes to that AGV
only.  Distances are exact route lengths on the map without other AGVs (the
array search's distance tables, shared with the planners), from the AGV to the
stop.  On an undirected graph the table to an AGV's cell gives its distance to
every first stop at once; under one-way lanes the way there is not the way back,
so the table to each first stop is read at every AGV's cell instead
(:func:`route_distances`).

``dispatch.job_weight`` (``w``, default 0) adds ``w`` times each task's own
route (pickup, stops, dropoff: :func:`own_routes`) to the cost of every pair
under ``nearest-task`` and ``matching``.  Between AGVs the term is the same, so it
only decides which tasks are served first when there are more released tasks
than AGVs to take them: the short ones, as the shortest-processing-time rule of
scheduling does, which lowers the mean service time when tasks queue.  At
``w = 1`` the cost is the pair's estimated completion, from now.

``dispatch.end_game`` (``matching`` only) aims at the makespan once every task
is released: in a round where the waiting tasks are no more than the AGVs taking
part, each pair costs its estimated completion (the empty route or the planned
arrival, plus the task's own route), and the pairs are chosen to make the latest
completion as early as possible (a bottleneck assignment, :func:`bottleneck`),
the least total among those.  A minimum total alone may leave the one AGV that
finishes last with the longest task.

``dispatch.routes`` (``matching`` only; it implies the end game) plans further ahead once
every task is released: each AGV keeps an ordered route of the queued tasks, from
where and when its committed work ends, and a parked AGV takes the first task of its
own route (:mod:`~workshop_sim.sim.task_routes`); when no more tasks wait than AGVs
take part, the end game's rounds finish.  Its ``assigned`` events carry ``empty=``.

``dispatch.pool`` bounds the tasks open at once (released and not completed):
a task due while ``pool`` are open is released when one of them completes.
That is the League of Robot Runners' reveal, and the CONWIP demand model of
a workshop (a constant amount of work in progress).
"""

from __future__ import annotations

from collections.abc import Generator, Sequence
from itertools import pairwise
from typing import TYPE_CHECKING, Any
from weakref import WeakKeyDictionary

import numpy as np
import simpy

from workshop_sim.core.cell import Cell
from workshop_sim.scenario.model import DISPATCH_RULES
from workshop_sim.sim.agv_state import AgvState
from workshop_sim.sim.policy import ArrivalEstimates
from workshop_sim.sim.task_routes import Fleet, TaskRoutes, improve, list_schedule

if TYPE_CHECKING:
    from workshop_sim.scenario.model import TaskSpec
    from workshop_sim.sim.agv import Agv
    from workshop_sim.sim.charging import Charging
    from workshop_sim.sim.workshop import Workshop

__all__ = [
    "DISPATCH_RULES",
    "Pairing",
    "TaskPool",
    "bottleneck",
    "first_stop",
    "own_routes",
    "pair",
    "route_distances",
]

#: One choice of a rule: the task's index in the store's heap, its item, the AGV and the
#: extra fields of its ``assigned`` event.
Pairing = tuple[int, simpy.PriorityItem, "Agv", dict[str, float]]


def first_stop(task: TaskSpec) -> Cell:
    """The cell an AGV drives to first for ``task``: its pickup, else its dropoff.

    Examples
    --------
    >>> from workshop_sim.scenario.model import TaskSpec
    >>> first_stop(TaskSpec("J", dropoff=(0, 3))), first_stop(TaskSpec("J", (0, 3), (1, 1)))
    ((0, 3), (1, 1))
    """
    return tuple(task.pickup if task.pickup is not None else task.dropoff)


def pair(
    rule: str,
    ws: Workshop,
    idle: Sequence[Agv],
    items: Sequence[simpy.PriorityItem],
    job_weight: float = 0.0,
    end_game: bool = False,
    routes: TaskRoutes | None = None,
) -> list[Pairing]:
    """The pairs of idle AGV and released task that ``rule`` makes now.

    ``items`` are the store's heap, read as it is (the caller removes the
    taken items afterwards).  ``job_weight`` weighs each task's own route into
    the cost; ``end_game`` (every task released) lets ``matching`` aim at the
    makespan, and ``routes`` (kept by the caller from round to round) plans the rounds
    before its last (see the module docs).
    """
    if not idle or not items:
        return []
    ahead = isinstance(ws.policy, ArrivalEstimates)
    taking_part = len(ws.agvs) if ahead else len(idle)
    final = rule == "matching" and end_game and len(items) <= taking_part
    if routes is not None and end_game and not final:
        return _routed(ws, idle, items, routes)
    # The final rounds cost each pair its completion: the task's own route at weight 1.
    job = _JobCost(ws, items, 1.0 if final else job_weight, final)
    if rule == "matching" and ahead:
        return _matching_ahead(ws, ws.policy, idle, items, job)
    # Row k: idle AGV k's route length to every task's first stop.
    dist = route_distances(ws, [tuple(a.cell) for a in idle], [first_stop(it.item) for it in items])
    allowed = np.array([[it.item.agv in (None, a.id) for it in items] for a in idle])
    dist = np.where(allowed & np.isfinite(dist), dist, np.inf)
    charging = ws.charging
    if charging is not None:
        dist = _energy_feasible(charging, dist, idle, items)
    cost = job.added(dist)
    if rule == "nearest-task":
        chosen = _nearest_task(cost, items)
    elif rule == "matching":
        chosen = job.assign(cost, items)
    else:
        raise ValueError(f"unknown dispatch rule {rule!r}; choose from {', '.join(DISPATCH_RULES)}")
    return [(j, items[j], idle[k], {"empty": float(dist[k, j]), **job.why(j)}) for k, j in chosen]


class _JobCost:
    """The ``job_weight`` term of the cost, ``weight`` times each task's own route, and
    the objective of ``matching``: the least total, or the least latest (``final``)."""

    def __init__(
        self, ws: Any, items: Sequence[simpy.PriorityItem], weight: float, final: bool = False
    ) -> None:
        self.weight = weight
        self.final = final
        self.routes = own_routes(ws, [it.item for it in items]) if weight else None

    def assign(
        self, cost: np.ndarray, items: Sequence[simpy.PriorityItem]
    ) -> list[tuple[int, int]]:
        """The ``matching`` pairs of ``cost`` (the term already added)."""
        return bottleneck(cost, items) if self.final else _matching(cost, items)

    def added(self, cost: np.ndarray) -> np.ndarray:
        """``cost`` (AGVs x tasks) with the term added (``cost`` itself when the weight is 0)."""
        return cost if self.routes is None else cost + self.weight * self.routes[None, :]

    def why(self, j: int) -> dict[str, float]:
        """The ``assigned`` event's ``job=`` field for task ``j``, when the term counts."""
        return {} if self.routes is None else {"job": float(self.routes[j])}


def own_routes(ws: Any, tasks: Sequence[TaskSpec]) -> np.ndarray:
    """Each task's own route length: first stop, then every later stop in order, on ``ws.graph``.

    A task with a dropoff only has an own route of 0 (its route is all empty travel).

    Examples
    --------
    >>> import networkx as nx
    >>> from types import SimpleNamespace
    >>> from workshop_sim.scenario.model import TaskSpec
    >>> line = nx.path_graph([(0, c) for c in range(5)])
    >>> nx.set_edge_attributes(line, 1.0, "length")
    >>> tasks = [TaskSpec("J", (0, 4), (0, 0), stops=((0, 3),)), TaskSpec("K", (0, 1))]
    >>> own_routes(SimpleNamespace(graph=line), tasks).tolist()
    [4.0, 0.0]
    """
    search = _search(ws)
    index = search.index
    # Kept per search (one per graph): a task's route is asked for in every round it waits,
    # and a map with more endpoints than the search caches tables would recompute them.
    known = _OWN_ROUTES.setdefault(search, {})
    out = np.zeros(len(tasks))
    for j, task in enumerate(tasks):
        visits = task.visits
        route = known.get(visits)
        if route is None:
            # The table to a goal holds every cell's distance to it, so a -> b is read at a.
            route = sum(float(search.distances(b)[index[a]]) for a, b in pairwise(visits))
            known[visits] = route
        out[j] = route
    return out


#: Own route lengths by the cells a task visits, per grid search.
_OWN_ROUTES: WeakKeyDictionary[Any, dict[tuple[Cell, ...], float]] = WeakKeyDictionary()


def _energy_feasible(
    charging: Charging, dist: np.ndarray, idle: Sequence[Agv], items: Sequence[simpy.PriorityItem]
) -> np.ndarray:
    """``dist`` without the pairs whose AGV's charge does not suffice for the task.

    Of the AGVs that could take a task but none of which has the charge for it,
    the nearest goes to charge first (and is out of this round).
    """
    tasks = [it.item for it in items]
    fits = charging.feasible_mask(idle, tasks, dist)
    cut = np.isfinite(dist) & ~fits
    stuck = np.flatnonzero(cut.any(axis=0) & ~(np.isfinite(dist) & fits).any(axis=0))
    for j in sorted(stuck, key=lambda j: items[j].priority):  # the most urgent first
        k = int(np.argmin(dist[:, j]))
        if not np.isfinite(dist[k, j]):
            continue  # its nearest was sent to charge for a more urgent task
        if idle[k].idle:
            charging.charge_first(idle[k], tasks[j])
        dist[k, :] = np.inf
    return np.where(fits, dist, np.inf)


def _matching_ahead(
    ws: Workshop,
    policy: ArrivalEstimates,
    idle: Sequence[Agv],
    items: Sequence[simpy.PriorityItem],
    job: _JobCost,
) -> list[Pairing]:
    """``matching`` when the policy knows when each AGV's committed work ends: every AGV
    takes part, costed by its estimated arrival at each task's first stop; the pairs whose
    AGV is busy stay unmade (their tasks wait for the next round)."""
    agvs = ws.agvs
    times = policy.arrival_times(ws, agvs)
    # Row k: AGV k's estimated arrival (from now) at every task's first stop.
    eta = np.array([times(first_stop(it.item)) for it in items]).T - ws.now
    allowed = np.array([[it.item.agv in (None, a.id) for it in items] for a in agvs])
    eta = np.where(allowed & np.isfinite(eta), eta, np.inf)
    free = {a.id for a in idle}
    return [
        (j, items[j], agvs[k], {"eta": float(eta[k, j] + ws.now), **job.why(j)})
        for k, j in job.assign(job.added(eta), items)
        if agvs[k].id in free
    ]


def _routed(
    ws: Workshop, idle: Sequence[Agv], items: Sequence[simpy.PriorityItem], plan: TaskRoutes
) -> list[Pairing]:
    """``dispatch.routes``: every AGV's route of the queued tasks, kept and improved from
    round to round; each idle AGV takes the first task of its own route
    (:mod:`~workshop_sim.sim.task_routes`)."""
    agvs = ws.agvs
    tasks = [it.item for it in items]
    n = len(tasks)
    cells, ready = _ready(ws, agvs)
    # Rows: the tasks' dropoffs, then the AGVs' ready cells; the last column (no next
    # task) stays 0.
    reach = np.zeros((n + len(agvs), n + 1))
    dropoffs = [tuple(t.dropoff) for t in tasks]
    reach[:, :n] = _kept_distances(ws, plan, dropoffs + cells, [first_stop(t) for t in tasks])
    fleet = Fleet(reach, own_routes(ws, tasks), ready)
    index = {t.id: j for j, t in enumerate(tasks)}
    routes = [[index[t] for t in plan.routes.get(a.id, ()) if t in index] for a in agvs]
    placed = {j for route in routes for j in route}
    list_schedule(fleet, routes, [j for j in range(n) if j not in placed])
    improve(fleet, routes)
    plan.routes = {a.id: [tasks[j].id for j in r] for a, r in zip(agvs, routes, strict=True)}
    free = {a.id for a in idle}
    return [
        (r[0], items[r[0]], agvs[k], {"empty": float(reach[n + k, r[0]])})
        for k, r in enumerate(routes)
        if r and agvs[k].id in free
    ]


def _kept_distances(
    ws: Workshop, plan: TaskRoutes, sources: Sequence[Cell], targets: Sequence[Cell]
) -> np.ndarray:
    """:func:`route_distances`, read from the rows ``plan`` keeps (undirected graphs; on a
    directed one each target's table is read afresh)."""
    if ws.graph.is_directed():
        return route_distances(ws, sources, targets)
    columns, rows = plan.columns, plan.rows
    new = [c for c in dict.fromkeys(targets) if c not in columns]
    if new:
        # A target not seen before (a task handed back): the rows are over the columns.
        columns.update(zip(new, range(len(columns), len(columns) + len(new)), strict=True))
        rows.clear()
    missing = [c for c in dict.fromkeys(sources) if c not in rows]
    if missing:
        rows.update(zip(missing, route_distances(ws, missing, list(columns)), strict=True))
    at = np.array([columns[c] for c in targets], dtype=np.intp)
    return np.array([rows[c] for c in sources]).reshape(len(sources), -1)[:, at]


def _ready(ws: Workshop, agvs: Sequence[Agv]) -> tuple[list[Cell], np.ndarray]:
    """Where each AGV's committed work ends (its task's dropoff, or where it stands) and
    when (T from now; ``inf``: unknown, as for a broken-down AGV).

    A policy that plans ahead says when; otherwise it is the route length of what is
    left of the task, from the AGV's cell through its current goal.
    """
    cells = [tuple(a.task.dropoff) if a.task is not None else tuple(a.cell) for a in agvs]
    policy = ws.policy
    if isinstance(policy, ArrivalEstimates):
        times = policy.arrival_times(ws, agvs)
        return cells, np.array([times(c)[k] for k, c in enumerate(cells)]) - ws.now
    ready = np.zeros(len(agvs))
    for k, a in enumerate(agvs):
        if a.state is AgvState.BROKEN:
            ready[k] = np.inf
        elif a.task is not None:
            visits = a.task.visits
            left = visits[visits.index(a.goal) :] if a.goal in visits else visits
            legs = [(tuple(a.cell), left[0]), *pairwise(left)]
            ready[k] = sum(float(route_distances(ws, [x], [y])[0, 0]) for x, y in legs)
    return cells, ready


def route_distances(ws: Any, sources: Sequence[Cell], targets: Sequence[Cell]) -> np.ndarray:
    """``out[k, j]``: the route length from ``sources[k]`` to ``targets[j]`` (``inf``: none)
    on ``ws.graph``.

    One distance table per source on an undirected graph (the table to a cell is
    the table from it), one per distinct target on a directed one.

    Examples
    --------
    >>> import networkx as nx
    >>> from types import SimpleNamespace
    >>> ring = nx.DiGraph()  # one way round three cells
    >>> for a, b in [((0, 0), (0, 1)), ((0, 1), (1, 1)), ((1, 1), (0, 0))]:
    ...     ring.add_edge(a, b, length=1.0)
    >>> route_distances(SimpleNamespace(graph=ring), [(0, 0), (0, 1)], [(0, 1)]).tolist()
    [[1.0], [0.0]]
    >>> route_distances(SimpleNamespace(graph=ring), [(0, 1)], [(0, 0)]).tolist()
    [[2.0]]
    """
    search = _search(ws)
    index = search.index
    if ws.graph.is_directed():
        at = np.array([index[c] for c in sources], dtype=np.int64)
        tables = {c: search.distances(c)[at] for c in dict.fromkeys(targets)}
        return np.array([tables[c] for c in targets]).reshape(len(targets), len(sources)).T
    cols = np.array([index[c] for c in targets], dtype=np.int64)
    return np.array([search.distances(c)[cols] for c in sources]).reshape(len(sources), -1)


def _search(ws: Any) -> Any:
    from workshop_sim.planning.grid_search import grid_search_for

    return grid_search_for(ws.graph)


def _ranks(items: Sequence[simpy.PriorityItem]) -> np.ndarray:
    """Each task's place in (priority, release, declaration) order, 0 the most urgent."""
    order = sorted(range(len(items)), key=lambda j: items[j].priority)
    ranks = np.empty(len(items), dtype=np.int64)
    ranks[order] = np.arange(len(items))
    return ranks


def _nearest_task(dist: np.ndarray, items: Sequence[simpy.PriorityItem]) -> list[tuple[int, int]]:
    """Row by row: the most urgent priority, then the nearest, then the earliest of the rest."""
    ranks = _ranks(items)
    priority = np.array([it.priority[0] for it in items], dtype=float)
    free = np.ones(len(items), dtype=bool)
    chosen = []
    for k in range(dist.shape[0]):
        ok = free & np.isfinite(dist[k])
        if not ok.any():
            continue
        # Lexicographic (priority, distance, rank) by successive masks.
        cand = ok & (priority == priority[ok].min())
        cand &= dist[k] == dist[k][cand].min()
        j = int(np.flatnonzero(cand)[np.argmin(ranks[cand])])
        free[j] = False
        chosen.append((k, j))
    return chosen


def _matching(dist: np.ndarray, items: Sequence[simpy.PriorityItem]) -> list[tuple[int, int]]:
    """A minimum-cost assignment, priority classes first (see the module docs)."""
    from scipy.optimize import linear_sum_assignment

    finite = np.isfinite(dist)
    if not finite.any():
        return []
    priority = np.array([it.priority[0] for it in items], dtype=float)
    levels = np.unique(priority)
    # A less urgent priority level costs more than every route of a more urgent one, and an
    # impossible pair more than any possible assignment.
    step = float(dist[finite].max()) + 1.0
    level = np.searchsorted(levels, priority).astype(float)
    cost = dist + step * min(dist.shape) * level
    big = float(cost[finite].max()) * (min(dist.shape) + 1) + 1.0
    cost = np.where(finite, cost, big)
    rows, cols = linear_sum_assignment(cost)
    return sorted((int(k), int(j)) for k, j in zip(rows, cols, strict=True) if finite[k, j])


def bottleneck(cost: np.ndarray, items: Sequence[simpy.PriorityItem]) -> list[tuple[int, int]]:
    """As many pairs as :func:`_matching` makes, with the largest cost of a chosen pair
    as small as possible, and the least total among those.

    A binary search over the distinct costs for the least cap under which an
    assignment of that size still exists, then the minimum-cost assignment
    under the cap.

    Examples
    --------
    >>> import simpy
    >>> items = [simpy.PriorityItem((0, 0.0, j), None) for j in range(2)]
    >>> cost = np.array([[0.0, 3.0], [3.0, 5.0]])
    >>> _matching(cost, items), bottleneck(cost, items)  # totals 5 and 6; latest 5 and 3
    ([(0, 0), (1, 1)], [(0, 1), (1, 0)])
    """
    from scipy.optimize import linear_sum_assignment

    size = len(_matching(cost, items))
    if size == 0:
        return []
    finite = np.isfinite(cost)
    caps = np.unique(cost[finite])
    lo, hi = 0, len(caps) - 1
    while lo < hi:
        mid = (lo + hi) // 2
        under = finite & (cost <= caps[mid])
        rows, cols = linear_sum_assignment(np.where(under, 0.0, 1.0))
        if int(under[rows, cols].sum()) >= size:
            hi = mid
        else:
            lo = mid + 1
    return _matching(np.where(finite & (cost <= caps[lo]), cost, np.inf), items)


class TaskPool:
    """At most ``size`` tasks open (released, not completed) at once.

    Examples
    --------
    >>> env = simpy.Environment()
    >>> pool = TaskPool(env, 1)
    >>> log = []
    >>> def release(name):
    ...     yield from pool.enter()
    ...     log.append((env.now, name))
    >>> def finish():
    ...     yield env.timeout(4)
    ...     pool.leave()
    >>> _ = env.process(release("a")); _ = env.process(release("b")); _ = env.process(finish())
    >>> env.run()
    >>> log, pool.open, pool.peak
    ([(0, 'a'), (4, 'b')], 1, 1)
    """

    def __init__(self, env: simpy.Environment, size: int) -> None:
        self.env = env
        self.size = size
        self.open = 0
        #: The most tasks ever open at once.
        self.peak = 0
        self._room: simpy.Event | None = None

    def enter(self) -> Generator[simpy.Event, Any, None]:
        """Wait until fewer than ``size`` tasks are open, then count one more."""
        while self.open >= self.size:
            if self._room is None or self._room.triggered:
                self._room = self.env.event()
            yield self._room
        self.open += 1
        self.peak = max(self.peak, self.open)

    def leave(self) -> None:
        """One open task completed: room for the next."""
        self.open -= 1
        if self._room is not None and not self._room.triggered:
            self._room.succeed()
