"""One graph as flat arrays: node ids, neighbour tables and edge ids, kept once per graph.

The networkx graph stays the model that users read and the load balancer
rewrites; :class:`GraphArrays` numbers its nodes and edges once, for every
module that works on arrays:

* **nodes** -- node ``i`` is ``cells[i]``, the nodes in ascending ``(row, col)``
  order, and ``index`` maps a cell back to ``i``;
* **edges** -- edge ``e`` is ``edges[e]``, in :func:`edge_order`: ascending by
  :func:`~workshop_sim.core.segment.segment_key`, one id per undirected segment
  (on a directed graph both arcs of a two-way segment share it), so an edge id
  is also the segment's code in the load balancer;
* **neighbour tables** -- ``nbr[i, k]`` is the ``k``-th neighbour of node ``i``
  in ascending order (a successor, on a directed graph) and ``nbr_edge[i, k]``
  the edge to it, padded with the sentinel node ``n`` and the sentinel edge
  ``size``; :attr:`GraphArrays.into` holds the predecessors, which whatever
  measures a distance *to* a goal reads.

On a directed graph (one-way lanes) the searches keep one weight per segment:
both arcs of a two-way segment must carry the same weight (:meth:`GraphArrays.read`
refuses them otherwise), and :meth:`GraphArrays.edge_data` writes both.

:func:`graph_arrays` keeps one object per graph (on the graph object, so that the
two are freed together) and builds a new one when the graph's node or edge
count changes.  The graph of a grid built as it is read
(:func:`~workshop_sim.core.grid_graph.lazy_graph`) is numbered from the grid itself
(:meth:`GraphArrays.from_grid`), so that the array search never reads it whole.
What is derived from the arrays and must live as long as they do (the array
search and its caches, the balancer's preset ranges) is kept with them by
:meth:`GraphArrays.attached`, so a graph has one cache, whichever modules read it.
"""

from __future__ import annotations

import array
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, MutableMapping, Sequence
from itertools import chain
from typing import Any, TypeVar

import networkx as nx
import numpy as np

from workshop_sim.core.grid import SQRT2, Cell, GridMap, shifted
from workshop_sim.core.grid_graph import ROW_MAJOR, touched_edges, untouched_grid
from workshop_sim.core.segment import Segment, segment_key
from workshop_sim.planning.base import Weight, weight_function
from workshop_sim.planning.speed import planning_speed, speed_factor

T = TypeVar("T")


def edge_order(graph: nx.Graph) -> list[tuple[Cell, Cell]]:
    """The edges of ``graph`` in the order that numbers them (edge ids, ``weights_changed(...,
    ids=)``): ascending by :func:`~workshop_sim.core.segment.segment_key`, smaller cell first,
    each as networkx yields it.  A directed graph has one entry per undirected segment: its
    arc from the smaller cell when there is one, else the other.

    Examples
    --------
    >>> import networkx as nx
    >>> from workshop_sim.core.grid import GridMap
    >>> edge_order(GridMap.from_text("..\\n..").to_graph())[:3]
    [((0, 0), (0, 1)), ((0, 0), (1, 0)), ((0, 0), (1, 1))]
    >>> edge_order(nx.DiGraph([((0, 1), (0, 0)), ((0, 1), (0, 2)), ((0, 2), (0, 1))]))
    [((0, 1), (0, 0)), ((0, 1), (0, 2))]
    """
    if graph.is_directed():
        arcs: dict[tuple[Cell, Cell], tuple[Cell, Cell]] = {}
        for u, v in graph.edges():
            key = segment_key(u, v)
            if key not in arcs or (u, v) == key:
                arcs[key] = (u, v)
        return [arcs[key] for key in sorted(arcs)]
    return sorted(graph.edges(), key=lambda e: segment_key(*e))


