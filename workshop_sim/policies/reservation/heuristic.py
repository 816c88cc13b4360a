"""Exact distance-to-goal tables for SIPP, from the fast grid search's cached backward Dijkstras.

:meth:`workshop_sim.planning.grid_search.GridSearch.distances` computes one
table per goal (cached; workshops have few distinct goals).  SIPP reads one
entry per generated state, so the tables are kept here as Python lists, which
index faster than numpy arrays one element at a time.  Geometric lengths are
admissible for the balanced lengths of eqs. 7-9 too (never shorter), but in a
crowded fleet they bound little, so a search on a rewritten weight reads the
table of that weight (:meth:`DistanceTables.to`).
"""

from __future__ import annotations

from collections.abc import Sequence

import networkx as nx

from workshop_sim.core.grid import Cell
from workshop_sim.planning.base import Weight
from workshop_sim.planning.grid_search import grid_search_for


class DistanceTables:
    """Shortest geometric distances (metres) from every cell to a goal.

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> tables = DistanceTables(GridMap.from_text("..\\n#.").to_graph())
    >>> [round(tables.to((1, 1))[tables.index[c]], 4) for c in [(0, 0), (0, 1), (1, 1)]]
    [2.0, 1.0, 0.0]
    """

    def __init__(self, graph: nx.Graph) -> None:
        self._search = grid_search_for(graph)
        self.index: dict[Cell, int] = self._search.index
        self._cache: dict[Cell, list[float]] = {}

    def to(self, goal: Cell, weight: Weight = "length") -> list[float]:
        """Distance from each cell (by :attr:`index`) to ``goal``; inf where unreachable.

        Under another ``weight`` (an edge attribute) the distances are those of
        the weight itself, from the grid search's table for the weight's
        current version; only the geometric ones are kept here.

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> g = GridMap.from_text("...").to_graph()
        >>> g.edges[(0, 0), (0, 1)]["w"] = 3.0
        >>> g.edges[(0, 1), (0, 2)]["w"] = 1.0
        >>> DistanceTables(g).to((0, 2), "w")
        [4.0, 1.0, 0.0]
        """
        if weight != "length":
            return self._search.distances(goal, weight).tolist()
        table = self._cache.get(goal)
        if table is None:
            table = self._cache[goal] = self._search.distances(goal).tolist()
        return table

    def tour(self, start: Cell, waypoints: Sequence[Cell]) -> float:
        """Shortest distance from ``start`` through ``waypoints`` in order.

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> tables = DistanceTables(GridMap.from_text("...").to_graph())
        >>> tables.tour((0, 0), [(0, 2), (0, 1)])
        3.0
        """
        total, here = 0.0, start
        for w in waypoints:
            total += self.to(w)[self.index[here]]
            here = w
        return total
