"""A* of networkx on the grid graph (``astar-networkx``): the reference the array search
(``astar``, :mod:`workshop_sim.planning.grid_search`) is tested against."""

from __future__ import annotations

import math

import networkx as nx

from workshop_sim.core.grid import Cell, octile_distance
from workshop_sim.planning.base import PlanResult, Weight, path_length, weight_function

#: The registry name of this planner.
NAME = "astar-networkx"


def _min_weight_ratio(graph: nx.Graph, weight: Weight) -> float:
    """Smallest ``weight / length`` over all edges, so the heuristic never overestimates.

    A module that rewrites a weight attribute may record a known lower bound in
    ``graph.graph["min_weight_ratio"][name]``, which saves the scan over every edge.
    """
    if weight == "length":
        return 1.0
    if isinstance(weight, str):
        known = graph.graph.get("min_weight_ratio", {}).get(weight)
        if known is not None:
            return known
    wf = weight_function(graph, weight)
    ratio = math.inf
    for u, v, data in graph.edges(data=True):
        w = wf(u, v, data)
        if w is not None:
            ratio = min(ratio, w / data["length"])
    return 0.0 if ratio == math.inf else max(ratio, 0.0)


def octile_heuristic(graph: nx.Graph, goal: Cell, scale: float = 1.0):
    """Admissible distance-to-goal estimate for an 8- or 4-connected grid graph."""
    cell = graph.graph.get("cell_size", 1.0) * scale
    connectivity = graph.graph.get("connectivity", 8)

    def h(u: Cell, _v: Cell | None = None) -> float:
        return octile_distance(u, goal, cell, connectivity)

    return h


def astar(
    graph: nx.Graph, start: Cell, goal: Cell, weight: Weight = "length", **_: object
) -> PlanResult:
    """Shortest path by A* with an octile heuristic.

    The heuristic is scaled by the smallest ratio of ``weight`` to geometric
    ``length`` over the graph, so it stays admissible when another module has
    rewritten the weights (e.g. ``balanced_length`` >= ``length``).

    Parameters
    ----------
    graph : networkx.Graph
        Grid graph from :meth:`workshop_sim.core.grid.GridMap.to_graph`.
    start, goal : cell
        ``(row, col)`` nodes of ``graph``.
    weight : str or callable, optional
        Edge attribute name or ``(u, v, data) -> float`` (default ``"length"``).

    Examples
    --------
    >>> import numpy as np
    >>> from workshop_sim.core.grid import GridMap
    >>> g = GridMap(np.zeros((3, 3), dtype=bool)).to_graph()
    >>> r = astar(g, (0, 0), (2, 2))
    >>> r.path, round(r.length, 4)
    ([(0, 0), (1, 1), (2, 2)], 2.8284)
    """
    if start not in graph or goal not in graph:
        return PlanResult.failure(NAME)
    scale = _min_weight_ratio(graph, weight)
    try:
        path = nx.astar_path(
            graph, start, goal, heuristic=octile_heuristic(graph, goal, scale), weight=weight
        )
    except nx.NetworkXNoPath:
        return PlanResult.failure(NAME)
    path = [tuple(p) for p in path]
    return PlanResult(
        path=path, length=path_length(graph, path, weight), success=True, planner=NAME
    )
