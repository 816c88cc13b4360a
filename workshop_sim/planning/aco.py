"""Ant colony optimisation on the grid graph: one colony, five configurations.

================ ============== ============= ======================
planner          simplification double step   default rho schedule
================ ============== ============= ======================
``aco``          no             no            constant (eqs. 1-5)
``aco-simplify`` Algorithm 2    no            constant
``aco-step``     no             Algorithm 1   constant
``aco-adaptive`` no             no            falling (eq. 6)
``aco-improved`` Algorithm 2    Algorithm 1   falling (eq. 6)
================ ============== ============= ======================

The double step takes a ``step_guard``: ``"paper"`` is the literal Algorithm 1
(for reproducing the paper's tables), the default ``"reinforced"`` only jumps
along a segment with strictly more pheromone than the one just walked, which
keeps greedy ants from jumping into dead ends while the pheromone is uniform.

The colony is vectorised over the ants: flat tables built once per call
(:class:`ColonyTables`: neighbour, edge-length, edge-id and heuristic arrays)
let one numpy expression move every walking ant by one step.  The decisions
the paper leaves open (heuristic, dead ants, the double-step rule and its guard, the initial
pheromone, the two convergence figures) are explained in ``docs/algorithms.md``.
"""

from __future__ import annotations

import inspect
import itertools
import math
import time
from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from workshop_sim.core.grid import OFFSETS_8, Cell
from workshop_sim.core.seeding import derive_rng
from workshop_sim.planning.base import PlanResult, Weight, weight_function
from workshop_sim.planning.rho import rho_schedule as make_schedule
from workshop_sim.planning.rho import rho_values
from workshop_sim.planning.simplify import simplify_cells

#: Direction index of each unit offset, in the order of :data:`workshop_sim.core.grid.OFFSETS_8`.
DIRECTION: dict[Cell, int] = {off: k for k, off in enumerate(OFFSETS_8)}

#: Relative tolerance of the double step's pheromone test: segments whose pheromone is equal in
#: exact arithmetic must compare equal whatever order their deposits were summed in.
PHEROMONE_RTOL = 1e-9

#: Extra conditions for the double step's second move, combinable with ``+`` (see :func:`colony`
#: and ``docs/algorithms.md``); ``"paper"`` alone is the literal Algorithm 1.
STEP_GUARDS = ("reinforced", "lookahead", "closer")

#: Heuristic of the goal cell itself, against at most 1 for any other cell (``eta = 1 / cells``).
GOAL_ETA = 10.0


@dataclass(frozen=True)
class Variant:
    """Which of the paper's improvements a colony uses."""

    name: str
    simplify: bool
    double_step: bool
    schedule: str


VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in (
        Variant("aco", simplify=False, double_step=False, schedule="constant"),
        Variant("aco-simplify", simplify=True, double_step=False, schedule="constant"),
        Variant("aco-step", simplify=False, double_step=True, schedule="constant"),
        Variant("aco-adaptive", simplify=False, double_step=False, schedule="falling"),
        Variant("aco-improved", simplify=True, double_step=True, schedule="falling"),
    )
}


