"""A grid's road network as a networkx graph whose nodes and edges are built when read.

:meth:`GridMap.to_graph <workshop_sim.core.grid.GridMap.to_graph>` builds every node
and edge at once: on a 1000 x 1000 map that is a million nodes, four million
edges, about a minute and some gigabytes, although a run with two AGVs reads
the neighbours of a few thousand cells.  :func:`lazy_graph` returns the same
graph (the same nodes, edges, attributes and iteration orders) whose adjacency
is derived from the grid cell by cell as it is read, and kept once read, so that
what is written to an edge stays.  The array search numbers such a graph from
the grid itself (:meth:`GraphArrays.from_grid
<workshop_sim.planning.graph_arrays.GraphArrays.from_grid>`), without reading it.

Any change to the nodes or edges (``add_edge``, ``remove_node``, ...) first
builds the whole graph, which is then an ordinary networkx graph.

Examples
--------
>>> from workshop_sim.core.grid import GridMap
>>> g = lazy_graph(GridMap.from_text("..\\n.#"))
>>> list(g.nodes), g.number_of_edges(), list(g.neighbors((0, 0)))
([(0, 0), (0, 1), (1, 0)], 2, [(0, 1), (1, 0)])
>>> untouched_grid(g) is not None, [(e, d) for e, d in touched_edges(g)]
(True, [(((0, 0), (0, 1)), {'length': 1.0}), (((0, 0), (1, 0)), {'length': 1.0})])
>>> g.remove_edge((0, 0), (0, 1))
>>> untouched_grid(g) is None, g.number_of_edges(), type(g._adj) is dict
(True, 1, True)
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any

import networkx as nx
import numpy as np

from workshop_sim.core.cell import Cell

if TYPE_CHECKING:
    from workshop_sim.core.grid import GridMap

#: Neighbour order of a node of the undirected graph :meth:`GridMap.to_graph` builds:
#: its edges are added cell by cell in row-major order, each cell's towards
#: (0, 1), (1, 0), (1, 1), (1, -1); so a cell first meets the neighbours before it
#: (in the order of those neighbours), then its own.
UNDIRECTED_ORDER: tuple[Cell, ...] = (
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, -1),
    (0, 1),
    (1, 0),
    (1, 1),
    (1, -1),
)

#: Predecessor order of a node of the directed graph: the arcs are added cell by cell in
#: row-major order, so a node's predecessors come in row-major order.
ROW_MAJOR: tuple[Cell, ...] = (
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, -1),
    (0, 1),
    (1, -1),
    (1, 0),
    (1, 1),
)


class _FreeCellKeys(Mapping[Cell, dict]):
    """A mapping keyed by a grid's free cells, row-major; subclasses say what each holds."""

    grid: GridMap
    count: int

    def __contains__(self, cell: object) -> bool:
        return _free(self.grid, cell)

    def __iter__(self) -> Iterator[Cell]:
        return iter(_free_cells(self.grid))

    def __len__(self) -> int:
        return self.count


class _Nodes(_FreeCellKeys):
    """The free cells of a grid, row-major, each with an attribute dict made on first read."""

    def __init__(self, grid: GridMap) -> None:
        self.grid = grid
        self.attrs: dict[Cell, dict] = {}
        self.count = int(np.count_nonzero(~grid.blocked))

    def __getitem__(self, cell: Cell) -> dict:
        attrs = self.attrs.get(cell)
        if attrs is None:
            if not _free(self.grid, cell):
                raise KeyError(cell)
            attrs = self.attrs[_cell(cell)] = {}
        return attrs


class _Adjacency(_FreeCellKeys):
    """Per free cell, its neighbours (successors, or predecessors when ``backward``) in
    the order the eager graph holds them, each with its edge's attribute dict."""

    def __init__(
        self,
        grid: GridMap,
        order: tuple[Cell, ...],
        data: dict[tuple[Cell, Cell], dict],
        backward: bool = False,
    ) -> None:
        self.grid = grid
        self.order = [o for o in order if o in grid.offsets]
        self.data = data  # shared by both orientations of an edge (both adjacencies)
        self.backward = backward
        self.rows: dict[Cell, dict] = {}
        self.count = int(np.count_nonzero(~grid.blocked))

    def __getitem__(self, cell: Cell) -> dict:
        row = self.rows.get(cell)
        if row is None:
            if not _free(self.grid, cell):
                raise KeyError(cell)
            row = self.rows[_cell(cell)] = self._row(_cell(cell))
        return row

    def _row(self, u: Cell) -> dict:
        grid, data, directed = self.grid, self.data, self.grid.directed
        row = {}
        for dr, dc in self.order:
            v = (u[0] + dr, u[1] + dc)
            a, b = (v, u) if self.backward else (u, v)
            if not grid.step_allowed(a, b):
                continue
            # Undirected: one dict per segment (smaller cell first); directed: one per arc.
            key = (a, b) if directed or a < b else (b, a)
            attrs = data.get(key)
            if attrs is None:
                attrs = data[key] = {"length": grid.step_length(a, b)}
            row[v] = attrs
        return row


