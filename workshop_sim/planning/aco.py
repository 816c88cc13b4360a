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

Flat tables built once per call (:class:`ColonyTables`: neighbour,
edge-length, edge-id and heuristic arrays) feed the compiled iterations of
:mod:`workshop_sim.planning.aco_kernels`.  The decisions
the paper leaves open (heuristic, dead ants, the double-step rule and its guard, the initial
pheromone, the two convergence figures) are explained in ``docs/algorithms.md``.
"""

from __future__ import annotations

import functools
import inspect
import itertools
import math
import time
from dataclasses import dataclass

import networkx as nx
import numpy as np

from workshop_sim.core.grid import OFFSETS_8, Cell
from workshop_sim.core.seeding import derive_rng
from workshop_sim.planning.base import PlanResult, Weight, weight_function
from workshop_sim.planning.rho import rho_schedule as make_schedule
from workshop_sim.planning.rho import rho_values
from workshop_sim.planning.simplify import case_tables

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
    """Flat arrays describing a graph, a weight and a goal for the colony.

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
    prepared = _Colony.prepare(
        tables, start, goal, beta=beta, double_step=var.double_step, guards=guards
    )
    found = _search(
        prepared, rng, rhos, ants=ants, alpha=alpha, q=q, tau0=tau0, simplify=var.simplify
    )
    elapsed_ms = 1000.0 * (time.perf_counter() - t_start) / iterations
    stats = _stats(found.dead, found.arrived, found.double, found.history, rhos, elapsed_ms)
    if found.route is None:
        return PlanResult([], math.inf, False, var.name, found.history, stats)
    length = sum(tables.segment_length(a, b) for a, b in itertools.pairwise(found.route))
    return PlanResult(found.route, length, True, var.name, found.history, stats)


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


@dataclass(frozen=True)
class _Colony:
    """What stays fixed while one colony runs: its tables and its per-move arrays.

    A move is its flat table index ``cell * 8 + direction``; ``no_move = 8 * n``
    is the sentinel row (neighbour ``n``, edge id ``E``, length 0).  With the
    double step, ``far_flat[move]`` is the cell one further in the move's
    direction (``n`` where a jump is never allowed: off the graph, after
    reaching the goal, or away from it under the ``"closer"`` guard),
    ``far_eid[move]`` that segment and ``again[move]`` the flat index of that
    second move; ``strict`` and ``lookahead`` are the guards checked while the
    ants walk.  Without the double step these three arrays are empty.
    """

    tables: ColonyTables
    start: int
    goal: int
    cand_eta: np.ndarray
    move_len: np.ndarray
    double_step: bool
    far_flat: np.ndarray
    far_eid: np.ndarray
    again: np.ndarray
    strict: bool
    lookahead: bool

    @property
    def no_move(self) -> int:
        return 8 * self.tables.n

    @classmethod
    def prepare(
        cls,
        tables: ColonyTables,
        start: Cell,
        goal: Cell,
        *,
        beta: float,
        double_step: bool,
        guards: frozenset[str],
    ) -> _Colony:
        n, nbr = tables.n, tables.nbr
        goal_index = tables.index[goal]
        move_len = tables.elen.ravel().copy()
        move_len[8 * n :] = 0.0
        cand_eta = (tables.eta**beta)[nbr]  # eta[n] = 0 makes missing neighbours weightless
        far_flat = far_eid = again = np.empty(0, dtype=np.intp)
        if double_step:
            dirs = np.arange(8)
            nbr_flat = nbr.ravel()
            far_flat = nbr[nbr, dirs].ravel()
            far_flat[nbr_flat == goal_index] = n  # an ant that reaches the goal stops there
            if "closer" in guards:
                # Static: a jump that does not bring the ant nearer the goal is never taken.
                far_flat[tables.eta[far_flat] <= tables.eta[nbr_flat]] = n
            far_eid = tables.eid[nbr, dirs].ravel()
            again = nbr_flat * 8 + np.tile(dirs, n + 1)  # the same direction, one cell further
        return cls(
            tables,
            tables.index[start],
            goal_index,
            cand_eta,
            move_len,
            double_step,
            far_flat,
            far_eid,
            again,
            # The paper's ">=" always holds while the pheromone is uniform; "reinforced" asks
            # for evidence.  Either way the tolerance makes exactly equal sums compare equal.
            strict="reinforced" in guards,
            lookahead="lookahead" in guards,
        )


@dataclass
class _Found:
    """What one run of the colony found: the best length of each iteration, the best route
    (``None`` when no ant arrived) and the counts."""

    history: list[float]
    route: list[Cell] | None
    dead: int
    arrived: int
    double: int


def _search(
    colony: _Colony,
    rng: np.random.Generator,
    rhos: list[float],
    *,
    ants: int,
    alpha: float,
    q: float,
    tau0: float,
    simplify: bool,
) -> _Found:
    """The iterations, compiled (:func:`workshop_sim.planning.aco_kernels.run_colony`)."""
    from workshop_sim.planning import aco_kernels

    tables = colony.tables
    history, route, dead, arrived, double = aco_kernels.run_colony(
        tables.nbr, tables.nbr.ravel(), tables.eid, tables.eid.ravel(), tables.n_edges,
        tables.elen, colony.cand_eta, colony.move_len,
        colony.far_flat, colony.far_eid, colony.again, colony.start, colony.goal, ants,
        np.asarray(rhos, dtype=float), float(alpha), float(q), float(tau0), simplify,
        colony.double_step, colony.strict, colony.lookahead,
        1.0 + PHEROMONE_RTOL, 1.0 - PHEROMONE_RTOL, *_case_tables(), rng,
    )  # fmt: skip
    cells = tables.cells
    return _Found(
        history.tolist(),
        [cells[i] for i in route.tolist()] if route.size else None,
        int(dead),
        int(arrived),
        int(double),
    )


@functools.cache
def _case_tables() -> tuple[np.ndarray, np.ndarray]:
    """Algorithm 2's cases over pairs of directions of :data:`OFFSETS_8`."""
    return case_tables(OFFSETS_8)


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