@dataclass
class ColonyTables:
    """Flat arrays describing a graph, a weight and a goal for the vectorised colony.

    With ``n`` free cells and ``E`` visible edges, row/entry ``n`` and edge id
    ``E`` are sentinels ("no neighbour"), so the stepping code needs no masks
    for missing neighbours: a sentinel cell is always "visited" and the
    sentinel edge always carries zero pheromone.

    Attributes
    ----------
    cells : list of cells
        Cell of each index ``0 .. n-1`` (sorted).
    index : dict
        Inverse of ``cells``.
    nbr : ndarray, shape (n + 1, 8)
        Neighbour index in each direction of ``OFFSETS_8``, or ``n``.
    elen : ndarray, shape (n + 1, 8)
        Edge length under the weight (``inf`` where there is no edge).
    eid : ndarray, shape (n + 1, 8)
        Undirected edge id, shared by both directions, or ``E``.
    eta : ndarray, shape (n + 1,)
        ``1 / (geometric distance to the goal in cells)``; :data:`GOAL_ETA` at the goal, 0 at ``n``.
    segments : dict
        ``(a, b) -> (edge id, length)`` for both directions of every edge.
    """

    cells: list[Cell]
    index: dict[Cell, int]
    nbr: np.ndarray
    elen: np.ndarray
    eid: np.ndarray
    eta: np.ndarray
    segments: dict[tuple[Cell, Cell], tuple[int, float]]

    @property
    def n(self) -> int:
        return len(self.cells)

    @property
    def n_edges(self) -> int:
        return int(self.eid.max())

    def segment_length(self, a: Cell, b: Cell) -> float | None:
        """Length of edge ``a``-``b`` under the weight, or ``None`` if it is not an edge."""
        entry = self.segments.get((a, b))
        return None if entry is None else entry[1]

    @classmethod
    def build(cls, graph: nx.Graph, goal: Cell, weight: Weight = "length") -> ColonyTables:
        """Tables for ``graph`` under ``weight`` with heuristic towards ``goal``.

        Edges for which a callable ``weight`` returns ``None`` are left out.

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> t = ColonyTables.build(GridMap.from_text("..\\n.#").to_graph(), (0, 1))
        >>> t.n, t.n_edges, t.nbr[t.index[(0, 0)]].tolist()
        (3, 2, [3, 1, 2, 3, 3, 3, 3, 3])
        """
        wf = weight_function(graph, weight)
        cells = sorted(graph.nodes)
        n = len(cells)
        index = {c: i for i, c in enumerate(cells)}
        nbr = np.full((n + 1, 8), n, dtype=np.intp)
        elen = np.full((n + 1, 8), np.inf)
        eid = np.full((n + 1, 8), -1, dtype=np.intp)
        segments: dict[tuple[Cell, Cell], tuple[int, float]] = {}
        n_edges = 0
        for i, a in enumerate(cells):
            for b, data in graph.adj[a].items():
                k = DIRECTION.get((b[0] - a[0], b[1] - a[1]))
                if k is None:
                    raise ValueError(f"edge {a}-{b} does not join neighbouring grid cells")
                if (b, a) in segments:
                    # Both directions share one id (one pheromone value) and one length.
                    e, w = segments[(b, a)]
                else:
                    w = wf(a, b, data)
                    if w is None:
                        continue
                    e, w = n_edges, float(w)
                    n_edges += 1
                segments[(a, b)] = (e, w)
                nbr[i, k], elen[i, k], eid[i, k] = index[b], w, e
        eid[eid < 0] = n_edges
        coords = np.array(cells, dtype=float).reshape(n, 2)
        dist = np.hypot(coords[:, 0] - goal[0], coords[:, 1] - goal[1])
        eta = np.zeros(n + 1)
        eta[:n] = np.where(dist > 0, 1.0 / np.where(dist > 0, dist, 1.0), GOAL_ETA)
        return cls(cells, index, nbr, elen, eid, eta, segments)


def _convergence(history: list[float], tol: float = 1e-9) -> tuple[int | None, int | None]:
    """(iteration the final best was first reached, last iteration the per-iteration best changed).

    Examples
    --------
    >>> _convergence([math.inf, 9.0, 8.0, 8.0, 8.5, 8.5])
    (3, 5)
    """
    best = min(history, default=math.inf)
    if not math.isfinite(best):
        return None, None
    first = next(t for t, h in enumerate(history, 1) if h <= best + tol)
    last = 1
    for t in range(2, len(history) + 1):
        a, b = history[t - 2], history[t - 1]
        if not (a == b or (math.isfinite(a) and math.isfinite(b) and abs(a - b) <= tol)):
            last = t
    return first, last


