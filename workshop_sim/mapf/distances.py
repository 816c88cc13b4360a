"""Exact shortest-path distances on a grid, one table per target cell.

This is the one place that computes them (PIBT's guidance, lower bounds), so
that a faster search can replace the body of :func:`distance_tables` alone.
Cells are indexed flat, ``row * cols + col``; blocked and unreachable cells
get ``inf``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.sparse import csr_array
from scipy.sparse.csgraph import connected_components, dijkstra

from workshop_sim.grid import Cell, GridMap


def flat(grid: GridMap, cell: Sequence[int]) -> int:
    """The flat index ``row * cols + col`` of ``cell``.

    Examples
    --------
    >>> flat(GridMap.from_text("...\\n..."), (1, 2))
    5
    """
    return int(cell[0]) * grid.cols + int(cell[1])


def unflat(grid: GridMap, index: int) -> Cell:
    """The cell of a flat index (inverse of :func:`flat`).

    Examples
    --------
    >>> unflat(GridMap.from_text("...\\n..."), 5)
    (1, 2)
    """
    return divmod(int(index), grid.cols)


def _edge_matrix(grid: GridMap) -> csr_array:
    rows, cols, lengths = [], [], []
    for a, b, length in grid.edges():
        rows.append(flat(grid, a))
        cols.append(flat(grid, b))
        lengths.append(length)
    size = grid.rows * grid.cols
    return csr_array((lengths, (rows, cols)), shape=(size, size))


def distance_tables(grid: GridMap, targets: Sequence[Cell]) -> np.ndarray:
    """Shortest route length in metres from every cell to each target, ignoring other AGVs.

    Moves are those of ``grid`` (its connectivity and corner rule), so on a
    4-connected unit grid the values are move counts.

    Parameters
    ----------
    grid : GridMap
        The floor.
    targets : sequence of cells
        Free cells; duplicates are computed once.

    Returns
    -------
    numpy.ndarray
        Shape ``(len(targets), rows * cols)``; row ``k`` holds the distance of
        every flat cell to ``targets[k]`` (``inf`` where it cannot be reached).

    Examples
    --------
    >>> g = GridMap.from_text("..#\\n...", connectivity=4)
    >>> distance_tables(g, [(0, 0)])[0].tolist()
    [0.0, 1.0, inf, 1.0, 2.0, 3.0]
    >>> round(float(distance_tables(GridMap.from_text("..\\n.."), [(0, 0)])[0, 3]), 4)
    1.4142
    """
    if not targets:
        return np.zeros((0, grid.rows * grid.cols))
    index = [flat(grid, t) for t in targets]
    unique, inverse = np.unique(index, return_inverse=True)
    # The move graph is symmetric, so distances *to* a target are distances from it.
    table = dijkstra(_edge_matrix(grid), directed=False, indices=unique)
    return np.atleast_2d(table)[inverse.ravel()]


def distance(grid: GridMap, a: Cell, b: Cell) -> float:
    """Shortest route length in metres from ``a`` to ``b`` (``inf`` when unreachable).

    Examples
    --------
    >>> distance(GridMap.from_text(".#.\\n...", connectivity=4), (0, 0), (0, 2))
    4.0
    """
    return float(distance_tables(grid, [b])[0, flat(grid, a)])


def components(grid: GridMap) -> np.ndarray:
    """A label per flat cell; two free cells share one when each can reach the other.

    Examples
    --------
    >>> lab = components(GridMap.from_text(".#.", connectivity=4))
    >>> bool(lab[0] == lab[2])
    False
    """
    _, labels = connected_components(_edge_matrix(grid), directed=False)
    return labels
