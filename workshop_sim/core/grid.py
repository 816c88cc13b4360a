"""Occupancy-grid model of the workshop floor.

Cells are ``(row, col)``, 0-based, with ``(0, 0)`` in the upper-left corner.
An orthogonal step between neighbouring cells is ``cell_size`` metres long and
a diagonal step ``sqrt(2) * cell_size``.  With corner cutting off (the default,
and the MovingAI rule) a diagonal step needs both orthogonal neighbours free.  One-way cells
(``directions``, :mod:`workshop_sim.core.traffic`) forbid the moves against
their lanes; a map with them is a directed road network.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType

import networkx as nx
import numpy as np

from workshop_sim.core.cell import Cell
from workshop_sim.core.traffic import (
    ARROW_OF,
    ARROWS,
    Direction,
    Directions,
    move_allowed,
    normal_directions,
)

#: The four orthogonal offsets, then the four diagonal ones.
ORTHOGONAL: tuple[Cell, ...] = ((-1, 0), (0, 1), (1, 0), (0, -1))
DIAGONAL: tuple[Cell, ...] = ((-1, 1), (1, 1), (1, -1), (-1, -1))
OFFSETS_8: tuple[Cell, ...] = ORTHOGONAL + DIAGONAL

SQRT2 = math.sqrt(2.0)


def octile_distance(
    a: Sequence[int], b: Sequence[int], cell_size: float = 1.0, connectivity: int = 8
) -> float:
    """Shortest obstacle-free distance in metres between two cells on an open grid.

    Octile distance when 8-connected, Manhattan distance when 4-connected; a
    lower bound of the route length on any map, hence an admissible heuristic.

    Examples
    --------
    >>> round(octile_distance((0, 0), (2, 3)), 4)
    3.8284
    >>> octile_distance((0, 0), (2, 3), connectivity=4)
    5.0
    """
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    if connectivity == 4:
        return cell_size * (dr + dc)
    return cell_size * (max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc))


def diagonal_block(a: Sequence[int], b: Sequence[int]) -> Cell:
    """The upper-left cell of the 2x2 block that the diagonal move ``a -> b`` crosses.

    Examples
    --------
    >>> diagonal_block((3, 4), (2, 5))
    (2, 4)
    """
    return (min(a[0], b[0]), min(a[1], b[1]))


@dataclass(frozen=True)
class GridMap:
    """A rectangular occupancy grid.

    Parameters
    ----------
    blocked : numpy.ndarray
        Boolean array of shape ``(rows, cols)``; ``True`` marks an obstacle.
    cell_size : float, optional
        Side length of one cell in metres (default 1.0).
    connectivity : {4, 8}, optional
        Moves allowed from a cell (default 8).
    corner_cutting : bool, optional
        Allow a diagonal step past a blocked orthogonal neighbour (default False).
    directions : mapping of cell to directions, optional
        The lanes of one-way cells (default none): a move against one is not
        legal (:func:`~workshop_sim.core.traffic.move_allowed`).

    Examples
    --------
    >>> import numpy as np
    >>> grid = GridMap(np.array([[0, 1], [0, 0]], dtype=bool))
    >>> grid.is_free((0, 1))
    False
    >>> grid.neighbours((0, 0))
    [(1, 0)]
    >>> GridMap(grid.blocked, corner_cutting=True).neighbours((0, 0))
    [(1, 0), (1, 1)]
    >>> GridMap(grid.blocked, directions={(1, 0): [(0, 1)]}).neighbours((1, 1))  # (1, 0) is one-way
    []
    """

    blocked: np.ndarray
    cell_size: float = 1.0
    connectivity: int = 8
    corner_cutting: bool = False
    directions: Directions = field(default_factory=lambda: MappingProxyType({}))
    _free: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        arr = np.asarray(self.blocked, dtype=bool)
        if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
            raise ValueError(f"occupancy must be a non-empty 2-D array, got shape {arr.shape}")
        if self.connectivity not in (4, 8):
            raise ValueError(f"connectivity must be 4 or 8, got {self.connectivity}")
        if not self.cell_size > 0:
            raise ValueError(f"cell_size must be positive, got {self.cell_size}")
        arr = arr.copy()
        arr.flags.writeable = False
        object.__setattr__(self, "blocked", arr)
        object.__setattr__(self, "_free", ~arr)
        directions = normal_directions(self.directions)
        for cell in directions:
            if not self.is_free(cell):
                raise ValueError(f"one-way cell {cell} is not a free cell of the map")
        object.__setattr__(self, "directions", directions)

    # -- geometry -----------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)`` of the grid."""
        return self.blocked.shape  # type: ignore[return-value]

    @property
    def rows(self) -> int:
        return self.blocked.shape[0]

    @property
    def cols(self) -> int:
        return self.blocked.shape[1]

    def in_bounds(self, cell: Sequence[int]) -> bool:
        """Whether ``cell`` lies on the map."""
        r, c = cell
        return 0 <= r < self.rows and 0 <= c < self.cols

    def is_free(self, cell: Sequence[int]) -> bool:
        """Whether ``cell`` is on the map and not an obstacle."""
        return self.in_bounds(cell) and bool(self._free[cell[0], cell[1]])

    def free_cells(self) -> list[Cell]:
        """All free cells in row-major order."""
        return [(int(r), int(c)) for r, c in np.argwhere(self._free)]

    @property
    def offsets(self) -> tuple[Cell, ...]:
        return OFFSETS_8 if self.connectivity == 8 else ORTHOGONAL

    @property
    def directed(self) -> bool:
        """Whether some cell is one-way (the road network is then directed)."""
        return bool(self.directions)

    def with_directions(self, directions: Mapping[Cell, Iterable[Direction]]) -> GridMap:
        """This grid with ``directions`` as its one-way cells (instead of its own)."""
        return replace(self, directions=directions)

    def step_allowed(self, a: Sequence[int], b: Sequence[int]) -> bool:
        """Whether one move from ``a`` to ``b`` is legal on this grid.

        Both cells must be free and adjacent under the connectivity; a diagonal
        move also obeys the corner rule, and no move goes against a lane.

        Examples
        --------
        >>> g = GridMap.from_text(">.")
        >>> g.step_allowed((0, 0), (0, 1)), g.step_allowed((0, 1), (0, 0))
        (True, False)
        """
        dr, dc = b[0] - a[0], b[1] - a[1]
        if (dr, dc) == (0, 0) or abs(dr) > 1 or abs(dc) > 1:
            return False
        if not (self.is_free(a) and self.is_free(b)):
            return False
        if dr and dc:
            if self.connectivity == 4:
                return False
            if not self.corner_cutting and not (
                self.is_free((a[0] + dr, a[1])) and self.is_free((a[0], a[1] + dc))
            ):
                return False
        return not self.directions or move_allowed(a, b, self.directions)

    def neighbours(self, cell: Sequence[int]) -> list[Cell]:
        """Cells reachable from ``cell`` in one legal move, orthogonal ones first."""
        r, c = cell
        return [
            (r + dr, c + dc) for dr, dc in self.offsets if self.step_allowed(cell, (r + dr, c + dc))
        ]

    def step_length(self, a: Sequence[int], b: Sequence[int]) -> float:
        """Geometric length in metres of the move ``a -> b`` (assumed adjacent)."""
        diagonal = a[0] != b[0] and a[1] != b[1]
        return self.cell_size * (SQRT2 if diagonal else 1.0)

    def octile(self, a: Sequence[int], b: Sequence[int]) -> float:
        """Octile distance (8-connected) or Manhattan distance (4-connected) in metres."""
        return octile_distance(a, b, self.cell_size, self.connectivity)

    def edges(self) -> Iterator[tuple[Cell, Cell, float]]:
        """Each legal move as ``(a, b, length)``: each undirected move once, or on a map
        with one-way cells each allowed directed move.

        Examples
        --------
        >>> list(GridMap.from_text("..").edges()), list(GridMap.from_text(">.").edges())
        ([((0, 0), (0, 1), 1.0)], [((0, 0), (0, 1), 1.0)])
        """
        if self.directions:
            for a in self.free_cells():
                for dr, dc in self.offsets:
                    b = (a[0] + dr, a[1] + dc)
                    if self.step_allowed(a, b):
                        yield a, b, self.step_length(a, b)
            return
        # Half of the offsets suffice because moves are symmetric.
        half = ((0, 1), (1, 0), (1, 1), (1, -1)) if self.connectivity == 8 else ((0, 1), (1, 0))
        for a in self.free_cells():
            for dr, dc in half:
                b = (a[0] + dr, a[1] + dc)
                if self.step_allowed(a, b):
                    yield a, b, self.step_length(a, b)

    def move_mask(self, offset: Sequence[int]) -> np.ndarray:
        """Where the move by ``offset`` is legal: a ``(rows, cols)`` array that is True at
        each cell ``a`` for which :meth:`step_allowed` ``(a, a + offset)`` holds.

        The same rule as :meth:`step_allowed`, on whole arrays at once, so that the
        largest maps get their moves without a Python call per cell.

        Examples
        --------
        >>> g = GridMap.from_text(".>.\\n.#.")
        >>> g.move_mask((0, 1)).tolist()
        [[True, True, False], [False, False, False]]
        >>> bool(g.move_mask((0, -1)).any()), bool(g.move_mask((1, 1)).any())  # lane, corner
        (False, False)
        """
        dr, dc = int(offset[0]), int(offset[1])
        if (dr, dc) == (0, 0) or abs(dr) > 1 or abs(dc) > 1:
            return np.zeros(self.shape, dtype=bool)
        if dr and dc and self.connectivity == 4:
            return np.zeros(self.shape, dtype=bool)
        free = self._free
        ok = free & shifted(free, dr, dc)
        if dr and dc and not self.corner_cutting:
            ok &= shifted(free, dr, 0) & shifted(free, 0, dc)
        if self.directions:
            # A move goes against a lane of a cell when it points away from one of its
            # directions (move_allowed): at the cell it leaves or at the one it enters.
            against = np.zeros(self.shape, dtype=bool)
            for (r, c), dirs in self.directions.items():
                if any(dr * d[0] + dc * d[1] < 0 for d in dirs):
                    against[r, c] = True
            ok &= ~against & ~shifted(against, dr, dc)
        return ok

    def node_codes(self) -> np.ndarray:
        """A ``(rows, cols)`` array numbering the free cells 0, 1, ... in row-major order
        (the road network's nodes in ascending order), -1 on obstacles.

        Examples
        --------
        >>> GridMap.from_text(".#.\\n..#").node_codes().tolist()
        [[0, -1, 1], [2, 3, -1]]
        """
        codes = np.full(self.shape, -1, dtype=np.intp)
        codes[self._free] = np.arange(int(np.count_nonzero(self._free)))
        return codes

    def arcs(self) -> tuple[np.ndarray, np.ndarray]:
        """Every legal move as ``(tails, heads)``, two arrays of node numbers
        (:meth:`node_codes`): both directions of a two-way move, one of a one-way move.

        Examples
        --------
        >>> tails, heads = GridMap.from_text(">.", connectivity=4).arcs()
        >>> tails.tolist(), heads.tolist()
        ([0], [1])
        """
        codes = self.node_codes()
        tails, heads = [], []
        for dr, dc in self.offsets:
            at = np.nonzero(self.move_mask((dr, dc)))
            tails.append(codes[at])
            heads.append(codes[at[0] + dr, at[1] + dc])
        return np.concatenate(tails), np.concatenate(heads)

    def to_graph(self) -> nx.Graph:
        """The road network as a ``networkx.Graph``, or a ``networkx.DiGraph`` with one-way cells.

        Nodes are free cells ``(row, col)``; each edge carries its geometric
        ``length`` in metres.  The graph attributes ``cell_size``,
        ``connectivity``, ``corner_cutting`` and ``grid`` describe the source;
        a directed graph (an edge per allowed direction of each move) also has
        ``directed_rules=True``.

        Examples
        --------
        >>> import numpy as np
        >>> g = GridMap(np.zeros((2, 2), dtype=bool)).to_graph()
        >>> g.number_of_nodes(), g.number_of_edges()
        (4, 6)
        >>> round(g.edges[(0, 0), (1, 1)]["length"], 4)
        1.4142
        >>> d = GridMap.from_text(">.\\n..").to_graph()
        >>> d.is_directed(), d.graph["directed_rules"], d.number_of_edges()
        (True, True, 10)
        """
        attrs = {
            "cell_size": self.cell_size,
            "connectivity": self.connectivity,
            "corner_cutting": self.corner_cutting,
            "grid": self,
        }
        g = nx.DiGraph(directed_rules=True, **attrs) if self.directions else nx.Graph(**attrs)
        g.add_nodes_from(self.free_cells())
        g.add_edges_from((a, b, {"length": length}) for a, b, length in self.edges())
        return g

    def arrow_cells(self) -> dict[Cell, str]:
        """The one-way cells a map grid can write, with their arrows: those with one
        orthogonal direction."""
        return {
            cell: ARROW_OF[dirs[0]]
            for cell, dirs in self.directions.items()
            if len(dirs) == 1 and dirs[0] in ARROW_OF
        }

    def to_text(self) -> str:
        """The grid as rows of ``.`` (free), ``@`` (blocked) and the arrows of its one-way cells.

        Only cells with one orthogonal direction have an arrow
        (:meth:`arrow_cells`); the others read ``.``.

        Examples
        --------
        >>> print(GridMap.from_text(">v\\n.#").to_text())
        >v
        .@
        """
        rows = [["@" if b else "." for b in row] for row in self.blocked]
        for (r, c), arrow in self.arrow_cells().items():
            rows[r][c] = arrow
        return "\n".join("".join(row) for row in rows)

    @classmethod
    def from_text(cls, text: str, **kwargs: object) -> GridMap:
        """Build a grid from rows of ``.`` (free), ``#``/``@`` (blocked) and the arrows
        ``>`` ``<`` ``^`` ``v`` (free one-way cells, added to any ``directions`` given).

        Examples
        --------
        >>> GridMap.from_text("..#\\n...").shape
        (2, 3)
        >>> dict(GridMap.from_text(".>\\n.^").directions)
        {(0, 1): ((0, 1),), (1, 1): ((-1, 0),)}
        """
        rows = [line.strip() for line in text.strip("\n").splitlines() if line.strip()]
        widths = {len(r) for r in rows}
        if len(widths) != 1:
            raise ValueError(f"ragged grid: row lengths {sorted(widths)}")
        arr = np.array([[ch in "#@OTSW" for ch in row] for row in rows], dtype=bool)
        arrows = {
            (r, c): [ARROWS[ch]]
            for r, row in enumerate(rows)
            for c, ch in enumerate(row)
            if ch in ARROWS
        }
        if arrows:
            given = kwargs.pop("directions", None) or {}
            for cell, dirs in given.items():  # type: ignore[attr-defined]
                arrows.setdefault(cell, []).extend(dirs)
            kwargs["directions"] = arrows
        return cls(arr, **kwargs)  # type: ignore[arg-type]