def colony(
    graph: nx.Graph,
    start: Cell,
    goal: Cell,
    variant: str | Variant = "aco-improved",
    weight: Weight = "length",
    rng: np.random.Generator | None = None,
    *,
    ants: int = 50,
    iterations: int = 140,
    alpha: float = 1.0,
    beta: float = 7.0,
    rho: float = 0.4,
    q: float = 1.0,
    rho_max: float = 0.9,
    rho_min: float = 0.1,
    rho_schedule: str | None = None,
    tau0: float = 1.0,
    step_guard: str = "reinforced",
) -> PlanResult:
    """Run the ant colony configured as ``variant`` from ``start`` to ``goal``.

    Each iteration sends ``ants`` ants from ``start``.  An ant picks among the
    unvisited neighbours with probability proportional to
    ``tau**alpha * eta**beta`` (eq. 1), where ``tau`` is the pheromone on the
    segment and ``eta`` is 1 / the geometric distance from the candidate to the
    goal.  An ant with no unvisited neighbour dies and deposits nothing.  With
    the double step (Algorithm 1) an ant that has just moved in direction ``d``
    moves once more in ``d`` if that segment is an edge, its far cell is
    unvisited and its pheromone is not below that of the segment just walked
    (``step_guard="paper"``); by default it must be strictly above
    (``"reinforced"``), see ``step_guard``.
    With simplification (Algorithm 2, to a fixpoint) every arrived ant's route
    is simplified before its length ``L`` is taken.  The iteration closes with
    ``tau = (1 - rho_t) * tau + sum(Q / L)`` over the arrived ants' segments
    (eqs. 3-5).

    Parameters
    ----------
    graph : networkx.Graph
        Grid graph (nodes ``(row, col)``, edges between neighbouring cells only;
        the corner rule is whatever the graph's edges encode).
    start, goal : cell
        End points.
    variant : str or Variant
        One of :data:`VARIANTS`.
    weight : str or callable
        Segment length used for route lengths and deposits ``Q / L``; the
        heuristic ``eta`` stays geometric.
    rng : numpy.random.Generator, optional
        Randomness; ``derive_rng(0, "aco")`` when omitted.
    ants, iterations, alpha, beta, rho, q, rho_max, rho_min
        The paper's parameters (defaults 50, 140, 1, 7, 0.4, 1, 0.9, 0.1).
    rho_schedule : {"constant", "falling", "literal", "rising"}, optional
        Overrides the variant's schedule (see :mod:`workshop_sim.planning.rho`).
    tau0 : float
        Initial pheromone on every segment (default 1).
    step_guard : str
        Safeguard of the double step's second move: ``"paper"`` (the literal
        Algorithm 1; use it to reproduce the paper's tables) or one or more of
        these joined by ``+``: ``"reinforced"`` (default) needs the far segment
        to carry strictly more pheromone than the one just walked, so uniform
        pheromone (no evidence yet) never triggers a jump; ``"lookahead"`` needs
        the far cell to be the goal or to have an unvisited neighbour;
        ``"closer"`` needs the far cell to be nearer the goal (larger ``eta``)
        than the middle cell.  Variants without the double step ignore it.

    Returns
    -------
    PlanResult
        ``path`` is the best route over the whole run (simplified for the
        simplifying variants), ``history`` the best length of each iteration
        (``inf`` when no ant arrived), ``stats`` holds ``dead_ants``,
        ``ants_arrived``, ``double_steps``, ``convergence_iteration_first_best``,
        ``convergence_iteration_last_change`` (1-based), ``rho_history`` and
        ``ms_per_iteration`` (a wall-clock timing, so not reproducible).

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> g = GridMap.from_text("....\\n.##.\\n....").to_graph()
    >>> r = colony(g, (0, 0), (2, 3), "aco-improved", ants=10, iterations=5)
    >>> r.success, r.path[0], r.path[-1], round(r.length, 4)
    (True, (0, 0), (2, 3), 5.0)
    """
    var = VARIANTS[variant] if isinstance(variant, str) else variant
    if ants < 1 or iterations < 1:
        raise ValueError(f"ants and iterations must be at least 1, got {ants} and {iterations}")
    if not tau0 > 0:
        raise ValueError(f"tau0 must be positive, got {tau0}")
    guards = _step_guards(step_guard)
    schedule = make_schedule(
        rho_schedule or var.schedule, rho=rho, rho_max=rho_max, rho_min=rho_min
    )
    rhos = rho_values(schedule, iterations)
    if start not in graph or goal not in graph:
        return PlanResult([], math.inf, False, var.name, [], _stats(0, 0, 0, [], rhos, 0.0))
    if start == goal:
        return PlanResult(
            [start], 0.0, True, var.name, [0.0] * iterations,
            _stats(0, ants * iterations, 0, [0.0] * iterations, rhos, 0.0),
        )  # fmt: skip
    rng = derive_rng(0, "aco") if rng is None else rng
    tables = ColonyTables.build(graph, goal, weight)
    t_start = time.perf_counter()
    arrays = _AntArrays.build(
        tables, start, goal, ants=ants, beta=beta, double_step=var.double_step, guards=guards
    )
    tally = _run(arrays, rng, rhos, alpha=alpha, q=q, tau0=tau0, simplify=var.simplify)
    elapsed_ms = 1000.0 * (time.perf_counter() - t_start) / iterations
    history, best_path = tally.history, tally.best_route
    stats = _stats(tally.dead, tally.arrived, tally.double, history, rhos, elapsed_ms)
    if best_path is None:
        return PlanResult([], math.inf, False, var.name, history, stats)
    length = sum(tables.segment_length(a, b) for a, b in itertools.pairwise(best_path))
    return PlanResult(best_path, length, True, var.name, history, stats)


