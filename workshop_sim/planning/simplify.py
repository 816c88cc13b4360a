"""Path simplification (the paper's Algorithm 2), repeated until the path stops changing.

Three consecutive cells ``a, b, c`` of a route are looked at through their
offsets ``d1 = b - a`` and ``d2 = c - b``:

* **detour** (Fig. 3b, a 45° turn): one leg orthogonal, one diagonal, and
  ``a``-``c`` an orthogonal step: ``b`` is dropped;
* **corner** (Fig. 3a, a 90° turn with orthogonal legs): ``a``-``c`` is a
  diagonal step: ``b`` is dropped;
* **kink** (Fig. 3c, a 90° turn with diagonal legs): ``a``-``c`` is two
  orthogonal steps: ``b`` is replaced by the midpoint of ``a`` and ``c``.

A case fires only when every new segment is an edge of the graph (which is
how the corner rule and obstacles are respected), when it is strictly shorter
under the weight in use, and, for a kink, when the midpoint is not already on
the route (so simplification never creates a loop).  Strict shortening also
guarantees that repeating the cases terminates.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import networkx as nx
import numpy as np

from workshop_sim.core.grid import Cell
from workshop_sim.planning.base import Weight, weight_function

#: ``(a, b) -> length`` of the segment, or ``None`` when ``a``-``b`` is not an edge.
SegmentLength = Callable[[Cell, Cell], float | None]


def _classify(d1: Cell, d2: Cell) -> Cell | None:
    """For legs ``d1``, ``d2``: ``(0, 0)`` if ``b`` may be dropped, the midpoint offset from
    ``a`` for a kink, or ``None`` when no case applies (straight on, or a 135° turn)."""
    sr, sc = d1[0] + d2[0], d1[1] + d2[1]
    if max(abs(sr), abs(sc)) == 1:
        return (0, 0)  # detour (sum orthogonal) or corner (sum diagonal): a, c are neighbours
    if (abs(sr), abs(sc)) in ((2, 0), (0, 2)) and d1[0] and d1[1]:
        return (sr // 2, sc // 2)  # kink: two diagonal legs at 90 degrees
    return None


_UNIT = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0)]

#: ``(dr1, dc1, dr2, dc2) -> case`` for the turns that can simplify, so that the
#: common triples (straight runs, wide turns) cost one dictionary miss.
_CASES: dict[tuple[int, int, int, int], Cell] = {
    (*d1, *d2): case for d1 in _UNIT for d2 in _UNIT if (case := _classify(d1, d2)) is not None
}


def case_tables(offsets: Sequence[Cell]) -> tuple[np.ndarray, np.ndarray]:
    """The three cases as lookup tables over pairs of direction indices into ``offsets``.

    ``kind[k1, k2]`` is 0 (no case), 1 (``b`` may be dropped) or 2 (a kink)
    for legs ``offsets[k1]``, ``offsets[k2]``; ``direction[k1, k2]`` is the
    direction of ``a -> c`` (dropped) or of ``a -> midpoint`` (kink), which is
    also that of ``midpoint -> c``.  The compiled colony simplifies with them.

    Examples
    --------
    >>> from workshop_sim.core.grid import OFFSETS_8
    >>> kind, direction = case_tables(OFFSETS_8)
    >>> east, south = OFFSETS_8.index((0, 1)), OFFSETS_8.index((1, 0))
    >>> int(kind[east, south]), OFFSETS_8[direction[east, south]]  # corner -> diagonal
    (1, (1, 1))
    >>> int(kind[east, east])  # straight on
    0
    """
    index = {off: k for k, off in enumerate(offsets)}
    kind = np.zeros((len(offsets), len(offsets)), dtype=np.int64)
    direction = np.zeros_like(kind)
    for (dr1, dc1, dr2, dc2), case in _CASES.items():
        if (dr1, dc1) not in index or (dr2, dc2) not in index:
            continue
        k1, k2 = index[(dr1, dc1)], index[(dr2, dc2)]
        if case == (0, 0):
            kind[k1, k2], direction[k1, k2] = 1, index[(dr1 + dr2, dc1 + dc2)]
        else:
            kind[k1, k2], direction[k1, k2] = 2, index[case]
    return kind, direction


def _replacement(
    a: Cell, b: Cell, c: Cell, case: Cell, seg: SegmentLength, on_path
) -> list[Cell] | None:
    """What ``b`` becomes (``[]`` dropped, ``[m]`` moved), or ``None`` if the case cannot fire."""
    if case == (0, 0):
        new: list[Cell] = []
        parts = [seg(a, c)]
    else:
        m = (a[0] + case[0], a[1] + case[1])
        if on_path(m):
            return None
        new = [m]
        parts = [seg(a, m), seg(m, c)]
    if None in parts:
        return None
    return new if sum(parts) < seg(a, b) + seg(b, c) else None  # type: ignore[operator]


def simplify_cells(path: Sequence[Cell], seg: SegmentLength) -> list[Cell]:
    """Apply the three cases to ``path`` until none fires.

    Parameters
    ----------
    path : sequence of cells
        A valid route (consecutive cells joined by edges).
    seg : callable
        ``seg(a, b)`` is the length of segment ``a``-``b``, or ``None`` when it
        is not an edge of the graph.

    Returns
    -------
    list of cells
        The simplified route, with the same end points.

    Examples
    --------
    A corner becomes a diagonal when ``seg`` says the diagonal exists:

    >>> seg = lambda a, b: (abs(a[0] - b[0]) + abs(a[1] - b[1])) ** 0.5
    >>> simplify_cells([(0, 0), (0, 1), (1, 1)], seg)
    [(0, 0), (1, 1)]
    """
    p = list(path)
    members: dict[Cell, int] = {}
    for cell in p:
        members[cell] = members.get(cell, 0) + 1
    on_path = members.__contains__
    changed = True
    while changed:
        # One scan with a step back after each change already reaches the fixpoint;
        # the outer loop re-checks that, as the paper's "repeat until unchanged".
        changed = False
        i = 0
        while i + 2 < len(p):
            a, b, c = p[i], p[i + 1], p[i + 2]
            case = _CASES.get((b[0] - a[0], b[1] - a[1], c[0] - b[0], c[1] - b[1]))
            new = None if case is None else _replacement(a, b, c, case, seg, on_path)
            if new is None:
                i += 1
                continue
            old = p[i + 1]
            members[old] -= 1
            if not members[old]:
                del members[old]
            for cell in new:
                members[cell] = members.get(cell, 0) + 1
            p[i + 1 : i + 2] = new
            changed = True
            i = max(i - 1, 0)
    return p


def graph_segment_length(graph: nx.Graph, weight: Weight = "length") -> SegmentLength:
    """``seg(a, b)`` for :func:`simplify_cells` on a networkx graph under ``weight``.

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> g = GridMap.from_text("..\\n#.").to_graph()
    >>> seg = graph_segment_length(g)
    >>> seg((0, 0), (0, 1)), seg((0, 0), (1, 1))
    (1.0, None)
    """
    wf = weight_function(graph, weight)
    adj = graph.adj

    def seg(a: Cell, b: Cell) -> float | None:
        data = adj.get(a, {}).get(b)
        return None if data is None else wf(a, b, data)

    return seg


def simplify_path(graph: nx.Graph, path: Sequence[Cell], weight: Weight = "length") -> list[Cell]:
    """Algorithm 2 on a route of ``graph``: the three cases, repeated to a fixpoint.

    The result is still a valid route of ``graph`` and never longer under
    ``weight``.

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> g = GridMap.from_text("...\\n...\\n...").to_graph()
    >>> simplify_path(g, [(0, 0), (1, 1), (0, 2)])  # kink -> straight line
    [(0, 0), (0, 1), (0, 2)]
    >>> simplify_path(g, [(0, 0), (0, 1), (1, 1), (2, 2)])  # corner -> diagonal
    [(0, 0), (1, 1), (2, 2)]
    >>> simplify_path(g, [(0, 0), (1, 1), (1, 0), (2, 0)])  # detour -> orthogonal
    [(0, 0), (1, 0), (2, 0)]
    >>> blocked = GridMap.from_text("..\\n#.").to_graph()
    >>> simplify_path(blocked, [(0, 0), (0, 1), (1, 1)])  # corner rule forbids the diagonal
    [(0, 0), (0, 1), (1, 1)]
    """
    return simplify_cells(path, graph_segment_length(graph, weight))
