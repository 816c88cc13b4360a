"""PIBT: Priority Inheritance with Backtracking (Okumura et al.), step-synchronous.

Every step, agents in priority order pick the free neighbour (or their own
cell) closest to their goal.  An agent that picks a cell where a
lower-priority agent stands, and that agent has not picked yet, makes it pick
first with the inherited priority; if the child finds no cell, the parent
backtracks to its next candidate.  An agent's priority grows by one each step
it is away from its goal and drops to its fractional part when there.

The classic MAPF rule lets an agent enter a cell in the same step its
occupant leaves it (*following*).  The workshop's occupancy model does not: a
cell stays held until the AGV leaving it has arrived in the next one.  With
``following=False`` every move into a cell occupied at the start of the step
is turned into a wait, which leaves the step collision-free under that rule
(an agent entering the waiter's cell was itself following, so it waits too).

Agents may have headings (``headings=``, 0-7 as in :mod:`workshop_sim.vehicle.heading`),
as in the League of Robot Runners, where a rotation is an action: a move whose
heading differs from the agent's becomes a turn instead, and the agent stays
where it is, now facing the move (:attr:`Pibt.turned` lists who turned in the
last step).  Among equally close candidates an agent then prefers the one it
faces.  Agents held by the caller (``step(hold=...)``) stay where they are, and
nobody can push them.

Moves may take several steps (``slow=``, a speed zone's moves): an agent that
starts a move of ``k`` steps stands at its new cell from the next step on, but
holds its old one too until the move ends, ``k - 1`` steps later.  Meanwhile
nobody enters either cell or pushes it, and its distance tables count steps, so
it keeps off slow cells unless going round takes longer.

Only 4-connected unit-time grids are supported; a diagonal would not take
one step.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence

import numba
import numpy as np

from workshop_sim.core.grid import Cell, GridMap
from workshop_sim.planning.distances import GoalDistances
from workshop_sim.vehicle.heading import heading_of, turn_steps

#: Marks "no agent" in the occupancy arrays and "not yet decided" in the next configuration.
NIL = -1

#: The cost of a cell with no way to the goal in a :class:`Pibt`'s tables (it sorts last).
FAR = np.iinfo(np.int32).max


#: Why PIBT refuses a map that is not 4-connected.
NEEDS_4_CONNECTED = "pibt needs a 4-connected map (unit-time steps); use --connectivity 4"


def workshop_problem(connectivity: int, speeds: Sequence[float]) -> str | None:
    """Why the workshop's ``pibt`` policy cannot drive AGVs of ``speeds`` on this map, or ``None``.

    The one home of the rule, used by the scenario check (so ``validate`` and
    ``sweep`` refuse it before anything runs) and by the policy itself.

    Examples
    --------
    >>> workshop_problem(4, [1.0, 1.0]) is None
    True
    >>> workshop_problem(8, [1.0])
    'pibt needs a 4-connected map (unit-time steps); set map.connectivity: 4'
    >>> workshop_problem(4, [1.0, 2.0])
    'pibt needs one speed for all AGVs'
    """
    if connectivity != 4:
        return "pibt needs a 4-connected map (unit-time steps); set map.connectivity: 4"
    if len(set(speeds)) > 1:
        return "pibt needs one speed for all AGVs"
    return None


def with_highway(a: Cell, b: Cell) -> bool:
    """Whether the move from ``a`` to the neighbouring ``b`` goes the way of its highway.

    Every row is a highway east on even rows and west on odd ones, every column one south on
    even columns and north on odd ones (the crisscross of Cohen et al.'s highways), so
    that each cell is left the highway's way along both axes and neighbouring lanes run
    opposite ways.

    Examples
    --------
    >>> with_highway((0, 0), (0, 1)), with_highway((1, 1), (1, 2)), with_highway((1, 1), (0, 1))
    (True, False, True)
    """
    if a[0] == b[0]:
        return (b[1] > a[1]) == (a[0] % 2 == 0)
    return (b[0] > a[0]) == (a[1] % 2 == 0)


class PibtError(ValueError):
    """PIBT cannot be used on this map or instance."""


class Pibt:
    """PIBT state: where the agents are, their goals and priorities.

    Parameters
    ----------
    grid : GridMap
        A 4-connected map (unit-time moves).
    starts, goals : sequence of cells
        One start and one goal per agent; starts must be distinct.
    following : bool, optional
        Allow entering a cell its occupant leaves in the same step (the MAPF
        rule, default) or not (the workshop's occupancy rule).
    seed : int, optional
        Seed of the tie-breaking between equally close candidates.
    distances : GoalDistances, optional
        The graph's cells and moves to share (built for ``grid`` when not given).
    headings : sequence of int, optional
        Every agent's heading, when a heading change is an action of its own
        (a turn instead of the move); None: agents have none.
    slow : mapping, optional
        ``(cell, cell) -> k``: the moves that take ``k > 1`` steps (both directions
        of a segment); every other move takes one.  Needs ``following=False``.
    highways : int, optional
        What a move against its highway (:func:`with_highway`) costs in the distance
        tables, in steps: 1 (default) leads every agent along its shortest routes; more
        makes agents keep to the highways' directions, so that in one-cell aisles they
        meet head-on less often (a detour costs less than backing out of an aisle).

    Attributes
    ----------
    config : numpy.ndarray
        The node (index into ``distances.cells``) of every agent now (read only).
    goals : numpy.ndarray
        The goal node of every agent (read only).
    priority : list of float
        Larger is more urgent.
    headings : list of int or None
        Every agent's heading now (after the turns of the last step).
    turned : list of tuple
        ``(agent, old heading, new heading)`` of every agent that turned in the
        last step instead of moving.
    started : list of tuple
        ``(agent, steps)`` of every agent that started a move in the last step and
        how many steps it takes (1 but for the ``slow`` moves).

    Notes
    -----
    The distance tables count steps (each move against a highway ``highways`` of them);
    they are built per goal when first asked for, breadth first (Dijkstra when some moves
    cost more than one), and shared by all agents with that goal.  Tables no agent heads
    for are kept for later goals up to :data:`TABLES_KEPT` (or twice the agents), then
    dropped.  The step itself runs compiled on flat arrays.

    Examples
    --------
    >>> g = GridMap.from_text("....", connectivity=4)
    >>> p = Pibt(g, [(0, 0)], [(0, 2)])
    >>> p.step(), p.step(), p.step()
    ([(0, 1)], [(0, 2)], [(0, 2)])

    Facing west (6), the agent first turns round, then moves:

    >>> p = Pibt(g, [(0, 0)], [(0, 2)], following=False, headings=[6])
    >>> p.step(), p.turned, p.step(), p.turned
    ([(0, 0)], [(0, 6, 2)], [(0, 1)], [])

    A move that takes 3 steps: the agent stands at (0, 1) from the first, holding (0, 0)
    until the third has passed:

    >>> p = Pibt(g, [(0, 0)], [(0, 2)], following=False, slow={((0, 0), (0, 1)): 3})
    >>> p.step(), p.started, p.step(), p.step(), p.started, p.step()
    ([(0, 1)], [(0, 3)], [(0, 1)], [(0, 1)], [], [(0, 2)])
    """

    def __init__(
        self,
        grid: GridMap,
        starts: Sequence[Cell],
        goals: Sequence[Cell],
        following: bool = True,
        seed: int = 0,
        distances: GoalDistances | None = None,
        headings: Sequence[int] | None = None,
        slow: Mapping[tuple[Cell, Cell], int] | None = None,
        highways: int = 1,
    ) -> None:
        if grid.connectivity != 4:
            raise PibtError(NEEDS_4_CONNECTED)
        if len(starts) != len(goals):
            raise PibtError(f"{len(starts)} starts but {len(goals)} goals")
        if slow and following:
            # The old cell stays held through a slow move, which a follower would enter.
            raise PibtError("slow moves need following=False")
        if headings is not None and len(headings) != len(starts):
            raise PibtError(f"{len(starts)} starts but {len(headings)} headings")
        if headings is not None and following:
            # A turn keeps the agent on its cell, which a follower would enter.
            raise PibtError("turns need following=False")
        if highways < 1:
            raise PibtError(f"highways must be at least 1, got {highways}")
        self.grid = grid
        self.following = following
        self.rng = np.random.default_rng(seed)
        self.distances = GoalDistances.on_grid(grid) if distances is None else distances
        self._cells = self.distances.cells
        index = self.distances.index
        self._moves(self.distances.neighbours(), slow or {}, highways)
        n_agents = len(starts)
        self._config = np.array([index[tuple(s)] for s in starts], np.int64)
        if len(set(self._config.tolist())) != n_agents:
            raise PibtError("two agents start in the same cell")
        size = len(self._cells)
        self._tables = np.empty((0, size), np.int32)
        self._row: dict[int, int] = {}  # goal node -> its table's row
        self._free: list[int] = []
        self._guided: dict[int, int] = {}  # agent -> the row of its own table (guide)
        self._limit = max(TABLES_KEPT, 2 * n_agents)
        self._open = np.zeros(size, np.bool_)  # no cell closed: the tables of the whole map
        self._goals = np.array([index[tuple(g)] for g in goals], np.int64)
        self._goal_row = np.array([self._table(g) for g in self._goals.tolist()], np.int64)
        dist = self._tables[self._goal_row, self._config].astype(float)
        # Fractions below 1 break ties towards the agents with the longer way to go.
        self._priority = dist / (size * highways)
        self._headings = np.array(headings if headings is not None else [], np.int64)
        self._use_headings = headings is not None
        self._mode = 0 if following else (2 if self._use_headings else 1)
        #: Agents in a slow move: the old cell they still hold (-1: none) and the steps left.
        self._fly_old = np.full(n_agents, NIL, np.int64)
        self._fly_left = np.zeros(n_agents, np.int64)
        self._now = np.full(size, NIL, np.int64)
        self._next = np.full(size, NIL, np.int64)
        self._there = np.empty(n_agents, np.int64)
        self._turned_from = np.empty(n_agents, np.int64)
        self._started = np.empty(n_agents, np.int64)
        self._draws = np.empty(0, np.uint64)
        self._pos = 0
        self.turned: list[tuple[int, int, int]] = []
        self.started: list[tuple[int, int]] = []

    def _moves(
        self,
        neighbours: list[tuple[int, ...]],
        slow: Mapping[tuple[Cell, Cell], int],
        highways: int,
    ) -> None:
        """The moves as arrays: every node's neighbours (``-1`` padded), their headings and
        steps, and every node's predecessors with the cost of the move from each."""
        index, cells = self.distances.index, self._cells
        size = len(neighbours)
        self._nbrs = np.full((size, 4), NIL, np.int64)
        self._nbr_head = np.zeros((size, 4), np.int64)
        self._nbr_steps = np.ones((size, 4), np.int64)
        self._into = np.full((size, 4), NIL, np.int64)
        self._into_cost = np.ones((size, 4), np.int64)
        steps = {(index[tuple(a)], index[tuple(b)]): int(k) for (a, b), k in slow.items()}
        into_count = [0] * size
        for u, vs in enumerate(neighbours):
            for s, v in enumerate(vs):
                self._nbrs[u, s] = v
                self._nbr_head[u, s] = heading_of(cells[u], cells[v])
                self._nbr_steps[u, s] = max(1, steps.get((u, v), 1))
                k = into_count[v]
                self._into[v, k] = u
                # A slow segment costs its steps both ways; a move against a highway more.
                cost = max(1, steps.get((u, v), 1), steps.get((v, u), 1))
                if not with_highway(cells[u], cells[v]):
                    cost *= highways
                self._into_cost[v, k] = cost
                into_count[v] += 1
        self._unit = bool((self._into_cost == 1).all())
        self._turn_cost = np.array([[turn_steps(a, b) for b in range(8)] for a in range(8)])

    def _build(self, goal: int, closed: np.ndarray, out: np.ndarray) -> None:
        """``goal``'s table into ``out``, never through the ``closed`` cells."""
        if self._unit:
            _unit_distances(goal, self._into, closed, out)
        else:
            _costed_distances(goal, self._into, self._into_cost, closed, out)

    def _table(self, goal: int) -> int:
        """The row of ``goal``'s distance table, built if need be."""
        row = self._row.get(goal)
        if row is None:
            row = self._row[goal] = self._free_row()
            self._build(goal, self._open, self._tables[row])
        return row

    def _free_row(self) -> int:
        """A row of the tables no table is in; they grow if none is free."""
        if not self._free:
            rows = self._tables.shape[0]
            more = max(64, rows)
            grown = np.empty((rows + more, self._tables.shape[1]), np.int32)
            grown[:rows] = self._tables
            self._tables = grown
            self._free = list(range(rows + more - 1, rows - 1, -1))
        return self._free.pop()

    def _drop_unused(self) -> None:
        """Past the limit, drop every goal's table no agent heads for (only between steps, so
        that the tables :meth:`table` hands out stay valid until the next step)."""
        if len(self._row) <= self._limit:
            return
        used = set(self._goal_row.tolist())
        for goal, row in list(self._row.items()):
            if row not in used:
                del self._row[goal]
                self._free.append(row)

    def table(self, goal: Cell, around: Collection[Cell] = ()) -> np.ndarray:
        """The cost from every node to ``goal`` (:data:`FAR`: no way) as the agents are led;
        with ``around``, on the map without those cells (computed anew, not kept).

        The array is shared (do not modify it) and valid until the next :meth:`step`.

        Examples
        --------
        >>> p = Pibt(GridMap.from_text("...\\n...", connectivity=4), [(0, 0)], [(0, 0)])
        >>> p.table((0, 2)).tolist(), p.table((0, 2), [(0, 1)]).tolist()[:3]
        ([2, 1, 0, 3, 2, 1], [4, 2147483647, 0])
        """
        index = self.distances.index
        if not around:
            return self._tables[self._table(index[tuple(goal)])]
        closed = np.zeros(len(self._cells), np.bool_)
        closed[[index[tuple(c)] for c in around]] = True
        out = np.empty(len(self._cells), np.int32)
        self._build(index[tuple(goal)], closed, out)
        return out

    def guide(self, i: int, table: np.ndarray) -> None:
        """Lead agent ``i`` by ``table`` (a :meth:`table` to its goal) until its next
        :meth:`set_goal`."""
        row = self._guided.get(i)
        if row is None:
            row = self._guided[i] = self._free_row()
        self._tables[row] = table
        self._goal_row[i] = row

    @property
    def config(self) -> np.ndarray:
        return self._config

    @property
    def goals(self) -> np.ndarray:
        return self._goals

    @property
    def priority(self) -> list[float]:
        return self._priority.tolist()

    @property
    def headings(self) -> list[int] | None:
        return self._headings.tolist() if self._use_headings else None

    def distance(self, i: int) -> int:
        """The cost from where agent ``i`` is to its goal (its moves, without highways)."""
        return int(self._tables[self._goal_row[i], self._config[i]])

    def set_goal(self, i: int, goal: Cell) -> None:
        """Give agent ``i`` a new goal (lifelong use); its priority keeps growing until there."""
        g = self.distances.index[tuple(goal)]
        self._goals[i] = g
        self._goal_row[i] = self._table(g)
        row = self._guided.pop(i, None)
        if row is not None:
            self._free.append(row)

    def step(self, hold: Sequence[int] = ()) -> list[Cell]:
        """Advance every agent by one step; returns the new cells in agent order.

        The agents in ``hold`` stay where they are (busy), and no other agent
        enters or pushes them.
        """
        self._drop_unused()
        n_agents = len(self._config)
        fixed = self._fly_old != NIL
        fixed[np.asarray(hold, np.int64)] = True
        order = np.argsort(-self._priority, kind="stable")
        while True:
            # About five draws an agent; a step that runs out is taken again with more.
            if len(self._draws) - self._pos < DRAWS_SPARE * n_agents:
                fresh = _uint32_stream(self.rng, DRAWS_MORE * (n_agents + 1))
                self._draws = np.concatenate([self._draws[self._pos :], fresh])
                self._pos = 0
            pos = _choose_all(
                self._config, order, fixed, self._fly_old, self._tables, self._goal_row,
                self._nbrs, self._nbr_head, self._headings, self._turn_cost, self._mode,
                self.following, self._draws, self._pos, self._now, self._next, self._there,
            )  # fmt: skip
            if pos >= 0:
                self._pos = pos
                break
            # Nothing was used: keep the draws, add more.
            more = _uint32_stream(self.rng, DRAWS_MORE * (n_agents + 1))
            self._draws = np.concatenate([self._draws[self._pos :], more])
            self._pos = 0
        _commit(
            self._config, self._goals, self._priority, self._fly_old, self._fly_left,
            self._nbrs, self._nbr_head, self._nbr_steps, self._headings, self._use_headings,
            self.following, self._now, self._next, self._there, self._turned_from, self._started,
        )  # fmt: skip
        started = np.flatnonzero(self._started)
        self.started = list(zip(started.tolist(), self._started[started].tolist(), strict=True))
        self.turned = []
        if self._use_headings:
            turned = np.flatnonzero(self._turned_from != NIL)
            self.turned = list(
                zip(
                    turned.tolist(),
                    self._turned_from[turned].tolist(),
                    self._headings[turned].tolist(),
                    strict=True,
                )
            )
        cells = self._cells
        return [cells[v] for v in self._config.tolist()]


#: The 32-bit draws per agent a step may need before more are drawn (it takes about five an
#: agent), and the 64-bit outputs per agent drawn at a time.
DRAWS_SPARE, DRAWS_MORE = 8, 8

#: Distance tables kept at least (no agent heading for them), for goals that come again.
TABLES_KEPT = 1024


# -- the compiled step -------------------------------------------------------------------
# A PIBT step touches every agent, so at a thousand agents its interpreted loops cost more
# than the rest of the simulation; these kernels run it on flat arrays.  They draw the
# tie-breaking from :func:`_uint32_stream`'s words exactly as ``Generator.shuffle`` draws
# them from the bit generator, so the moves are those of the interpreted algorithm.


def _uint32_stream(rng: np.random.Generator, outputs: int) -> np.ndarray:
    """The next ``2 * outputs`` 32-bit words ``rng`` would hand its sampling routines.

    NumPy's bit generators give 32-bit draws as the low, then the high half of each 64-bit
    output; ``rng`` must be used for nothing else (no half-word is left over).

    Examples
    --------
    >>> a, b = [0, 1, 2, 3, 4], np.array([0, 1, 2, 3, 4])
    >>> np.random.default_rng(7).shuffle(a)
    >>> _shuffle(b, 5, _uint32_stream(np.random.default_rng(7), 4), 0) > 0, b.tolist() == a
    (True, True)
    """
    raw = rng.bit_generator.random_raw(outputs)
    out = np.empty(2 * outputs, np.uint64)
    out[0::2] = raw & np.uint64(0xFFFFFFFF)
    out[1::2] = raw >> np.uint64(32)
    return out


@numba.njit(cache=True)
def _interval(most: int, draws: np.ndarray, pos: int) -> tuple[int, int]:
    """A uniform integer in ``[0, most]`` by NumPy's masked rejection (``random_interval``)
    from ``draws[pos:]``; returns it and the next position (``-1``: the draws ran out)."""
    if most == 0:
        return 0, pos
    mask = most
    for shift in (1, 2, 4, 8, 16):
        mask |= mask >> shift
    while pos < draws.shape[0]:
        value = draws[pos] & mask
        pos += 1
        if value <= most:
            return value, pos
    return 0, -1


@numba.njit(cache=True)
def _shuffle(items: np.ndarray, m: int, draws: np.ndarray, pos: int) -> int:
    """Shuffle ``items[:m]`` in place as ``Generator.shuffle`` does a list; returns the
    next position in ``draws`` (``-1``: they ran out)."""
    for a in range(m - 1, 0, -1):
        b, pos = _interval(a, draws, pos)
        if pos < 0:
            return -1
        items[a], items[b] = items[b], items[a]
    return pos


@numba.njit(cache=True)
def _costed_distances(
    goal: int, into: np.ndarray, cost: np.ndarray, closed: np.ndarray, out: np.ndarray
) -> None:
    """Least cost from every node to ``goal`` into ``out`` (Dijkstra along the arcs
    ``into[v, k] -> v`` of cost ``cost[v, k]``, never through a ``closed`` node; unreachable
    nodes get :data:`FAR`)."""
    out[:] = FAR
    n = out.shape[0]
    heap = np.empty(4 * n + 1, np.int64)  # entries dist * n + node, lazily deleted
    out[goal] = 0
    heap[0] = goal
    size = 1
    while size > 0:
        top = heap[0]
        size -= 1
        last = heap[size]
        i = 0
        while True:  # sift the last entry down from the root
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and heap[c + 1] < heap[c]:
                c += 1
            if heap[c] >= last:
                break
            heap[i] = heap[c]
            i = c
        if size > 0:
            heap[i] = last
        d, v = top // n, top % n
        if d > out[v]:
            continue
        for k in range(into.shape[1]):
            u = into[v, k]
            if u < 0:
                break
            du = d + cost[v, k]
            if du < out[u] and not closed[u]:
                out[u] = du
                i = size  # sift up
                size += 1
                key = du * n + u
                while i > 0 and heap[(i - 1) // 2] > key:
                    heap[i] = heap[(i - 1) // 2]
                    i = (i - 1) // 2
                heap[i] = key


@numba.njit(cache=True)
def _unit_distances(goal: int, into: np.ndarray, closed: np.ndarray, out: np.ndarray) -> None:
    """Moves from every node to ``goal`` into ``out`` (breadth first along the arcs
    ``into[v, k] -> v``, ``-1`` padded, never through a ``closed`` node; unreachable nodes
    get :data:`FAR`)."""
    out[:] = FAR
    queue = np.empty(out.shape[0], np.int64)
    out[goal] = 0
    queue[0] = goal
    head, tail = 0, 1
    while head < tail:
        v = queue[head]
        head += 1
        for k in range(into.shape[1]):
            u = into[v, k]
            if u < 0:
                break
            if out[u] == FAR and not closed[u]:
                out[u] = out[v] + 1
                queue[tail] = u
                tail += 1


@numba.njit(cache=True)
def _candidates(
    i, d, config, tables, goal_row, nbrs, nbr_head, headings, turn_cost, mode, now, cand, draws, pos
):
    """Agent ``i``'s cells to try, best first, into ``cand[d]``: its own cell and its
    neighbours, shuffled, then stably sorted by distance to its goal (and, by ``mode``,
    turns and occupancy).  Returns how many and the next draw position (``-1``: ran out)."""
    u = config[i]
    row = cand[d]
    # Each entry is 8 * cell + 1 + its neighbour slot (0: the agent's own cell), so that one
    # shuffle permutes cells and slots alike.
    row[0] = 8 * u
    m = 1
    for s in range(nbrs.shape[1]):
        if nbrs[u, s] < 0:
            break
        row[m] = 8 * nbrs[u, s] + 1 + s
        m += 1
    pos = _shuffle(row, m, draws, pos)
    if pos < 0:
        return 0, -1
    keys = np.empty(5, np.int64)
    dist = tables[goal_row[i]]
    for a in range(m):
        v, slot = row[a] >> 3, (row[a] & 7) - 1
        row[a] = v
        key = np.int64(dist[v])
        if mode != 0:  # no following: an occupied cell would only turn into a wait
            occupied = 1 if now[v] != -1 and now[v] != i else 0
            if mode == 2:
                # Of equally close cells, the one faced needs no turn first.
                turn = 0 if slot < 0 else turn_cost[headings[i], nbr_head[u, slot]]
                key = key * 16 + turn * 2 + occupied
            else:
                key = key * 2 + occupied
        keys[a] = key
    for a in range(1, m):  # insertion sort: stable, as list.sort is
        v, key = row[a], keys[a]
        b = a - 1
        while b >= 0 and keys[b] > key:
            row[b + 1], keys[b + 1] = row[b], keys[b]
            b -= 1
        row[b + 1], keys[b + 1] = v, key
    return m, pos


@numba.njit(cache=True)
def _choose_all(
    config,
    order,
    fixed,
    fly_old,
    tables,
    goal_row,
    nbrs,
    nbr_head,
    headings,
    turn_cost,
    mode,
    following,
    draws,
    pos,
    now,
    nxt,
    there,
):
    """Every agent's next cell into ``there`` (PIBT with priority inheritance and
    backtracking, the stack of pushed agents kept in arrays); returns the next draw position,
    or ``-1`` when the draws ran out (then ``now`` and ``nxt`` are cleared, nothing else
    kept)."""
    n_agents = config.shape[0]
    for i in range(n_agents):
        now[config[i]] = i
        there[i] = -1
    for i in range(n_agents):
        if fixed[i]:
            there[i] = config[i]
            nxt[config[i]] = i
    for i in range(n_agents):
        if fly_old[i] != -1:
            nxt[fly_old[i]] = i  # still held until the move ends
    stack = np.empty(n_agents, np.int64)
    tried = np.empty(n_agents, np.int64)
    count = np.empty(n_agents, np.int64)
    cand = np.empty((n_agents, 5), np.int64)
    for first in order:
        if there[first] != -1:
            continue
        count[0], pos = _candidates(
            first,
            0,
            config,
            tables,
            goal_row,
            nbrs,
            nbr_head,
            headings,
            turn_cost,
            mode,
            now,
            cand,
            draws,
            pos,
        )
        if pos < 0:
            break
        stack[0], tried[0], depth = first, 0, 1
        result = (
            -1
        )  # the last popped agent's outcome: -1 none, 0 stayed for lack of a cell, 1 found
        while depth > 0:
            d = depth - 1
            i = stack[d]
            u = config[i]
            if result == 1:
                depth -= 1
                continue
            if result == 0:
                tried[d] += 1  # the child found no cell: backtrack
                result = -1
            k = tried[d]
            pushed = False
            while k < count[d]:
                v = cand[d, k]
                if nxt[v] != -1:
                    k += 1
                    continue
                j = now[v]
                if j != -1 and there[j] == u:
                    k += 1
                    continue  # a swap
                if not following and j != -1 and j != i and there[j] != -1:
                    # Its occupant has chosen already, so this could only close a cycle of waits.
                    k += 1
                    continue
                there[i] = v
                nxt[v] = i
                if j != -1 and j != i and there[j] == -1:
                    tried[d] = k
                    count[depth], pos = _candidates(
                        j,
                        depth,
                        config,
                        tables,
                        goal_row,
                        nbrs,
                        nbr_head,
                        headings,
                        turn_cost,
                        mode,
                        now,
                        cand,
                        draws,
                        pos,
                    )
                    if pos < 0:
                        break
                    stack[depth], tried[depth] = j, 0
                    depth += 1
                    pushed = True
                    break
                result = 1
                break
            if pos < 0:
                break
            if pushed:
                continue
            if result != 1:
                there[i] = u
                nxt[u] = i
                result = 0
            depth -= 1
        if pos < 0:
            break
    if pos < 0:
        for i in range(n_agents):
            now[config[i]] = -1
            if there[i] != -1:
                nxt[there[i]] = -1
            if fly_old[i] != -1:
                nxt[fly_old[i]] = -1
    return pos


@numba.njit(cache=True)
def _commit(
    config,
    goals,
    priority,
    fly_old,
    fly_left,
    nbrs,
    nbr_head,
    nbr_steps,
    headings,
    use_headings,
    following,
    now,
    nxt,
    there,
    turned_from,
    started,
):
    """The chosen cells become moves: into an occupied cell a wait (no following), in a new
    direction a turn; slow moves start and count down; priorities grow or drop."""
    n_agents = config.shape[0]
    for i in range(n_agents):
        nxt[there[i]] = -1
        if fly_old[i] != -1:
            nxt[fly_old[i]] = -1
    for i in range(n_agents):
        u, want = config[i], there[i]
        turned_from[i] = -1
        slot = -1
        if want != u:
            for s in range(nbrs.shape[1]):
                if nbrs[u, s] == want:
                    slot = s
                    break
        if not following and now[want] != -1 and now[want] != i:
            there[i] = u
        if use_headings and slot >= 0 and nbr_head[u, slot] != headings[i]:
            # A move turned into a wait still turns the agent towards it.
            turned_from[i] = headings[i]
            headings[i] = nbr_head[u, slot]
            there[i] = u
        started[i] = 0 if there[i] == u else nbr_steps[u, slot]
    for i in range(n_agents):
        now[config[i]] = -1
        if fly_old[i] != -1:
            if fly_left[i] > 1:
                fly_left[i] -= 1
            else:
                fly_old[i] = -1
        if started[i] > 1:
            fly_old[i] = config[i]
            fly_left[i] = started[i] - 1
        config[i] = there[i]
        if there[i] == goals[i]:
            priority[i] -= np.trunc(priority[i])
        else:
            priority[i] += 1.0


def solve(
    grid: GridMap,
    starts: Sequence[Cell],
    goals: Sequence[Cell],
    max_steps: int,
    following: bool = True,
    seed: int = 0,
    distances: GoalDistances | None = None,
) -> list[list[Cell]]:
    """Run PIBT until every agent is at its goal or ``max_steps`` steps have passed.

    Returns the configurations, ``[starts, after step 1, ...]``.

    Examples
    --------
    >>> g = GridMap.from_text("...\\n...", connectivity=4)
    >>> configs = solve(g, [(0, 0), (0, 2)], [(0, 2), (0, 0)], 20)
    >>> configs[-1], len(configs) - 1
    ([(0, 2), (0, 0)], 5)
    """
    pibt = Pibt(grid, starts, goals, following=following, seed=seed, distances=distances)
    configs = [[tuple(s) for s in starts]]
    while len(configs) <= max_steps and not np.array_equal(pibt.config, pibt.goals):
        configs.append(pibt.step())
    return configs