#: The colony's keyword defaults: the paper's parameters (Section IV.B, eq. 6) plus tau0.
PAPER_PARAMETERS: dict[str, float | int] = {
    name: p.default
    for name, p in inspect.signature(colony).parameters.items()
    if p.kind is inspect.Parameter.KEYWORD_ONLY and name not in ("rho_schedule", "step_guard")
}


def _step_guards(step_guard: str) -> frozenset[str]:
    """The set of guards named by ``step_guard`` (empty for ``"paper"``).

    Examples
    --------
    >>> sorted(_step_guards("closer+lookahead")), _step_guards("paper")
    (['closer', 'lookahead'], frozenset())
    """
    parts = frozenset(step_guard.split("+"))
    if step_guard != "paper" and not parts <= set(STEP_GUARDS):
        raise ValueError(
            f"step_guard must be 'paper' or a '+'-joined combination of {', '.join(STEP_GUARDS)}, "
            f"got {step_guard!r}"
        )
    return frozenset() if step_guard == "paper" else parts


def _stats(dead, arrived, double, history, rhos, ms) -> dict[str, object]:
    first, last = _convergence(history)
    return {
        "dead_ants": int(dead),
        "ants_arrived": int(arrived),
        "double_steps": int(double),
        "convergence_iteration_first_best": first,
        "convergence_iteration_last_change": last,
        "rho_history": list(rhos),
        "ms_per_iteration": ms,
    }


@dataclass
class _Tally:
    """What one run of the colony has found so far, and its counts."""

    history: list[float] = field(default_factory=list)
    best_len: float = math.inf
    best_route: list[Cell] | None = None
    dead: int = 0
    arrived: int = 0
    double: int = 0