class GraphArrays:
    """The node and edge numbering of one graph, and its neighbour tables.

    Build it with :func:`graph_arrays` (one per graph).  The graph's nodes and
    edges must not change afterwards; its edge attributes may.

    Parameters
    ----------
    graph : networkx.Graph or networkx.DiGraph
        Nodes are sortable cells.

    Attributes
    ----------
    graph : networkx.Graph
    cells : list of cells
        Node of each index, ascending.
    index : dict
        ``cell -> index``.
    n : int
        Number of nodes.
    edges : list of (cell, cell)
        Edge of each id, in :func:`edge_order` (on a directed graph, one arc of
        each segment).
    edge_id : dict
        ``(u, v) -> id`` of the segment ``u``-``v``, in both orientations (on a
        directed graph also against a one-way arc, which the graph lacks).
    nbr, nbr_edge : numpy.ndarray
        ``(n, degree)`` neighbour tables (see the module docstring).
    tails, heads, arc_edge : numpy.ndarray
        Every arc ``tails[a] -> heads[a]`` (both directions of an undirected
        edge) and its edge id, in node order, then neighbour order.
    directed : bool
        Whether the graph is directed (its arcs are the allowed moves).

    Examples
    --------
    >>> import networkx as nx
    >>> from workshop_sim.core.grid import GridMap
    >>> arrays = graph_arrays(GridMap.from_text("...\\n.#.").to_graph())
    >>> arrays.cells
    [(0, 0), (0, 1), (0, 2), (1, 0), (1, 2)]
    >>> arrays.edges[:2], arrays.edge_id[(0, 1), (0, 0)]
    ([((0, 0), (0, 1)), ((0, 0), (1, 0))], 0)
    >>> arrays.nbr[1].tolist(), arrays.incident[(0, 1)]
    ([0, 2], [0, 2])

    On a directed graph the arcs of one segment share its id:

    >>> one_way = graph_arrays(nx.DiGraph([((0, 0), (0, 1)), ((0, 1), (0, 0)), ((0, 2), (0, 1))]))
    >>> one_way.edges, one_way.edge_id[(0, 1), (0, 0)], one_way.edge_id[(0, 1), (0, 2)]
    ([((0, 0), (0, 1)), ((0, 2), (0, 1))], 0, 1)
    >>> one_way.nbr[1].tolist(), one_way.into[0][1].tolist(), one_way.incident[(0, 1)]
    ([0], [0, 2], [0, 1])
    """

    def __init__(self, graph: nx.Graph) -> None:
        self.graph = graph
        self.directed = graph.is_directed()
        self._cells: list[Cell] | None = sorted(graph.nodes)
        self._index: dict[Cell, int] | None = {c: i for i, c in enumerate(self._cells)}
        self.n = len(self._cells)
        self._edges: list[tuple[Cell, Cell]] | None = edge_order(graph)
        self._edge_id: dict[tuple[Cell, Cell], int] | None = None
        self._size = len(self._edges)
        index, edge_id = self._index, self.edge_id
        adjacency = [sorted((index[b], edge_id[(a, b)]) for b in graph.adj[a]) for a in self.cells]
        width = max(1, max((len(p) for p in adjacency), default=0))
        self.nbr = np.full((self.n, width), self.n, dtype=np.intp)
        self.nbr_edge = np.full((self.n, width), self.size, dtype=np.intp)
        for i, pairs in enumerate(adjacency):
            for k, (j, e) in enumerate(pairs):
                self.nbr[i, k], self.nbr_edge[i, k] = j, e
        self._code = _cell_codes(self._cells)
        self._seg: tuple[np.ndarray, list[Cell], dict[Cell, np.ndarray]] | None = None
        rc = None if self._code is None else np.array(self._cells, dtype=np.intp)
        self._finish(rc.reshape(self.n, 2) if rc is not None else None, None)

    def _finish(self, rc: np.ndarray | None, into: tuple[np.ndarray, np.ndarray] | None) -> None:
        """The arc lists, the structure, the slot table and the empty caches, from the
        neighbour tables and ``rc`` (each node's cell as a row, None when cells are not
        integer pairs)."""
        arcs = int(np.count_nonzero(self.nbr < self.n))
        self._structure = (self.n, arcs if self.directed else self.size)
        self._rc = rc
        self._arcs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._slot_cache: np.ndarray | bool | None = False  # False: not built yet
        self._segments: list[Segment] | None = None
        self._lengths: np.ndarray | None = None
        self._factors: tuple[float, np.ndarray] | None = None
        self._data: list[dict] | None = None
        self._incident: dict[Cell, list[int]] | None = None
        self._into: tuple[np.ndarray, np.ndarray] | None = into
        self._attached: dict[Callable[[nx.Graph], Any], Any] = {}

    @classmethod
    def from_grid(cls, grid: GridMap, graph: nx.Graph) -> GraphArrays:
        """The arrays of ``graph``, the graph of ``grid`` (:func:`~workshop_sim.core.grid_graph.
        lazy_graph`), numbered from the grid's move masks without reading the graph: the same
        numbering and tables as ``GraphArrays(graph)``, in a few array passes.

        The cell list, the index and the edge list are built when first read.

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> grid = GridMap.from_text(">..\\n.#.")
        >>> lazy, eager = GraphArrays.from_grid(grid, grid.to_graph()), GraphArrays(grid.to_graph())
        >>> lazy.edges == eager.edges, lazy.nbr.tolist() == eager.nbr.tolist()
        (True, True)
        """
        self = cls.__new__(cls)
        self.graph = graph
        self.directed = grid.directed
        shape_rows, shape_cols = grid.shape
        free = np.flatnonzero(~grid.blocked)  # the nodes' flat cells, ascending
        n = self.n = len(free)
        full = np.full(shape_rows * shape_cols, -1, dtype=np.intp)
        full[free] = np.arange(n)
        rows, cols = np.divmod(free, shape_cols)
        # Node codes over the cells' bounding box, as _cell_codes gives them.
        box = full.reshape(grid.shape)
        self._code = box[: rows.max() + 1, : cols.max() + 1] if n else np.full((0, 0), -1)
        self._cells = self._index = self._edges = self._edge_id = None
        offsets = set(grid.offsets)
        masks = {o: grid.move_mask(o) for o in offsets}
        # Segments, by smaller cell then larger: node i's towards each forward offset.
        forward = [o for o in _FORWARD if o in offsets]
        exists = np.zeros((n, len(forward)), dtype=bool)
        for f, (dr, dc) in enumerate(forward):
            there = masks[(dr, dc)]
            if self.directed:  # or only the move back from the larger cell
                there = there | shifted(masks[(-dr, -dc)], dr, dc)
            exists[:, f] = there.ravel()[free]
        seg = np.cumsum(exists.ravel()).reshape(exists.shape) - 1
        seg[~exists] = -1
        self._size = int(seg.max(initial=-1)) + 1
        self._seg = (seg, forward, masks)

        def table(valid_of: Callable[[Cell], np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
            # Per node, its neighbours by an offset in ascending node order, and their edges,
            # packed to the left (each node's k-th neighbour goes to its k-th slot).
            order = [o for o in _ASCENDING if o in offsets]
            valid = [valid_of(o).ravel()[free] for o in order]
            counts = np.zeros(n, dtype=np.intp)
            for ok in valid:
                counts += ok
            width = max(1, int(counts.max(initial=0)))
            nodes = np.full((n, width), n, dtype=np.intp)
            edges = np.full((n, width), self._size, dtype=np.intp)
            slot = np.zeros(n, dtype=np.intp)
            for (dr, dc), ok in zip(order, valid, strict=True):
                at = np.flatnonzero(ok)
                j = full[free[at] + dr * shape_cols + dc]
                k = slot[at]
                nodes[at, k] = j
                if (dr, dc) in forward:
                    edges[at, k] = seg[at, forward.index((dr, dc))]
                else:
                    edges[at, k] = seg[j, forward.index((-dr, -dc))]
                slot[at] += 1
            return nodes, edges

        self.nbr, self.nbr_edge = table(lambda o: masks[o])
        into = None
        if self.directed:
            # Predecessors: the arc from the cell at offset o into the node.
            into = table(lambda o: shifted(masks[(-o[0], -o[1])], o[0], o[1]))
        self._finish(np.stack([rows, cols], axis=1), into)
        return self

    # -- numbering, built when first read on arrays numbered from a grid ----------------
    @property
    def cells(self) -> list[Cell]:
        """Node of each index, ascending."""
        if self._cells is None:
            assert self._rc is not None
            self._cells = list(zip(*(col.tolist() for col in self._rc.T), strict=True))
        return self._cells

    @property
    def index(self) -> dict[Cell, int]:
        """``cell -> index``."""
        if self._index is None:
            self._index = dict(zip(self.cells, range(self.n), strict=True))
        return self._index

    @property
    def edges(self) -> list[tuple[Cell, Cell]]:
        """Edge of each id, in :func:`edge_order`."""
        if self._edges is None:
            seg, forward, masks = self._seg
            cells = self.cells
            at, f = np.nonzero(seg >= 0)  # row-major: in id order
            rows, cols = self._rc[at, 0], self._rc[at, 1]  # type: ignore[index]
            step = np.array(forward, dtype=np.intp).reshape(-1, 2)[f]
            other = self._code[rows + step[:, 0], cols + step[:, 1]]  # type: ignore[index]
            # A directed graph's arc from the smaller cell when there is one, else the other.
            ahead = np.ones(len(at), dtype=bool)
            if self.directed:
                for k, o in enumerate(forward):
                    pick = f == k
                    ahead[pick] = masks[o][rows[pick], cols[pick]]
            self._edges = [
                (cells[a], cells[b]) if fwd else (cells[b], cells[a])
                for a, b, fwd in zip(at.tolist(), other.tolist(), ahead.tolist(), strict=True)
            ]
        return self._edges

    @property
    def edge_id(self) -> dict[tuple[Cell, Cell], int]:
        """``(u, v) -> id`` of the segment ``u``-``v``, in both orientations."""
        if self._edge_id is None:
            self._edge_id = {}
            for e, (u, v) in enumerate(self.edges):
                self._edge_id[(u, v)] = self._edge_id[(v, u)] = e
        return self._edge_id

    @property
    def size(self) -> int:
        """Number of edges."""
        return self._size

    # -- arcs and slots, built when first read ------------------------------------------
    def _arc_lists(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._arcs is None:
            real = self.nbr < self.n
            self._arcs = (np.nonzero(real)[0], self.nbr[real], self.nbr_edge[real])
        return self._arcs

    @property
    def tails(self) -> np.ndarray:
        """The tail of every arc, in node order, then neighbour order."""
        return self._arc_lists()[0]

    @property
    def heads(self) -> np.ndarray:
        """The head of every arc."""
        return self._arc_lists()[1]

    @property
    def arc_edge(self) -> np.ndarray:
        """The edge id of every arc."""
        return self._arc_lists()[2]

    @property
    def _slots(self) -> np.ndarray | None:
        if self._slot_cache is False:
            self._slot_cache = self._slot_table()
        return self._slot_cache  # type: ignore[return-value]

    def matches(self, graph: nx.Graph) -> bool:
        """Whether these arrays were built for ``graph`` as it is now (nodes and edges)."""
        return graph is self.graph and self._structure == (
            graph.number_of_nodes(),
            graph.number_of_edges(),
        )

    def attached(self, kind: Callable[[nx.Graph], T]) -> T:
        """The one ``kind(graph)`` kept with these arrays, built on first request.

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> arrays = graph_arrays(GridMap.from_text("...").to_graph())
        >>> arrays.attached(list) is arrays.attached(list)
        True
        """
        kept = self._attached.get(kind)
        if kept is None:
            kept = self._attached[kind] = kind(self.graph)
        return kept

    # -- edge attributes ----------------------------------------------------------
    def read(self, weight: Weight, ids: Sequence[int] | None = None) -> np.ndarray:
        """Edge weights under ``weight`` read from the graph, one per id (every edge, or
        those of ``ids``); ``inf`` for an edge a callable hides.  ValueError when one is
        negative.

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> arrays = graph_arrays(GridMap.from_text("..\\n..").to_graph())
        >>> arrays.read("length").round(3).tolist()
        [1.0, 1.0, 1.414, 1.414, 1.0, 1.0]
        """
        if weight == "length":
            geometric = self._grid_lengths()
            if geometric is not None:
                return geometric if ids is None else geometric[np.asarray(ids, dtype=np.intp)]
        wf = weight_function(self.graph, weight)
        adj = self.graph._adj  # the raw dicts: much faster than the views
        edges = self.edges if ids is None else [self.edges[i] for i in ids]
        out = np.fromiter(
            (_as_float(wf(u, v, adj[u][v])) for u, v in edges), dtype=float, count=len(edges)
        )
        if np.any(out < 0):
            raise ValueError("edge weights must be non-negative")
        if self.directed:
            _same_both_ways(wf, adj, edges, out)
        return out

    def _grid_lengths(self, timed: bool = True) -> np.ndarray | None:
        """Every edge's ``length`` from the grid, when these arrays were numbered from it and
        the edges read from the graph so far all hold their geometric length (then the graph
        need not be read); otherwise None.  ``timed``: also None when speed zones limit some
        edge, whose string weights are then timed (:func:`~workshop_sim.planning.base.
        weight_function`)."""
        grid = untouched_grid(self.graph)
        if grid is None or self._seg is None:
            return None
        if timed and planning_speed(self.graph) is not None:
            return None
        for (u, v), data in touched_edges(self.graph):
            if data.get("length", 1) != grid.step_length(u, v):
                return None
        seg, forward, _masks = self._seg
        diagonal = np.array([bool(dr and dc) for dr, dc in forward], dtype=bool)
        kinds = np.nonzero(seg >= 0)[1]  # the forward offset of each edge, in id order
        return np.where(diagonal[kinds], grid.cell_size * SQRT2, grid.cell_size * 1.0)

    @property
    def segments(self) -> list[Segment]:
        """:func:`~workshop_sim.core.segment.segment_key` of each edge, by id."""
        if self._segments is None:
            self._segments = [segment_key(u, v) for u, v in self.edges]
        return self._segments

    @property
    def lengths(self) -> np.ndarray:
        """The geometric ``length`` of every edge (read once: it is never rewritten), without
        the speed zones' factors.

        The array is shared: do not modify it.
        """
        if self._lengths is None:
            geometric = self._grid_lengths(timed=False)
            self._lengths = self.read(_geometric) if geometric is None else geometric
        return self._lengths

    def speed_factors(self) -> np.ndarray | None:
        """``max(1, v / limit)`` of every edge at the graph's planning speed
        (:mod:`~workshop_sim.planning.speed`), by id; None when no edge is limited.

        A writer announcing values of a string weight gives them without the factor
        (as the graph holds them); a search multiplies them by it.  Kept per planning
        speed: the limits must not change after the first call.

        Examples
        --------
        >>> g = nx.path_graph([(0, 0), (0, 1), (0, 2)])
        >>> g.edges[(0, 1), (0, 2)]["speed_limit"] = 0.5
        >>> graph_arrays(g).speed_factors() is None
        True
        >>> g.graph["speed_limits"] = True
        >>> GraphArrays(g).speed_factors().tolist()
        [1.0, 2.0]
        """
        speed = planning_speed(self.graph)
        if speed is None:
            return None
        if self._factors is None or self._factors[0] != speed:
            adj = self.graph._adj
            factors = np.fromiter(
                (speed_factor(adj[u][v], speed) for u, v in self.edges),
                dtype=float,
                count=self.size,
            )
            self._factors = (speed, factors)
        return self._factors[1]

    def edge_data(self) -> list[MutableMapping[str, Any]]:
        """The attribute dictionary of every edge (both directions of an undirected edge share
        it; on a directed graph, a mapping that writes both arcs of a two-way segment), for
        writers that rewrite many edges without looking each one up.

        Examples
        --------
        >>> g = nx.DiGraph([((0, 0), (0, 1)), ((0, 1), (0, 0))])
        >>> graph_arrays(g).edge_data()[0]["w"] = 2.0
        >>> g.edges[(0, 0), (0, 1)]["w"], g.edges[(0, 1), (0, 0)]["w"]
        (2.0, 2.0)
        """
        if self._data is None:
            adj = self.graph._adj
            self._data = [adj[u][v] for u, v in self.edges]
            if self.directed:
                # A two-way segment is two arcs with a dictionary each: write both.
                self._data = [
                    _BothArcs(data, adj[v][u]) if u in adj.get(v, ()) else data
                    for data, (u, v) in zip(self._data, self.edges, strict=True)
                ]
        return self._data

    def edge_ids(self, edges: Sequence[tuple[Cell, Cell]]) -> np.ndarray:
        """Edge id of each ``(u, v)``; KeyError for a missing edge.

        Cells that are pairs of integers are mapped with array lookups (the
        cells as integers, then a ``(node, offset)`` table of edge ids); others
        with one dictionary lookup per edge.

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> arrays = graph_arrays(GridMap.from_text("...").to_graph())
        >>> arrays.edge_ids([((0, 1), (0, 2)), ((0, 1), (0, 0))]).tolist()
        [1, 0]
        """
        count = len(edges)
        if self._slots is not None and count:
            flat = _integers(chain.from_iterable(chain.from_iterable(edges)), 4 * count)
            if flat is not None:
                r0, c0, r1, c1 = flat.reshape(count, 4).T
                code = self._code
                rows, cols = code.shape  # type: ignore[union-attr]
                inside = (np.minimum(r0, c0) >= 0) & (r0 < rows) & (c0 < cols)
                slot = (r1 - r0 + 1) * 3 + (c1 - c0 + 1)
                adjacent = (np.abs(r1 - r0) <= 1) & (np.abs(c1 - c0) <= 1)
                if inside.all() and adjacent.all():
                    ids = self._slots[code[r0, c0], slot]  # type: ignore[index]
                    if (ids >= 0).all():
                        return ids
        return np.fromiter(map(self.edge_id.__getitem__, edges), dtype=np.intp, count=count)

    # -- derived tables -------------------------------------------------------------
    @property
    def incident(self) -> dict[Cell, list[int]]:
        """``cell -> ids`` of the edges at the cell, ascending."""
        if self._incident is None:
            # A directed graph's segment may only lead into the cell.
            rows = zip(self.nbr_edge, self.into[1], strict=True) if self.directed else None
            tables = (np.concatenate(pair) for pair in rows) if rows else self.nbr_edge
            self._incident = {
                c: sorted({e for e in row.tolist() if e < self.size})
                for c, row in zip(self.cells, tables, strict=True)
            }
        return self._incident

    @property
    def into(self) -> tuple[np.ndarray, np.ndarray]:
        """Per node, the nodes with an arc into it and the edges of those arcs (the
        neighbour tables, when undirected), padded with the sentinel node ``n``."""
        if self._into is None:
            if self.directed:
                into: list[list[tuple[int, int]]] = [[] for _ in range(self.n)]
                for a, b, e in zip(
                    self.tails.tolist(), self.heads.tolist(), self.arc_edge.tolist(), strict=True
                ):
                    into[b].append((a, e))
                width = max(1, max((len(p) for p in into), default=1))
                nodes = np.full((self.n, width), self.n, dtype=np.intp)
                edges = np.full((self.n, width), self.size, dtype=np.intp)
                for b, arcs in enumerate(into):
                    for k, (a, e) in enumerate(sorted(arcs)):
                        nodes[b, k], edges[b, k] = a, e
                self._into = (nodes, edges)
            else:
                self._into = (self.nbr, self.nbr_edge)
        return self._into

    def _slot_table(self) -> np.ndarray | None:
        """``(n + 1, 9)`` edge ids by node and offset ``(dr + 1) * 3 + dc + 1`` to the
        neighbour (-1: no edge; row n for cells off the graph), when every cell is a pair of
        integers and every edge joins neighbouring cells; otherwise None."""
        if self._rc is None:
            return None
        rc = self._rc
        dr = rc[self.heads, 0] - rc[self.tails, 0]
        dc = rc[self.heads, 1] - rc[self.tails, 1]
        if (np.abs(dr) > 1).any() or (np.abs(dc) > 1).any():
            return None
        slots = np.full((self.n + 1, 9), -1, dtype=np.intp)
        # The reverse of a one-way arc names its segment too, as ``edge_id`` does.
        slots[self.heads, (1 - dr) * 3 + 1 - dc] = self.arc_edge
        slots[self.tails, (dr + 1) * 3 + dc + 1] = self.arc_edge
        return slots


class _BothArcs(MutableMapping[str, Any]):
    """The two attribute dictionaries of a two-way segment of a directed graph as one:
    reads the first, writes both (the searches keep one weight per segment)."""

    __slots__ = ("first", "second")

    def __init__(self, first: dict, second: dict) -> None:
        self.first, self.second = first, second

    def __getitem__(self, key: str) -> Any:
        return self.first[key]

    def __setitem__(self, key: str, value: Any) -> None:
        self.first[key] = self.second[key] = value

    def __delitem__(self, key: str) -> None:
        del self.first[key]
        self.second.pop(key, None)

    def __iter__(self) -> Iterator[str]:
        return iter(self.first)

    def __len__(self) -> int:
        return len(self.first)


def _same_both_ways(
    wf: Callable[[Cell, Cell, dict], Any],
    adj: Mapping[Cell, Mapping[Cell, dict]],
    edges: Sequence[tuple[Cell, Cell]],
    values: np.ndarray,
) -> None:
    """ValueError when a two-way segment's reverse arc weighs other than ``values`` says."""
    for (u, v), w in zip(edges, values.tolist(), strict=True):
        back = adj[v].get(u)
        if back is not None and _as_float(wf(v, u, back)) != w:
            raise ValueError(
                f"the arcs {u}->{v} and {v}->{u} weigh differently; "
                "the searches keep one weight per segment"
            )


def _integers(items: Iterable[Any], count: int) -> np.ndarray | None:
    """``count`` integers as an array, or None when the items are not exactly that many
    integers (``np.fromiter`` would truncate ``1.5`` and parse ``"3"``; ``array`` refuses)."""
    try:
        flat = array.array("q", items)
    except (TypeError, OverflowError):
        return None
    return np.frombuffer(flat, dtype=np.int64) if len(flat) == count else None


def _geometric(u: Cell, v: Cell, data: dict) -> float:
    # A callable weight is read as it is: the geometric length without a speed factor.
    return data.get("length", 1)


def _as_float(value: Any) -> float:
    # A callable weight returning None hides the edge, as in networkx.
    return math.inf if value is None else float(value)


def _cell_codes(cells: Sequence[Any]) -> np.ndarray | None:
    """``(rows, cols)`` array of node indices (-1 off the graph) when every cell is a pair of
    non-negative integers; otherwise None."""
    try:
        rc = np.array(cells, dtype=np.intp).reshape(len(cells), 2)
    except (TypeError, ValueError):
        return None
    if not all(type(a) is int and type(b) is int for a, b in cells) or (rc < 0).any():
        return None
    shape = rc.max(axis=0) + 1 if len(cells) else (0, 0)
    code = np.full(tuple(shape), -1, dtype=np.intp)
    code[rc[:, 0], rc[:, 1]] = np.arange(len(cells))
    return code


#: The offsets to a node's neighbours in ascending node order, and those of them to a
#: larger cell (the segments a node numbers).
_ASCENDING: tuple[Cell, ...] = ROW_MAJOR
_FORWARD: tuple[Cell, ...] = ROW_MAJOR[4:]


#: The graph object's attribute that holds its arrays.  Kept on the graph itself (not in a
#: weak-key table, whose values would hold their keys alive through ``arrays.graph``), the
#: arrays and what is attached to them are freed with the graph.
_ARRAYS_ATTR = "_workshop_sim_arrays"


def graph_arrays(graph: nx.Graph) -> GraphArrays:
    """The :class:`GraphArrays` of ``graph``, built on first use and rebuilt (with nothing
    attached) if its nodes or edges changed.

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> g = GridMap.from_text("...").to_graph()
    >>> arrays = graph_arrays(g)
    >>> g.remove_edge((0, 0), (0, 1))
    >>> graph_arrays(g) is arrays, graph_arrays(g).size, graph_arrays(g) is graph_arrays(g)
    (False, 1, True)
    """
    arrays = getattr(graph, _ARRAYS_ATTR, None)
    if arrays is None or not arrays.matches(graph):
        grid = untouched_grid(graph)
        arrays = GraphArrays(graph) if grid is None else GraphArrays.from_grid(grid, graph)
        setattr(graph, _ARRAYS_ATTR, arrays)
    return arrays
