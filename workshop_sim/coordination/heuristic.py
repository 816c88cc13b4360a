"""Exact distance-to-goal tables for SIPP, from the fast grid search's cached backward Dijkstras.

:meth:`workshop_sim.planning.grid_search.GridSearch.distances` computes one
table per goal (cached; workshops have few distinct goals).  SIPP reads one
entry per generated state, so the tables are kept here as Python lists, which
index faster than numpy arrays one element at a time.  They use geometric
lengths, which are also admissible for the balanced lengths of eqs. 7-9 (never
shorter).
"""

from __future__ import annotations

from collections.abc import Sequence

import networkx as nx

from workshop_sim.grid import Cell
from workshop_sim.planning.grid_search import grid_search_for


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
        self._search = grid_search_for(graph)
        self.index: dict[Cell, int] = self._search.index
        self._cache: dict[Cell, list[float]] = {}

    def to(self, goal: Cell) -> list[float]:
        """Distance from each cell (by :attr:`index`) to ``goal``; inf where unreachable."""
        table = self._cache.get(goal)
        if table is None:
            table = self._cache[goal] = self._search.distances(goal).tolist()
        return table

    def tour(self, start: Cell, waypoints: Sequence[Cell]) -> float:
        """Shortest distance from ``start`` through ``waypoints`` in order.

        Examples
        --------
        >>> from workshop_sim.grid import GridMap
        >>> tables = DistanceTables(GridMap.from_text("...").to_graph())
        >>> tables.tour((0, 0), [(0, 2), (0, 1)])
        3.0
        """
        total, here = 0.0, start
        for w in waypoints:
            total += self.to(w)[self.index[here]]
            here = w
        return total