@dataclass
class _AntArrays:
    """The flat arrays one run of the colony steps its ants on, built once per run.

    Ant ``a`` owns the slice ``a * (n + 1) .. a * (n + 1) + n`` of the flat
    ``free`` array (its tabu list; the sentinel cell ``n`` is never free), so
    every per-ant lookup is a single ``take`` on a flat array.  A move is
    recorded as its flat table index ``cell * 8 + direction``: column ``a`` of
    ``moves`` lists ant ``a``'s moves (one row per step, two with the double
    step), and unused entries hold ``no_move``, the sentinel row, whose
    neighbour is ``n``, edge id ``E`` and length 0.  The walked cells, edge ids
    and lengths are then single array lookups after the iteration.

    With the double step, ``far_flat[cell * 8 + k]`` is the cell one further
    in direction ``k`` after the move ``cell -> nbr[cell, k]`` (``n`` where a
    jump is never allowed), ``far_eid`` its segment and ``again`` the flat
    index of that second move.
    """

    tables: ColonyTables
    start: int
    goal: int
    nbr_flat: np.ndarray
    eid_flat: np.ndarray
    move_len: np.ndarray
    cand_eta: np.ndarray
    free: np.ndarray
    moves: np.ndarray
    first_slot: np.ndarray
    double_step: bool = False
    far_flat: np.ndarray | None = None
    far_eid: np.ndarray | None = None
    again: np.ndarray | None = None
    lookahead: bool = False
    strict: bool = False
    rows_used: int = 0
    routes: dict[bytes, tuple[float, np.ndarray, list[Cell]]] = field(default_factory=dict)

    @property
    def no_move(self) -> int:
        return 8 * self.tables.n

    @classmethod
    def build(
        cls,
        tables: ColonyTables,
        start: Cell,
        goal: Cell,
        *,
        ants: int,
        beta: float,
        double_step: bool,
        guards: frozenset[str],
    ) -> _AntArrays:
        n, nbr = tables.n, tables.nbr
        move_len = tables.elen.ravel().copy()
        move_len[8 * n :] = 0.0
        stride = n + 1
        out = cls(
            tables,
            tables.index[start],
            tables.index[goal],
            nbr.ravel(),
            tables.eid.ravel(),
            move_len,
            (tables.eta**beta)[nbr],  # eta[n] = 0 makes missing neighbours weightless
            free=np.empty(ants * stride, dtype=bool),
            moves=np.full((2 * n + 2, ants), 8 * n, dtype=np.intp),
            first_slot=np.arange(ants) * stride,
        )
        if double_step:
            out._prepare_double_step(guards)
        return out

    def _prepare_double_step(self, guards: frozenset[str]) -> None:
        tables, n = self.tables, self.tables.n
        nbr, nbr_flat = tables.nbr, self.nbr_flat
        dirs = np.arange(8)
        far_flat = nbr[nbr, dirs].ravel()
        far_flat[nbr_flat == self.goal] = n  # an ant that reaches the goal stops there
        if "closer" in guards:
            # Static: a jump that does not bring the ant nearer the goal is never taken.
            far_flat[tables.eta[far_flat] <= tables.eta[nbr_flat]] = n
        self.double_step = True
        self.far_flat = far_flat
        self.far_eid = tables.eid[nbr, dirs].ravel()
        self.again = nbr_flat * 8 + np.tile(dirs, n + 1)  # the same direction, one cell further
        self.lookahead = "lookahead" in guards
        # The paper's ">=" always holds while the pheromone is uniform; "reinforced" asks for
        # evidence. Either way the tolerance makes exactly equal sums compare equal.
        self.strict = "reinforced" in guards

    def weights(self, tau: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray | None]:
        """This iteration's ``tau**alpha * eta**beta`` per move and, with the double step, the
        far cell each move may jump on to (``n`` where the pheromone test fails)."""
        # Pheromone only changes between iterations, so fold it into one table per iteration.
        weight = tau[self.tables.eid]
        if alpha != 1.0:
            weight **= alpha
        weight *= self.cand_eta
        if not self.double_step:
            return weight, None
        far, walked = tau[self.far_eid], tau[self.eid_flat]
        if self.strict:
            passes = far > walked * (1.0 + PHEROMONE_RTOL)
        else:
            passes = far >= walked * (1.0 - PHEROMONE_RTOL)
        return weight, np.where(passes, self.far_flat, self.tables.n)


