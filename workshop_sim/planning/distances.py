"""Exact shortest-path distances to goal cells: PIBT's guidance and the lower bounds.

The tables come from the fast grid search
(:class:`~workshop_sim.planning.grid_search.GridSearch`): one backward
Dijkstra per goal on the grid's move graph, ignoring other AGVs.  Node ``i``
is ``cells[i]``, the free cells in ascending ``(row, col)`` order.
"""

from __future__ import annotations

import numpy as np

from workshop_sim.core.cell import Cell
from workshop_sim.core.grid import GridMap
from workshop_sim.planning.grid_search import GridSearch


class GoalDistances:
    """Distance tables on one grid (its connectivity and corner rule), one per goal.

    Examples
    --------
    >>> d = GoalDistances(GridMap.from_text("..#\\n...", connectivity=4))
    >>> d.cells
    [(0, 0), (0, 1), (1, 0), (1, 1), (1, 2)]
    >>> d.to((0, 0)).tolist()
    [0.0, 1.0, 1.0, 2.0, 3.0]
    >>> d.between((1, 2), (0, 0)), d.between((0, 0), (1, 0))
    (3.0, 1.0)
    """

    def __init__(self, grid: GridMap) -> None:
        self.grid = grid
        self._search = GridSearch(grid.to_graph())
        self.cells: list[Cell] = self._search.cells
        self.index: dict[Cell, int] = self._search.index
        # Kept for the instance's lifetime: one-shot runs ask for each goal's table twice
        # (lower bounds, then PIBT), more goals than the search's own cache holds.
        self._tables: dict[Cell, np.ndarray] = {}

    def to(self, goal: Cell) -> np.ndarray:
        """Route length in metres from every node to ``goal`` (``inf``: unreachable); read-only."""
        goal = tuple(goal)
        table = self._tables.get(goal)
        if table is None:
            table = self._tables[goal] = self._search.distances(goal)
        return table

    def between(self, a: Cell, b: Cell) -> float:
        """Route length in metres from ``a`` to ``b`` (``inf`` when there is none)."""
        return float(self.to(b)[self.index[tuple(a)]])

    def neighbours(self) -> list[tuple[int, ...]]:
        """For each node, the nodes one legal move away, in the grid's neighbour order."""
        index = self.index
        return [tuple(index[n] for n in self.grid.neighbours(c)) for c in self.cells]

    def components(self) -> np.ndarray:
        """A label per node; two nodes share one when each can reach the other.

        Examples
        --------
        >>> GoalDistances(GridMap.from_text(".#.", connectivity=4)).components().tolist()
        [0, 1]
        """
        from scipy.sparse import csr_array
        from scipy.sparse.csgraph import connected_components

        pairs = [(self.index[a], self.index[b]) for a, b, _ in self.grid.edges()]
        rows, cols = zip(*pairs, strict=True) if pairs else ((), ())
        n = len(self.cells)
        adjacency = csr_array((np.ones(len(pairs)), (rows, cols)), shape=(n, n))
        return connected_components(adjacency, directed=False)[1]
