"""Fast A* on the grid graph: flat arrays, a binary heap and exact distance tables.

The networkx graph stays the model that users read and the load balancer
rewrites; :class:`GridSearch` keeps arrays that follow it:

* **cells** -- node ``i`` is ``cells[i]``, the nodes in ascending ``(row, col)``
  order, and ``index`` maps a cell back to ``i``;
* **neighbour table** -- for each node, its ``(neighbour, edge id)`` pairs in
  ascending neighbour order;
* **edge weights** -- one float per edge, read from the graph under a
  ``weight=`` and cached per *weight version* (see below);
* **distance tables** -- the exact distance from every node to one goal, from
  one backward Dijkstra (:func:`scipy.sparse.csgraph.dijkstra`), cached per
  ``(goal, weight, version)``.  Workshops have few distinct goals (stations),
  so most searches expand little more than their own route.

Weight versions
---------------
An edge attribute other than ``length`` may be rewritten at any time (the
load balancer writes ``balanced_length`` before every plan).  Whoever rewrites
one calls :func:`weights_changed`, which bumps a counter in
``graph.graph["weight_versions"]`` and may list the edges it touched, so that
the arrays are patched rather than re-read.  An attribute that has no version
(nobody announced its writes) is re-read from the graph on every query, which
is always correct; ``length`` never changes, and a callable ``weight`` is
evaluated afresh on every query.

Blocked cells are a boolean mask over the nodes (or a collection of cells),
never a ``restricted_view``: a blocked cell is never entered, and a blocked
start or goal means there is no route, as for a node missing from the graph.

Tie-breaking
------------
Routes have the same cost as :func:`networkx.astar_path` on the same weights
(to within ``1e-9``, see :data:`F_DIGITS`), but when several routes cost the
same the one returned may differ.  The heap is ordered by ``(f, h, n)``:
lowest ``f = g + h`` first, rounded down to :data:`F_DIGITS` decimals (sums of the
same lengths in another order differ in the last bits, and an 8-connected grid
has many equal-cost routes); among equal ``f`` the node with the smaller
heuristic ``h`` (the one nearer the goal, so with an exact table the search
runs straight down the route); then first pushed, first popped (``n`` counts
pushes).  Neighbours are pushed in ascending ``(row, col)`` order, and a
neighbour's parent changes only on a strictly shorter ``g``.
"""

from __future__ import annotations

import heapq
import math
import weakref
from collections import OrderedDict
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from workshop_sim.grid import Cell
from workshop_sim.planning.base import PlanResult, Weight, weight_function

#: ``graph.graph`` key holding ``attr -> (version, touched edges or None)``.
VERSIONS_KEY = "weight_versions"

#: Distance tables kept per :class:`GridSearch` (least recently used dropped first).
TABLE_CACHE_SIZE = 256

#: Decimals ``f`` is rounded to in the heap key, so that equal-cost routes summed in another
#: order tie (the route found costs at most ``10**-F_DIGITS`` more than the optimum).
F_DIGITS = 9
F_SCALE = 10.0**F_DIGITS

#: Heuristic choices of :meth:`GridSearch.astar`.
HEURISTICS = ("geometric", "exact")


def weights_changed(
    graph: nx.Graph, attr: str, edges: Iterable[tuple[Cell, Cell]] | None = None
) -> int:
    """Announce that edge attribute ``attr`` of ``graph`` was rewritten; returns its new version.

    ``edges`` lists the edges whose value changed, when the writer knows them
    (``None``: any edge may have changed).  A :class:`GridSearch` that holds
    the previous version patches just those edges.

    Examples
    --------
    >>> import networkx as nx
    >>> g = nx.Graph()
    >>> weight_version(g, "balanced_length") is None
    True
    >>> weights_changed(g, "balanced_length"), weights_changed(g, "balanced_length")
    (1, 2)
    """
    if attr == "length":
        raise ValueError("the geometric 'length' attribute is never overwritten")
    versions = graph.graph.setdefault(VERSIONS_KEY, {})
    version = versions.get(attr, (0, None))[0] + 1
    versions[attr] = (version, None if edges is None else tuple(edges))
    return version


def weight_version(graph: nx.Graph, attr: Weight) -> int | None:
    """The version of ``attr`` (0 for ``length``), or None when its writes are not announced."""
    if attr == "length":
        return 0
    if not isinstance(attr, str):
        return None
    entry = graph.graph.get(VERSIONS_KEY, {}).get(attr)
    return None if entry is None else entry[0]


