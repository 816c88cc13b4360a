"""Exact shortest-path distances to goal cells: the one wrapper of the distance tables.

PIBT's guidance, the lower bounds, SIPP's heuristic and ``mapf`` all read
:class:`GoalDistances`.  Its tables come from the array search of the graph
(:meth:`~workshop_sim.planning.grid_search.GridSearch.distances`): one backward
Dijkstra per goal and weight, ignoring other AGVs: along the arcs' reverse on a
graph with one-way lanes, and in time-equivalent metres where speed zones limit
the moves (:mod:`~workshop_sim.planning.speed`).  Node ``i`` is ``cells[i]``,
the free cells in ascending ``(row, col)`` order.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import networkx as nx
import numpy as np

from workshop_sim.core.cell import Cell
from workshop_sim.core.grid import GridMap
from workshop_sim.core.grid_graph import lazy_graph
from workshop_sim.core.traffic import Zone
from workshop_sim.planning.base import Weight
from workshop_sim.planning.grid_search import grid_search_for
from workshop_sim.planning.speed import limit_speeds
from workshop_sim.planning.turns import TurnPenalty


class GoalDistances:
    """Distance tables on one graph, one per goal (and per weight other than ``length``).

    Parameters
    ----------
    graph : networkx.Graph
        A grid graph (:meth:`~workshop_sim.core.grid.GridMap.to_graph`); its
        nodes and edges must not change afterwards, its weights may.

    Examples
    --------
    >>> d = GoalDistances.on_grid(GridMap.from_text("..#\\n...", connectivity=4))
    >>> d.cells
    [(0, 0), (0, 1), (1, 0), (1, 1), (1, 2)]
    >>> d.to((0, 0)).tolist()
    [0.0, 1.0, 1.0, 2.0, 3.0]
    >>> d.between((1, 2), (0, 0)), d.between((0, 0), (1, 0))
    (3.0, 1.0)
    """

    def __init__(self, graph: nx.Graph) -> None:
        self.graph = graph
        self._search = grid_search_for(graph)
        self.cells: list[Cell] = self._search.cells
        self.index: dict[Cell, int] = self._search.index
        # Geometric tables are kept for the instance's lifetime: one-shot runs ask for each
        # goal's table twice (lower bounds, then PIBT), more goals than the search's cache holds.
        self._tables: dict[Cell, np.ndarray] = {}
        self._lists: dict[Cell, list[float]] = {}

    @classmethod
    def on_grid(
        cls, grid: GridMap, zones: Iterable[Zone] = (), speed: float | None = None
    ) -> GoalDistances:
        """Distance tables on a graph of their own, built from ``grid`` as it is read
        (:func:`~workshop_sim.core.grid_graph.lazy_graph`; directed where it has one-way
        cells), with the speed limits of ``zones`` costed at ``speed``
        (:func:`~workshop_sim.planning.speed.limit_speeds`): then a table divided by
        ``speed`` is the least time to the goal.

        Examples
        --------
        >>> from workshop_sim.core.traffic import Zone
        >>> slow = Zone("S", frozenset({(0, 1)}), speed_limit=0.5)
        >>> GoalDistances.on_grid(GridMap.from_text("...", connectivity=4), [slow]).to((0, 2))
        array([4., 2., 0.])
        """
        return cls(limit_speeds(lazy_graph(grid), zones, speed))

    def to(self, goal: Cell, weight: Weight = "length") -> np.ndarray:
        """Route length from every node to ``goal`` under ``weight`` (``inf``: unreachable).

        Under ``length`` (metres) the table is kept here; under another edge
        attribute it is the array search's table for the weight's current
        version.  The array is shared: do not modify it.

        Examples
        --------
        >>> g = GridMap.from_text("...").to_graph()
        >>> g.edges[(0, 0), (0, 1)]["w"] = 3.0
        >>> g.edges[(0, 1), (0, 2)]["w"] = 1.0
        >>> GoalDistances(g).to((0, 2), "w").tolist()
        [4.0, 1.0, 0.0]
        """
        if weight != "length":
            return self._search.distances(goal, weight)
        goal = tuple(goal)
        table = self._tables.get(goal)
        if table is None:
            table = self._tables[goal] = self._search.distances(goal)
        return table

    def listed(self, goal: Cell, weight: Weight = "length") -> list[float]:
        """:meth:`to` as a list, for callers that read one entry at a time (a list indexes
        faster than an array element by element); geometric lists are kept.

        Examples
        --------
        >>> GoalDistances(GridMap.from_text("..\\n#.").to_graph()).listed((1, 1))
        [2.0, 1.0, 0.0]
        """
        if weight != "length":
            return self.to(goal, weight).tolist()
        goal = tuple(goal)
        table = self._lists.get(goal)
        if table is None:
            table = self._lists[goal] = self.to(goal).tolist()
        return table

    def with_turns(self, goal: Cell, penalty: TurnPenalty, weight: Weight = "length") -> memoryview:
        """The least weight plus turn penalties from every ``(node, heading)`` to ``goal``,
        flat: entry ``9 * node + heading`` (heading 8: none), read one entry at a time
        (:meth:`~workshop_sim.planning.grid_search.GridSearch.turn_distances`, whose cache
        keeps the table).

        Examples
        --------
        >>> d = GoalDistances.on_grid(GridMap.from_text("...", connectivity=4))
        >>> east, west = 2, 6
        >>> t = d.with_turns((0, 2), TurnPenalty(0.0, 0.5))
        >>> t[9 * d.index[(0, 0)] + east], t[9 * d.index[(0, 0)] + west]
        (2.0, 4.0)
        """
        table = self._search.turn_distances(tuple(goal), penalty, weight)
        return memoryview(np.ascontiguousarray(table)).cast("B").cast("d")

    def between(self, a: Cell, b: Cell) -> float:
        """Route length in metres from ``a`` to ``b`` (``inf`` when there is none)."""
        return float(self.to(b)[self.index[tuple(a)]])

    def tour(self, start: Cell, waypoints: Sequence[Cell]) -> float:
        """Route length in metres from ``start`` through ``waypoints`` in order.

        Examples
        --------
        >>> GoalDistances(GridMap.from_text("...").to_graph()).tour((0, 0), [(0, 2), (0, 1)])
        3.0
        """
        total, here = 0.0, start
        for w in waypoints:
            total += self.listed(w)[self.index[here]]
            here = w
        return total

    def neighbours(self) -> list[tuple[int, ...]]:
        """For each node, the nodes one legal move away, in the grid's neighbour order
        (orthogonal moves first, :meth:`~workshop_sim.core.grid.GridMap.neighbours`).

        Examples
        --------
        >>> GoalDistances.on_grid(GridMap.from_text("..\\n..")).neighbours()[0]
        (1, 2, 3)
        """
        grid: GridMap = self.graph.graph["grid"]
        index = self.index
        return [tuple(index[n] for n in grid.neighbours(c)) for c in self.cells]

    def components(self) -> np.ndarray:
        """A label per node; two nodes share one when each can reach the other.

        Examples
        --------
        >>> GoalDistances.on_grid(GridMap.from_text(".#.", connectivity=4)).components().tolist()
        [0, 1]
        >>> one_way = nx.DiGraph([((0, 0), (0, 1)), ((0, 1), (0, 2)), ((0, 2), (0, 1))])
        >>> GoalDistances(one_way).components().tolist()
        [1, 0, 0]
        """
        from scipy.sparse import csr_array
        from scipy.sparse.csgraph import connected_components

        arrays = self._search.arrays
        arcs = (arrays.tails, arrays.heads)
        adjacency = csr_array((np.ones(len(arrays.tails)), arcs), shape=(arrays.n, arrays.n))
        # Under one-way lanes reaching is not mutual: strongly connected components.
        return connected_components(adjacency, directed=arrays.directed, connection="strong")[1]
