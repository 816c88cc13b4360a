"""Load balancing (Section VI, eqs. 7–9): lengthen the segments that scheduled AGVs crowd.

A *passage* is one AGV entering one segment at a time ``t``.  For each passage
of a segment ``i`` the balancer looks at the window ``[t, t + W)`` (half-open on
entry times, ``W = 2`` T by default):

* **preset range** -- the passable segments sharing an endpoint with ``i``,
  ``i`` itself included, as in the paper's list for A43-A44.  ``M`` is how many
  there are; ``m`` is how many of them are impassable: an endpoint is
  ``occupied`` by someone else, or another AGV enters the segment within the
  window;
* **penalty coefficient** (eq. 7) ``alpha = exp(m / M)``;
* **penalty term** (eq. 8) ``P = exp(n / N)``, where ``n`` counts this AGV's
  passages of ``i`` within the window and ``N`` all of its passages within it;
* **length** (eq. 9) ``L = alpha * P * length``.

A segment several passages touch multiplies their factors, so the exponent is the
sum of every passage's shares and more traffic always means a longer segment.
Segments that no passage touches keep their length.  The functions here are pure:
:func:`balanced_lengths` returns the new lengths and :func:`apply_balanced_lengths`
writes them to the edge attribute ``balanced_length``, never over ``length``.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections import defaultdict
from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import networkx as nx

from workshop_sim.grid import Cell, GridMap
from workshop_sim.planning.base import Weight, weight_function
from workshop_sim.planning.grid_search import weights_changed
from workshop_sim.segment import Segment, segment_key

#: Edge attribute the balancer's lengths are written to.
BALANCED_ATTR = "balanced_length"


@dataclass(frozen=True)
class Schedule:
    """A planned or driven route with the time the AGV reaches each of its cells.

    ``times[k]`` is when the AGV is at ``path[k]``, so segment ``k`` is entered
    at ``times[k]``.  Repeated cells (waiting in place) are not passages.

    Examples
    --------
    >>> Schedule([(0, 0), (0, 1), (0, 1), (1, 2)], [0, 1, 3, 4.4]).passages()
    [((0, 0), (0, 1), 0), ((0, 1), (1, 2), 3)]
    """

    path: Sequence[Cell]
    times: Sequence[float]

    def __post_init__(self) -> None:
        if len(self.path) != len(self.times):
            raise ValueError(f"{len(self.path)} cells but {len(self.times)} times")

    @classmethod
    def driven(cls, grid: GridMap, path: Sequence[Cell], speed: float = 1.0) -> Schedule:
        """``path`` driven from time 0 at ``speed`` m/T without waiting.

        Examples
        --------
        >>> import numpy as np
        >>> s = Schedule.driven(GridMap(np.zeros((2, 2), dtype=bool)), [(0, 0), (1, 1), (1, 0)])
        >>> [round(t, 4) for t in s.times]
        [0.0, 1.4142, 2.4142]
        """
        times = [0.0]
        for a, b in itertools.pairwise(path):
            times.append(times[-1] + grid.step_length(a, b) / speed)
        return cls(list(path), times)

    def passages(self) -> list[tuple[Cell, Cell, float]]:
        """``(from_cell, to_cell, entry_time)`` for every segment driven."""
        return [
            (tuple(self.path[k]), tuple(self.path[k + 1]), self.times[k])
            for k in range(len(self.path) - 1)
            if tuple(self.path[k]) != tuple(self.path[k + 1])
        ]


@dataclass(frozen=True)
class PassageFactors:
    """Eqs. 7–8 for one passage: which AGV entered the segment when, and its counts."""

    agv: Hashable
    time: float
    M: int
    m: int
    n: int
    N: int

    @property
    def alpha(self) -> float:
        """Penalty coefficient ``exp(m / M)`` (eq. 7)."""
        return math.exp(self.m / self.M)

    @property
    def P(self) -> float:  # noqa: N802 -- the paper's symbol
        """Penalty term ``exp(n / N)`` (eq. 8)."""
        return math.exp(self.n / self.N)


@dataclass(frozen=True)
class BalancedSegment:
    """The rewritten length of one segment and how it came about.

    ``alpha`` and ``P`` are the products over the segment's passages, so that
    ``L = alpha * P * length`` (eq. 9).
    """

    segment: Segment
    length: float
    passages: tuple[PassageFactors, ...]

    @property
    def alpha(self) -> float:
        return math.prod(p.alpha for p in self.passages)

    @property
    def P(self) -> float:  # noqa: N802 -- the paper's symbol
        return math.prod(p.P for p in self.passages)

    @property
    def L(self) -> float:  # noqa: N802 -- the paper's symbol
        return self.alpha * self.P * self.length


def _passages_of(schedule: Schedule | Iterable[tuple[Cell, Cell, float]]) -> list:
    if hasattr(schedule, "path") and hasattr(schedule, "times"):
        schedule = Schedule(schedule.path, schedule.times)  # type: ignore[union-attr]
    if isinstance(schedule, Schedule):
        return schedule.passages()
    return [(tuple(u), tuple(v), float(t)) for u, v, t in schedule if tuple(u) != tuple(v)]


def preset_range(graph: nx.Graph, u: Cell, v: Cell) -> set[Segment]:
    """The passable segments sharing an endpoint with ``u-v``, ``u-v`` included.

    Examples
    --------
    >>> import numpy as np
    >>> from workshop_sim.grid import GridMap
    >>> g = GridMap(np.zeros((1, 4), dtype=bool)).to_graph()
    >>> sorted(preset_range(g, (0, 1), (0, 2)))
    [((0, 0), (0, 1)), ((0, 1), (0, 2)), ((0, 2), (0, 3))]
    """
    return {segment_key(a, b) for a in (u, v) for b in graph[a]}


def balanced_lengths(
    graph: nx.Graph,
    schedules: Mapping[Hashable, Schedule | Iterable[tuple[Cell, Cell, float]]],
    window: float = 2.0,
    weight: Weight = "length",
    occupied: Mapping[Cell, Hashable] | Iterable[Cell] = (),
    ranges: dict[Segment, frozenset[Segment]] | None = None,
) -> dict[Segment, BalancedSegment]:
    """Rewrite the lengths of the segments the scheduled AGVs pass (Section VI, Steps 4–5).

    Parameters
    ----------
    graph : networkx.Graph
        The road network (free cells and passable segments).
    schedules : mapping
        AGV id -> its :class:`Schedule` (any object with ``path`` and ``times``)
        or an iterable of ``(from_cell, to_cell, entry_time)`` passages, e.g. the
        record points' actual passages.
    window : float, optional
        The preset time range W in T (default 2).  A passage at ``t`` sees the
        passages entered within ``[t, t + W)``.
    weight : str or callable, optional
        The base length of a segment (default the geometric ``"length"``).
    occupied : mapping or iterable of cells, optional
        Cells that are impassable right now, e.g. held by parked AGVs.  A mapping
        gives each cell's holder, whose own passages ignore it.
    ranges : dict, optional
        A cache of :func:`preset_range` by segment, filled as needed; a caller
        that balances the same graph many times passes the same dict.

    Returns
    -------
    dict
        Canonical segment (see :func:`workshop_sim.segment.segment_key`)
        -> :class:`BalancedSegment`, for every segment that some passage enters.
        Every other segment keeps its length.

    Examples
    --------
    The paper's AGV#1, A43 -> A48 in a free row, gives Table 4:

    >>> import numpy as np
    >>> from workshop_sim.grid import GridMap
    >>> g = GridMap(np.zeros((1, 6), dtype=bool)).to_graph()
    >>> route = Schedule([(0, c) for c in range(6)], [0, 1, 2, 3, 4, 5])
    >>> out = balanced_lengths(g, {"AGV1": route})
    >>> [round(s.L, 4) for s in out.values()]
    [1.6487, 1.6487, 1.6487, 1.6487, 2.7183]
    >>> first = out[(0, 0), (0, 1)].passages[0]
    >>> first.M, first.m, first.n, first.N
    (2, 0, 1, 2)

    A second AGV entering the next segment within the window makes it
    impassable for the first (``m = 1`` of ``M = 2``):

    >>> out = balanced_lengths(g, {"A": [((0, 0), (0, 1), 0.0)], "B": [((0, 2), (0, 1), 1.0)]})
    >>> p = out[(0, 0), (0, 1)].passages[0]
    >>> p.m, p.M, round(p.alpha, 4)
    (1, 2, 1.6487)
    """
    if not window > 0:
        raise ValueError(f"window must be positive, got {window}")
    holders: dict[Cell, Hashable] = (
        {tuple(c): h for c, h in occupied.items()}
        if isinstance(occupied, Mapping)
        else {tuple(c): None for c in occupied}
    )
    wf = weight_function(graph, weight)

    passages: list[tuple[Hashable, Segment, Cell, Cell, float]] = []
    for agv, schedule in schedules.items():
        for u, v, t in _passages_of(schedule):
            if not graph.has_edge(u, v):
                raise ValueError(f"{agv}: no segment {u}-{v} in the graph")
            passages.append((agv, segment_key(u, v), u, v, float(t)))

    # Time-sorted entries with parallel time lists, so each window is two bisections.
    by_agv: dict[Hashable, list[tuple[float, Segment]]] = defaultdict(list)
    by_segment: dict[Segment, list[tuple[float, Hashable]]] = defaultdict(list)
    for agv, seg, _u, _v, t in passages:
        by_agv[agv].append((t, seg))
        by_segment[seg].append((t, agv))
    for table in (by_agv, by_segment):
        for entries in table.values():
            entries.sort(key=lambda e: e[0])
    agv_times = {a: [e[0] for e in es] for a, es in by_agv.items()}
    seg_times = {s: [e[0] for e in es] for s, es in by_segment.items()}
    if ranges is None:
        ranges = {}

    # Who holds an endpoint of each segment touching an occupied cell.
    held_by: dict[Segment, set[Hashable]] = defaultdict(set)
    for c, holder in holders.items():
        if c in graph:
            for b in graph[c]:
                held_by[segment_key(c, b)].add(holder)

    factors: dict[Segment, list[PassageFactors]] = defaultdict(list)
    for agv, seg, u, v, t in passages:
        lo, hi = t, t + window
        times = agv_times[agv]
        mine = by_agv[agv][bisect.bisect_left(times, lo) : bisect.bisect_left(times, hi)]
        near = ranges.get(seg)
        if near is None:
            near = ranges[seg] = frozenset(preset_range(graph, u, v))
        m = 0
        for s in near:
            hs = held_by.get(s)
            if hs is not None and (len(hs) > 1 or agv not in hs):
                m += 1
                continue
            ts = seg_times.get(s)
            if ts is not None:
                entries = by_segment[s]
                for k in range(bisect.bisect_left(ts, lo), bisect.bisect_left(ts, hi)):
                    if entries[k][1] != agv:
                        m += 1
                        break
        n = sum(1 for _ts, s in mine if s == seg)
        factors[seg].append(PassageFactors(agv=agv, time=t, M=len(near), m=m, n=n, N=len(mine)))

    result = {}
    for seg, fs in factors.items():
        base = wf(seg[0], seg[1], graph.edges[seg])
        result[seg] = BalancedSegment(segment=seg, length=float(base), passages=tuple(fs))
    return result


def apply_balanced_lengths(
    graph: nx.Graph,
    lengths: Mapping[Segment, BalancedSegment | float],
    attr: str = BALANCED_ATTR,
    weight: Weight = "length",
    only: Iterable[Segment] | None = None,
) -> None:
    """Write ``lengths`` to the edge attribute ``attr`` of every edge of ``graph``.

    Edges missing from ``lengths`` get their ``weight`` (the geometric length by
    default), so a planner on ``attr`` sees the whole network.  The ``length``
    attribute itself is never changed.  ``only`` limits the rewrite to the
    listed segments (and those in ``lengths``), for a caller that knows which
    edges its previous call touched.

    When every value is at least the geometric length (always so for the
    balancer's output) the graph attribute ``min_weight_ratio[attr] = 1.0``
    tells A* that its heuristic needs no scaling, so that it does not scan every
    edge on each plan.  The rewrite is announced with
    :func:`~workshop_sim.planning.grid_search.weights_changed` (listing the
    edges when ``only`` is given), so that the fast grid search follows it.

    Examples
    --------
    >>> import numpy as np
    >>> from workshop_sim.grid import GridMap
    >>> g = GridMap(np.zeros((1, 3), dtype=bool)).to_graph()
    >>> apply_balanced_lengths(g, {((0, 0), (0, 1)): 2.5})
    >>> [(d["length"], d["balanced_length"]) for _, _, d in g.edges(data=True)]
    [(1.0, 2.5), (1.0, 1.0)]
    >>> apply_balanced_lengths(g, {}, only=[((0, 0), (0, 1))])
    >>> g.edges[(0, 0), (0, 1)]["balanced_length"]
    1.0
    """
    if attr == "length":
        raise ValueError("the geometric 'length' attribute is never overwritten")
    wf = weight_function(graph, weight)
    if only is None:
        edges = graph.edges(data=True)
    else:
        keys = set(only) | set(lengths)
        edges = [(u, v, graph.edges[u, v]) for u, v in keys]
    never_shorter = weight == "length"
    for u, v, data in edges:
        base = float(wf(u, v, data))
        value = lengths.get(segment_key(u, v))
        if value is None:
            data[attr] = base
        else:
            data[attr] = float(value.L if isinstance(value, BalancedSegment) else value)
            never_shorter = never_shorter and data[attr] >= base
    hints = graph.graph.setdefault("min_weight_ratio", {})
    if not never_shorter:
        hints.pop(attr, None)
    elif only is None:
        hints[attr] = 1.0
    # The fast grid search patches its copy of the weights from this list.
    weights_changed(graph, attr, None if only is None else keys)