def _walk(
    arr: _AntArrays,
    weight: np.ndarray,
    jump: np.ndarray | None,
    rng: np.random.Generator,
    tally: _Tally,
) -> np.ndarray:
    """Send every ant out once; the ants that arrived, in order (their moves are in ``arr``)."""
    n, nbr, nbr_flat, goal = arr.tables.n, arr.tables.nbr, arr.nbr_flat, arr.goal
    free, moves = arr.free, arr.moves
    free.fill(True)
    free[arr.first_slot + n] = False
    free[arr.first_slot + arr.start] = False
    moves[: arr.rows_used] = arr.no_move
    ants = arr.first_slot.size
    act, slot, here = np.arange(ants), arr.first_slot, np.full(ants, arr.start)
    arrived: list[np.ndarray] = []
    row = 0
    while act.size:
        w = weight.take(here, axis=0)
        w *= free.take(slot[:, None] + nbr.take(here, axis=0))
        cum = w.cumsum(axis=1)
        total = cum[:, -1]
        if not total.all():
            live = total > 0.0
            tally.dead += act.size - int(np.count_nonzero(live))
            act, slot, here, cum, total = (
                act[live], slot[live], here[live], cum[live], total[live]
            )  # fmt: skip
            if not act.size:
                break
        # u < total, so the first slot with cum > u exists and has a positive weight.
        u = rng.random(act.size)
        u *= total
        flat = here * 8
        flat += (cum > u[:, None]).argmax(axis=1)
        nxt = nbr_flat.take(flat)
        free[slot + nxt] = False
        moves[row, act] = flat
        if jump is not None:
            nxt = _double_step(arr, jump, flat, act, slot, nxt, row + 1, tally)
            row += 2
        else:
            row += 1
        here = nxt
        if goal in nxt:
            done = nxt == goal
            arrived.append(act[done])
            keep = ~done
            act, slot, here = act[keep], slot[keep], here[keep]
    arr.rows_used = row
    return np.sort(np.concatenate(arrived)) if arrived else np.arange(ants)[:0]


def _double_step(
    arr: _AntArrays,
    jump: np.ndarray,
    flat: np.ndarray,
    act: np.ndarray,
    slot: np.ndarray,
    nxt: np.ndarray,
    row: int,
    tally: _Tally,
) -> np.ndarray:
    """Algorithm 1's second move, for the ants whose jump is allowed; where each ant now is."""
    free = arr.free
    far = jump.take(flat)
    ok = free.take(slot + far)
    if arr.lookahead and ok.any():
        # The middle cell is already taken, so a free neighbour of the far cell is
        # a way on; the goal needs none.  Only ants that passed the test are checked.
        idx = np.flatnonzero(ok)
        f = far[idx]
        onward = free.take(slot[idx, None] + arr.tables.nbr.take(f, axis=0)).any(axis=1)
        ok[idx] = onward | (f == arr.goal)
    if ok.any():
        twice, far_ok = act[ok], far[ok]
        free[slot[ok] + far_ok] = False
        arr.moves[row, twice] = arr.again.take(flat[ok])
        nxt = np.where(ok, far, nxt)
        tally.double += twice.size
    return nxt


def _walked_deposits(
    arr: _AntArrays, walked: np.ndarray, q: float, tally: _Tally
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lengths, edge ids, deposits) of the walked routes, as walked; updates the best."""
    # The walked routes are the deposited ones: no Python per ant at all.
    lengths = arr.move_len[walked].sum(axis=0)
    edge_ids = arr.eid_flat[walked]  # no_move gives edge id E: tau[E] is reset after deposits
    best = int(lengths.argmin())
    if lengths[best] < tally.best_len:
        tally.best_len = float(lengths[best])
        tally.best_route = _cells(arr.tables, arr.start, walked[:, best], arr.no_move)
    deposit = np.broadcast_to(q / np.maximum(lengths, 1e-12), edge_ids.shape)
    return lengths, edge_ids, deposit


def _simplified_deposits(
    arr: _AntArrays, walked: np.ndarray, q: float, tally: _Tally
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lengths, edge ids, deposits) of the walked routes once simplified; updates the best."""
    # Many ants walk the same route: group them, then simplify each new route once.
    walked = np.ascontiguousarray(walked.T)
    size = walked.shape[1] * walked.itemsize
    flat_bytes = walked.tobytes()
    ants_on: dict[bytes, int] = {}
    for i in range(0, len(flat_bytes), size):
        key = flat_bytes[i : i + size]
        ants_on[key] = ants_on.get(key, 0) + 1
    lengths, edge_ids, deposit = [], [], []
    for key, count in ants_on.items():
        route = arr.routes.get(key)
        if route is None:
            column = np.frombuffer(key, dtype=walked.dtype)
            cells = simplify_cells(
                _cells(arr.tables, arr.start, column, arr.no_move), arr.tables.segment_length
            )
            route = arr.routes[key] = _measured(arr.tables, cells)
        if route[0] < tally.best_len:
            tally.best_len, tally.best_route = route[0], route[2]
        lengths.append(route[0])
        edge_ids.append(route[1])
        deposit.append(np.full(route[1].size, count * q / max(route[0], 1e-12)))
    return np.array(lengths), np.concatenate(edge_ids), np.concatenate(deposit)