def shifted(arr: np.ndarray, dr: int, dc: int) -> np.ndarray:
    """``out[r, c] = arr[r + dr, c + dc]``, False (zero) beyond the edges.

    Examples
    --------
    >>> shifted(np.array([[1, 2, 3]]), 0, 1).tolist()
    [[2, 3, 0]]
    """
    out = np.zeros_like(arr)
    rows, cols = arr.shape
    out[max(0, -dr) : rows - max(0, dr), max(0, -dc) : cols - max(0, dc)] = arr[
        max(0, dr) : rows - max(0, -dr), max(0, dc) : cols - max(0, -dc)
    ]
    return out


def random_grid(
    rows: int,
    cols: int,
    obstacle_density: float,
    rng: np.random.Generator,
    keep_free: Iterable[Sequence[int]] = (),
    **kwargs: object,
) -> GridMap:
    """A grid whose cells are blocked independently with probability ``obstacle_density``.

    Parameters
    ----------
    rows, cols : int
        Size of the map.
    obstacle_density : float
        Probability in ``[0, 1]`` that a cell is an obstacle.
    rng : numpy.random.Generator
        Source of randomness; the same generator state gives the same map.
    keep_free : iterable of cells
        Cells forced free (e.g. start and goal).
    **kwargs
        Passed to :class:`GridMap` (``cell_size``, ``connectivity``, ``corner_cutting``).

    Examples
    --------
    >>> import numpy as np
    >>> g = random_grid(20, 20, 0.3, np.random.default_rng(1), keep_free=[(0, 0)])
    >>> g.shape, g.is_free((0, 0))
    ((20, 20), True)
    """
    if not 0.0 <= obstacle_density <= 1.0:
        raise ValueError(f"obstacle_density must be in [0, 1], got {obstacle_density}")
    arr = rng.random((rows, cols)) < obstacle_density
    for r, c in keep_free:
        arr[r, c] = False
    return GridMap(arr, **kwargs)  # type: ignore[arg-type]