class _Lazy:
    """What the lazy undirected and directed graphs share: the grid, the edge count and
    building everything before a change of structure."""

    _grid: GridMap | None = None
    _data: dict[tuple[Cell, Cell], dict]
    _edge_count: int = 0

    def _start(self, grid: GridMap) -> None:
        self._grid = grid
        self._data = {}
        self._edge_count = _edge_count(grid)
        if grid.directed:  # the attributes in to_graph's order
            self.graph["directed_rules"] = True  # type: ignore[attr-defined]
        self.graph.update(  # type: ignore[attr-defined]
            cell_size=grid.cell_size,
            connectivity=grid.connectivity,
            corner_cutting=grid.corner_cutting,
            grid=grid,
        )
        self._node = _Nodes(grid)

    def _build(self) -> None:
        """Build every node and edge into ordinary dicts (those read so far are kept)."""
        if self._grid is None:
            return
        self._grid = None
        nodes: _Nodes = self._node  # type: ignore[has-type]
        self._node = {c: nodes[c] for c in nodes}
        for name in ("_adj", "_pred"):
            lazy = self.__dict__.get(name)
            if isinstance(lazy, _Adjacency):
                setattr(self, name, {c: lazy[c] for c in lazy})
        if "_pred" in self.__dict__:
            self._succ = self._adj  # type: ignore[attr-defined]
        nx._clear_cache(self)

    def number_of_edges(self, u: Any = None, v: Any = None) -> int:
        if u is None and self._grid is not None:
            return self._edge_count
        return super().number_of_edges(u, v)  # type: ignore[misc]

    def size(self, weight: Any = None) -> Any:
        if weight is None and self._grid is not None:
            return self._edge_count
        return super().size(weight)  # type: ignore[misc]


def _changing(base: type, name: str) -> Any:
    change = getattr(base, name)

    def method(self: Any, *args: Any, **kwargs: Any) -> Any:
        self._build()
        return change(self, *args, **kwargs)

    method.__name__ = name
    return method


_CHANGES = (
    "add_node",
    "add_nodes_from",
    "remove_node",
    "remove_nodes_from",
    "add_edge",
    "add_edges_from",
    "add_weighted_edges_from",
    "remove_edge",
    "remove_edges_from",
    "update",
    "clear",
    "clear_edges",
)


class LazyGridGraph(_Lazy, nx.Graph):
    """:meth:`GridMap.to_graph <workshop_sim.core.grid.GridMap.to_graph>` of a grid without
    one-way cells, built as it is read (:func:`lazy_graph`).  Without a grid, an
    ordinary graph (what networkx's copies and views construct)."""

    def __init__(self, incoming_graph_data: Any = None, grid: GridMap | None = None, **attr: Any):
        super().__init__(incoming_graph_data, **attr)
        if grid is not None:
            self._start(grid)
            self._adj = _Adjacency(grid, UNDIRECTED_ORDER, self._data)


class LazyGridDiGraph(_Lazy, nx.DiGraph):
    """The directed graph of a grid with one-way cells, built as it is read."""

    def __init__(self, incoming_graph_data: Any = None, grid: GridMap | None = None, **attr: Any):
        super().__init__(incoming_graph_data, **attr)
        if grid is not None:
            self._start(grid)
            # Successors in the grid's offset order (to_graph adds each cell's arcs so).
            self._adj = _Adjacency(grid, grid.offsets, self._data)
            self._succ = self._adj
            self._pred = _Adjacency(grid, ROW_MAJOR, self._data, backward=True)


for _cls, _base in ((LazyGridGraph, nx.Graph), (LazyGridDiGraph, nx.DiGraph)):
    for _name in _CHANGES:
        setattr(_cls, _name, _changing(_base, _name))


def lazy_graph(grid: GridMap) -> nx.Graph:
    """``grid.to_graph()`` built as it is read: a :class:`LazyGridGraph`, or a
    :class:`LazyGridDiGraph` when the grid has one-way cells.

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> grid = GridMap.from_text(">.\\n..")
    >>> eager, lazy = grid.to_graph(), lazy_graph(grid)
    >>> list(lazy.edges(data=True)) == list(eager.edges(data=True)), lazy.graph == eager.graph
    (True, True)
    """
    return LazyGridDiGraph(grid=grid) if grid.directed else LazyGridGraph(grid=grid)


def untouched_grid(graph: Any) -> GridMap | None:
    """The grid of a lazy graph whose nodes and edges are still the grid's, else None."""
    return graph._grid if isinstance(graph, _Lazy) else None


def touched_edges(graph: Any) -> Iterator[tuple[tuple[Cell, Cell], dict]]:
    """The edges of an untouched lazy graph whose attribute dicts were handed out (the
    others hold their geometric ``length`` alone): ``((u, v), attrs)``, ``u < v`` on an
    undirected graph, each arc on a directed one."""
    return iter(graph._data.items())


def _cell(cell: Any) -> Cell:
    return (int(cell[0]), int(cell[1]))


def _free(grid: GridMap, cell: object) -> bool:
    """Whether ``cell`` is a node: a free cell given as a pair of integers (a float equal
    to one is one, as dict keys go)."""
    if not isinstance(cell, tuple):
        return False
    try:
        r, c = cell  # type: ignore[misc]
        if r != int(r) or c != int(c):
            return False
        return grid.is_free((int(r), int(c)))
    except (TypeError, ValueError, OverflowError):
        return False


def _free_cells(grid: GridMap) -> Iterator[Cell]:
    rows, cols = np.nonzero(~grid.blocked)
    return zip(rows.tolist(), cols.tolist(), strict=True)


def _edge_count(grid: GridMap) -> int:
    """Edges of ``grid.to_graph()``: each undirected move once, or each allowed arc."""
    if grid.directed:
        return sum(int(np.count_nonzero(grid.move_mask(o))) for o in grid.offsets)
    half = ((0, 1), (1, 0), (1, 1), (1, -1)) if grid.connectivity == 8 else ((0, 1), (1, 0))
    return sum(int(np.count_nonzero(grid.move_mask(o))) for o in half)
