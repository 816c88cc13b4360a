"""Exact distance-to-goal tables for SIPP: one backward Dijkstra per goal, cached.

The road graph is undirected, so the distance from every cell to a goal is a
single-source Dijkstra from the goal (``scipy.sparse.csgraph.dijkstra``) on the
geometric ``length``.  Workshops have few distinct goals (stations), so a
table is computed once per goal and reused by every later search.  The
tables use geometric lengths; they are also admissible for the balanced
lengths of eqs. 7-9, which are never shorter.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra

from workshop_sim.grid import Cell


class DistanceTables:
    """Shortest geometric distances (metres) from every cell to a goal.

    Examples
    --------
    >>> from workshop_sim.grid import GridMap
    >>> tables = DistanceTables(GridMap.from_text("..\\n#.").to_graph())
    >>> [round(tables.to((1, 1))[tables.index[c]], 4) for c in [(0, 0), (0, 1), (1, 1)]]
    [2.0, 1.0, 0.0]
    """

    def __init__(self, graph: nx.Graph) -> None:
        self.nodes: list[Cell] = sorted(graph.nodes)
        self.index: dict[Cell, int] = {c: i for i, c in enumerate(self.nodes)}
        n = len(self.nodes)
        rows, cols, lengths = [], [], []
        for u, v, length in graph.edges(data="length"):
            i, j = self.index[u], self.index[v]
            rows += [i, j]
            cols += [j, i]
            lengths += [length, length]
        self._matrix = csr_array((np.array(lengths, dtype=float), (rows, cols)), shape=(n, n))
        self._cache: dict[Cell, list[float]] = {}

    def to(self, goal: Cell) -> list[float]:
        """Distance from each cell (by :attr:`index`) to ``goal``; inf where unreachable."""
        table = self._cache.get(goal)
        if table is None:
            dist = dijkstra(self._matrix, directed=False, indices=self.index[goal])
            table = self._cache[goal] = dist.tolist()
        return table