def _run(
    arr: _AntArrays,
    rng: np.random.Generator,
    rhos: list[float],
    *,
    alpha: float,
    q: float,
    tau0: float,
    simplify: bool,
) -> _Tally:
    """The iterations: walk the ants, then evaporate and deposit (eqs. 3-5)."""
    n_edges = arr.tables.n_edges
    tau = np.full(n_edges + 1, float(tau0))
    tau[n_edges] = 0.0
    deposits = _simplified_deposits if simplify else _walked_deposits
    tally = _Tally()
    for rho in rhos:
        weight, jump = arr.weights(tau, alpha)
        done_ants = _walk(arr, weight, jump, rng, tally)
        tally.arrived += done_ants.size
        if not done_ants.size:
            # No arrival, no update: evaporating anyway would wear the initial pheromone
            # down until the first route found dwarfed everything else.
            tally.history.append(math.inf)
            continue
        lengths, edge_ids, deposit = deposits(arr, arr.moves[: arr.rows_used, done_ants], q, tally)
        tally.history.append(float(lengths.min()))
        # Eqs. 3-5: evaporation, then Q / L on every segment of every arrived ant's route.
        tau *= 1.0 - rho
        tau += np.bincount(edge_ids.ravel(), weights=deposit.ravel(), minlength=n_edges + 1)
        tau[n_edges] = 0.0
    return tally


def _measured(tables: ColonyTables, cells: list[Cell]) -> tuple[float, np.ndarray, list[Cell]]:
    """(length under the weight, edge ids, cells) of a route."""
    segs = [tables.segments[ab] for ab in itertools.pairwise(cells)]
    return sum(w for _, w in segs), np.array([e for e, _ in segs], dtype=np.intp), cells


def _cells(tables: ColonyTables, start: int, moves: np.ndarray, no_move: int) -> list[Cell]:
    """The cells of the route that leaves cell index ``start`` with ``moves``."""
    reached = tables.nbr.ravel()[moves[moves != no_move]]
    return [tables.cells[start], *(tables.cells[i] for i in reached.tolist())]


def _variant_function(name: str):
    def planner(
        graph: nx.Graph,
        start: Cell,
        goal: Cell,
        weight: Weight = "length",
        rng: np.random.Generator | None = None,
        **params: object,
    ) -> PlanResult:
        return colony(graph, start, goal, name, weight=weight, rng=rng, **params)

    v = VARIANTS[name]
    parts = [p for p, on in (("simplification", v.simplify), ("double step", v.double_step)) if on]
    planner.__name__ = planner.__qualname__ = name.replace("-", "_")
    planner.__doc__ = (
        f"The ``{name}`` planner: :func:`colony` with "
        f"{' and '.join(parts) or 'neither simplification nor double step'} and the "
        f"{v.schedule} rho schedule by default.\n\n"
        "    Takes the same parameters as :func:`colony` (except ``variant``)."
    )
    return planner


aco = _variant_function("aco")
aco_simplify = _variant_function("aco-simplify")
aco_step = _variant_function("aco-step")
aco_adaptive = _variant_function("aco-adaptive")
aco_improved = _variant_function("aco-improved")