@dataclass
class _Weights:
    """Edge weights under one attribute at one version, as an array and a list."""

    version: int | None
    array: np.ndarray
    values: list[float]
    ratio: float | None = None


@dataclass
class _Table:
    """Distances to one goal; the next hop down the table is derived on first use."""

    dist: np.ndarray
    values: list[float]
    next_hop: list[int] | None = None
    next_edge: list[int] | None = None
    downhill: bytes | None = None


class GridSearch:
    """Array mirror of a grid graph, with A* and cached distance-to-goal tables.

    Build it once per graph (:func:`grid_search_for` keeps one per graph).  The
    graph's nodes and edges must not change afterwards; its weights may.

    Parameters
    ----------
    graph : networkx.Graph or networkx.DiGraph
        Nodes are sortable cells; ``length`` is the geometric edge length
        (missing means 1, as in networkx).

    Attributes
    ----------
    cells : list of cells
        Node of each index, ascending.
    index : dict
        ``cell -> index``.
    n : int
        Number of nodes.
    dijkstras : int
        Distance tables computed so far (cache misses).

    Examples
    --------
    >>> from workshop_sim.grid import GridMap
    >>> g = GridMap.from_text("...\\n.#.\\n...").to_graph()
    >>> search = GridSearch(g)
    >>> r = search.astar((0, 0), (2, 2))
    >>> r.path, round(r.length, 4)
    ([(0, 0), (0, 1), (0, 2), (1, 2), (2, 2)], 4.0)
    >>> d = search.distances((2, 2))
    >>> round(float(d[search.index[(0, 0)]]), 4), float(d[search.index[(2, 2)]])
    (4.0, 0.0)
    >>> search.astar((0, 0), (2, 2), blocked={(1, 2), (2, 1)}).success
    False
    """

    def __init__(self, graph: nx.Graph) -> None:
        self.graph = graph
        self.cells: list[Cell] = sorted(graph.nodes)
        self.index: dict[Cell, int] = {c: i for i, c in enumerate(self.cells)}
        self.n = len(self.cells)
        self._edges: list[tuple[Cell, Cell]] = list(graph.edges())
        self._edge_id: dict[tuple[Cell, Cell], int] = {}
        for e, (u, v) in enumerate(self._edges):
            self._edge_id[(u, v)] = e
            if not graph.is_directed():
                self._edge_id[(v, u)] = e
        index = self.index
        adjacency: list[tuple[tuple[int, int], ...]] = []
        for a in self.cells:
            adjacency.append(tuple(sorted((index[b], self._edge_id[(a, b)]) for b in graph.adj[a])))
        self._adjacency = adjacency
        degree = max((len(p) for p in adjacency), default=0)
        # Dense (node, k) tables padded with a sentinel node n and edge E (both infinitely far).
        self._nbr = np.full((self.n, max(degree, 1)), self.n, dtype=np.intp)
        self._nbr_edge = np.full((self.n, max(degree, 1)), len(self._edges), dtype=np.intp)
        for i, pairs in enumerate(adjacency):
            for k, (j, e) in enumerate(pairs):
                self._nbr[i, k], self._nbr_edge[i, k] = j, e
        real = self._nbr < self.n
        self._tails = np.nonzero(real)[0]
        self._heads = self._nbr[real]
        self._arc_edge = self._nbr_edge[real]
        self._structure = (graph.number_of_nodes(), graph.number_of_edges())
        self._weights: dict[str, _Weights] = {}
        self._tables: OrderedDict[tuple[int, str, int], _Table] = OrderedDict()
        self.dijkstras = 0

    # -- the arrays ---------------------------------------------------------------
    def matches(self, graph: nx.Graph) -> bool:
        """Whether this index was built for ``graph`` as it is now (nodes and edges)."""
        return graph is self.graph and self._structure == (
            graph.number_of_nodes(),
            graph.number_of_edges(),
        )

    def _read(self, weight: Weight) -> np.ndarray:
        wf = weight_function(self.graph, weight)
        adj = self.graph._adj  # the raw dicts: much faster than the views
        out = np.fromiter(
            (_as_float(wf(u, v, adj[u][v])) for u, v in self._edges),
            dtype=float,
            count=len(self._edges),
        )
        _check_non_negative(out)
        return out

    def weights(self, weight: Weight = "length") -> np.ndarray:
        """Edge weights under ``weight``, one per edge id (``inf`` for a hidden edge).

        The array is shared with the cache: do not modify it.
        """
        return self._current(weight).array

    def _current(self, weight: Weight) -> _Weights:
        version = weight_version(self.graph, weight)
        if version is None:
            arr = self._read(weight)
            return _Weights(None, arr, arr.tolist())
        cached = self._weights.get(weight)  # type: ignore[arg-type]
        if cached is not None and cached.version == version:
            return cached
        touched = self.graph.graph.get(VERSIONS_KEY, {}).get(weight, (0, None))[1]
        if cached is not None and cached.version == version - 1 and touched is not None:
            adj, eid, values = self.graph._adj, self._edge_id, cached.values
            ids = [eid[u, v] for u, v in touched]
            new = [_as_float(adj[u][v].get(weight, 1)) for u, v in touched]
            _check_non_negative(new)
            for e, x in zip(ids, new, strict=True):
                values[e] = x
            cached.array[ids] = new
            fresh = _Weights(version, cached.array, values)
        else:
            arr = self._read(weight)
            fresh = _Weights(version, arr, arr.tolist())
        self._weights[weight] = fresh  # type: ignore[index]
        return fresh

    def min_ratio(self, weight: Weight) -> float:
        """Smallest ``weight / length`` over the edges (1.0 for ``length``), for scaling ``h``."""
        if weight == "length":
            return 1.0
        current = self._current(weight)
        if current.ratio is None:
            w, length = current.array, self.weights("length")
            finite = np.isfinite(w) & (length > 0)
            ratio = float(np.min(w[finite] / length[finite])) if finite.any() else 0.0
            current.ratio = max(ratio, 0.0)
        return current.ratio

    # -- distance tables ----------------------------------------------------------
    def distances(self, goal: Cell, weight: Weight = "length") -> np.ndarray:
        """Exact distance under ``weight`` from every node to ``goal`` (``inf``: no route).

        One backward Dijkstra on the whole graph (no cells blocked), cached
        per ``(goal, weight, version)``; indexed like :attr:`cells`.  With
        cells blocked the table is a lower bound, hence a consistent heuristic.
        The array is shared with the cache: do not modify it.
        """
        return self._table(goal, weight).dist

    def distance_grid(self, goal: Cell, weight: Weight = "length") -> np.ndarray:
        """:meth:`distances` as a ``(rows, cols)`` array, ``inf`` off the graph.

        Examples
        --------
        >>> from workshop_sim.grid import GridMap
        >>> s = GridSearch(GridMap.from_text("..#\\n...").to_graph())
        >>> s.distance_grid((0, 0)).round(3).tolist()
        [[0.0, 1.0, inf], [1.0, 1.414, 2.414]]
        """
        grid = self.graph.graph.get("grid")
        if grid is not None:
            rows, cols = grid.shape
        else:
            rows = 1 + max(c[0] for c in self.cells)
            cols = 1 + max(c[1] for c in self.cells)
        out = np.full((rows, cols), np.inf)
        where = np.array(self.cells, dtype=np.intp).reshape(self.n, 2)
        out[where[:, 0], where[:, 1]] = self.distances(goal, weight)
        return out

    def _table(self, goal: Cell, weight: Weight) -> _Table:
        t = self.index[goal]
        version = weight_version(self.graph, weight)
        key = None if version is None else (t, weight, version)
        if key is not None:
            hit = self._tables.get(key)  # type: ignore[arg-type]
            if hit is not None:
                self._tables.move_to_end(key)  # type: ignore[arg-type]
                return hit
        w = self.weights(weight)[self._arc_edge]
        keep = np.isfinite(w)
        # Reversed arcs (head -> tail): a Dijkstra from the goal gives distances *to* it.
        reverse = csr_matrix(
            (w[keep], (self._heads[keep], self._tails[keep])), shape=(self.n, self.n)
        )
        self.dijkstras += 1
        dist = dijkstra(reverse, directed=True, indices=t)
        entry = _Table(dist, dist.tolist())
        if key is not None:
            self._tables[key] = entry  # type: ignore[index]
            if len(self._tables) > TABLE_CACHE_SIZE:
                self._tables.popitem(last=False)
        return entry

    def _downhill(self, table: _Table, w: np.ndarray) -> _Table:
        """Fill in the table's next hops (the tie-breaking rule of the module docstring)."""
        inf = np.inf
        hx = np.append(table.dist, inf)
        wx = np.append(w, inf)
        h_nbr = hx[self._nbr]
        via = wx[self._nbr_edge] + h_nbr
        key = np.floor(via * F_SCALE)
        # Least rounded w + h, then least h; argmin keeps the first (lowest index) of equals.
        best = np.where(key == key.min(axis=1, keepdims=True), h_nbr, inf)
        k = np.argmin(best, axis=1)
        rows = np.arange(self.n)
        h_next = h_nbr[rows, k]
        dist = table.dist
        tolerance = 10.0**-F_DIGITS * np.maximum(1.0, dist)
        with np.errstate(invalid="ignore"):  # inf - inf off the goal's region
            gap = np.abs(via[rows, k] - dist)
        ok = np.isfinite(dist) & (h_next < dist) & (gap <= tolerance)
        table.next_hop = self._nbr[rows, k].tolist()
        table.next_edge = self._nbr_edge[rows, k].tolist()
        table.downhill = ok.astype(np.uint8).tobytes()
        return table

    # -- search -------------------------------------------------------------------
    def blocked_mask(self, cells: Collection[Cell]) -> bytearray:
        """A mask (one byte per node) with ``cells`` set; cells off the graph are ignored."""
        mask = bytearray(self.n)
        index = self.index
        for c in cells:
            i = index.get(c)
            if i is not None:
                mask[i] = 1
        return mask

    def astar(
        self,
        start: Cell,
        goal: Cell,
        weight: Weight = "length",
        blocked: Collection[Cell] | bytearray | np.ndarray | None = None,
        heuristic: str = "geometric",
    ) -> PlanResult:
        """Cheapest route from ``start`` to ``goal`` under ``weight``, avoiding ``blocked``.

        Parameters
        ----------
        start, goal : cell
            Nodes of the graph (otherwise the result is a failure).
        weight : str or callable, optional
            As in networkx (default ``"length"``).
        blocked : collection of cells, or mask over the nodes, optional
            Cells that may not be entered (a mask: one truthy entry per node index).
        heuristic : {"geometric", "exact"}, optional
            ``"geometric"`` (default): the distance table under ``length``,
            scaled by :meth:`min_ratio` so that it stays admissible; exact for
            ``length`` and cached per goal for ever, which suits weights
            rewritten before every plan.  ``"exact"``: the table under
            ``weight`` itself, cached per weight version, which suits weights
            that stay put over many queries.

        Returns
        -------
        PlanResult
            ``planner="astar"``; ``stats["expanded"]`` counts expanded nodes.
        """
        if heuristic not in HEURISTICS:
            raise ValueError(f"heuristic must be one of {HEURISTICS}, got {heuristic!r}")
        s = self.index.get(start)
        t = self.index.get(goal)
        if s is None or t is None:
            return PlanResult.failure("astar", expanded=0)
        if blocked is None:
            mask = bytearray(self.n)
        elif isinstance(blocked, bytearray):
            mask = blocked
        elif isinstance(blocked, np.ndarray):
            mask = bytearray((np.asarray(blocked).reshape(-1) != 0).astype(np.uint8).tobytes())
        else:
            mask = self.blocked_mask(blocked)
        if mask[s] or mask[t]:
            return PlanResult.failure("astar", expanded=0)
        current = self._current(weight)
        exact = heuristic == "exact" or weight == "length"
        table = self._table(goal, weight if exact else "length")
        found = None
        if exact:
            if table.downhill is None:
                self._downhill(table, current.array)
            # The unblocked optimum is still optimal when the mask misses it.
            found = self._descend(s, t, current.values, table, mask)
        if found is None:
            scale = 1.0 if exact else self.min_ratio(weight)
            found = self._search(
                s, t, current.values, table.values, scale, mask, table if exact else None
            )
        route, cost, expanded = found
        if route is None:
            return PlanResult.failure("astar", expanded=expanded)
        cells = self.cells
        return PlanResult(
            path=[cells[i] for i in route],
            length=cost,
            success=True,
            planner="astar",
            stats={"expanded": expanded},
        )

    def _descend(
        self, s: int, t: int, w: list[float], table: _Table, mask: bytearray
    ) -> tuple[list[int] | None, float, int] | None:
        """Follow the table's next hops to the goal; None when they do not lead there unblocked."""
        if table.values[s] == math.inf:
            return None, math.inf, 0
        nxt, edge, ok = table.next_hop, table.next_edge, table.downhill
        route = [s]
        u, g = s, 0.0
        for _ in range(self.n):
            if u == t:
                return route, g, len(route) - 1
            if not ok[u]:  # type: ignore[index]
                return None
            g += w[edge[u]]  # type: ignore[index]
            u = nxt[u]  # type: ignore[index]
            if mask[u]:
                return None
            route.append(u)
        return None

    def _search(
        self,
        s: int,
        t: int,
        w: list[float],
        h: list[float],
        scale: float,
        mask: bytearray,
        table: _Table | None,
    ) -> tuple[list[int] | None, float, int]:
        """A* proper; with an exact ``table``, it stops at the first node popped whose
        next hops lead to the goal past every blocked cell.

        That node has the least ``f`` in the open list and ``h`` is a lower
        bound, so no route costs less than ``f``; the route through it and down
        the table costs exactly ``f``.
        """
        inf = math.inf
        if h[s] == inf:
            return None, inf, 0
        adjacency = self._adjacency
        push, pop = heapq.heappush, heapq.heappop
        n = self.n
        g = [inf] * n
        parent = [-1] * n
        g[s] = 0.0
        # Blocked and expanded nodes alike are never pushed again.
        closed = bytearray(mask)
        if table is not None:
            nxt, ok = table.next_hop, table.downhill
            # Per node: 0 not known yet, 1 its next hops reach the goal unblocked, 2 they do not.
            chain = mask.translate(_DIRTY)
            chain[t] = 1
        expanded = 0
        hs = h[s] * scale
        heap = [(hs * F_SCALE // 1.0, hs, 0, s)]
        pushes = 1
        while heap:
            _f, _h, _n, u = pop(heap)
            if closed[u]:
                continue
            if u == t:
                break
            if table is not None:
                v, walked = u, []
                while not chain[v]:
                    if not ok[v]:  # type: ignore[index]
                        chain[v] = 2
                        break
                    walked.append(v)
                    v = nxt[v]  # type: ignore[index]
                state = chain[v]
                for x in walked:
                    chain[x] = state
                if state == 1:
                    return self._through(s, t, u, parent, g[u], w, table, expanded)
            closed[u] = 1
            expanded += 1
            gu = g[u]
            for v, e in adjacency[u]:
                if closed[v]:
                    continue
                hv = h[v]
                if hv == inf:
                    # No route from v to the goal even with nothing blocked.
                    continue
                gv = gu + w[e]
                if gv < g[v]:
                    g[v] = gv
                    parent[v] = u
                    hv *= scale
                    push(heap, ((gv + hv) * F_SCALE // 1.0, hv, pushes, v))
                    pushes += 1
        else:
            return None, inf, expanded
        route = [t]
        while route[-1] != s:
            route.append(parent[route[-1]])
        route.reverse()
        return route, g[t], expanded

    @staticmethod
    def _through(
        s: int,
        t: int,
        u: int,
        parent: list[int],
        g: float,
        w: list[float],
        table: _Table,
        expanded: int,
    ) -> tuple[list[int], float, int]:
        route = [u]
        while route[-1] != s:
            route.append(parent[route[-1]])
        route.reverse()
        nxt, edge = table.next_hop, table.next_edge
        while u != t:
            g += w[edge[u]]  # type: ignore[index]
            u = nxt[u]  # type: ignore[index]
            route.append(u)
        return route, g, expanded


#: Byte translation for :meth:`GridSearch._search`: a blocked node (any non-zero byte) is 2.
_DIRTY = bytes([0] + [2] * 255)


def _check_non_negative(values: Sequence[float] | np.ndarray) -> None:
    if np.any(np.asarray(values) < 0):
        raise ValueError("edge weights must be non-negative")


def _as_float(value: Any) -> float:
    # A callable weight returning None hides the edge, as in networkx.
    return math.inf if value is None else float(value)


_INDEXES: weakref.WeakKeyDictionary[nx.Graph, GridSearch] = weakref.WeakKeyDictionary()


def grid_search_for(graph: nx.Graph) -> GridSearch:
    """The :class:`GridSearch` of ``graph``, built on first use and rebuilt if its edges changed.

    Examples
    --------
    >>> from workshop_sim.grid import GridMap
    >>> g = GridMap.from_text("...").to_graph()
    >>> grid_search_for(g) is grid_search_for(g)
    True
    """
    search = _INDEXES.get(graph)
    if search is None or not search.matches(graph):
        search = _INDEXES[graph] = GridSearch(graph)
    return search


def fast_astar(
    graph: nx.Graph,
    start: Cell,
    goal: Cell,
    weight: Weight = "length",
    blocked: Collection[Cell] | None = None,
    heuristic: str = "geometric",
    **_: object,
) -> PlanResult:
    """:meth:`GridSearch.astar` on ``graph``'s cached index, with the planners' call signature.

    Examples
    --------
    >>> from workshop_sim.grid import GridMap
    >>> g = GridMap.from_text("...\\n...").to_graph()
    >>> fast_astar(g, (0, 0), (0, 2), blocked={(0, 1)}).path
    [(0, 0), (1, 1), (0, 2)]
    """
    return grid_search_for(graph).astar(start, goal, weight, blocked, heuristic)
