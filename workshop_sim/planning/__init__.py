"""Single-AGV route planners behind one interface.

Every planner is called as ``planner(graph, start, goal, weight="length", rng=None, **params)``
and returns a :class:`~workshop_sim.planning.base.PlanResult`.  :func:`plan` looks a planner
up by its registry name.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import networkx as nx

from workshop_sim.core.grid import Cell
from workshop_sim.planning.base import PlanResult, Weight, path_length, path_problems

#: Registry name -> "module:function".  ACO variants are one colony configured five ways.
PLANNERS: dict[str, str] = {
    "astar": "workshop_sim.planning.astar:astar",
    "aco": "workshop_sim.planning.aco:aco",
    "aco-simplify": "workshop_sim.planning.aco:aco_simplify",
    "aco-step": "workshop_sim.planning.aco:aco_step",
    "aco-adaptive": "workshop_sim.planning.aco:aco_adaptive",
    "aco-improved": "workshop_sim.planning.aco:aco_improved",
}

#: Planners that never draw from their ``rng``: the same route whatever the seed.
#: Any other planner is taken to be random (a new one is until it is listed here).
DETERMINISTIC_PLANNERS = frozenset({"astar"})


def get_planner(name: str) -> Callable[..., PlanResult]:
    """The planner function registered under ``name``.

    Examples
    --------
    >>> get_planner("astar").__name__
    'astar'
    """
    try:
        target = PLANNERS[name]
    except KeyError:
        raise ValueError(f"unknown planner {name!r}; choose from {', '.join(PLANNERS)}") from None
    module, func = target.split(":")
    return getattr(importlib.import_module(module), func)


def plan(
    graph: nx.Graph,
    start: Cell,
    goal: Cell,
    planner: str = "astar",
    weight: Weight = "length",
    **params: object,
) -> PlanResult:
    """Plan a route from ``start`` to ``goal`` with the planner named ``planner``.

    Examples
    --------
    >>> import numpy as np
    >>> from workshop_sim.core.grid import GridMap
    >>> g = GridMap(np.zeros((1, 3), dtype=bool)).to_graph()
    >>> plan(g, (0, 0), (0, 2)).path
    [(0, 0), (0, 1), (0, 2)]
    """
    return get_planner(planner)(graph, start, goal, weight=weight, **params)


__all__ = [
    "DETERMINISTIC_PLANNERS",
    "PLANNERS",
    "PlanResult",
    "get_planner",
    "path_length",
    "path_problems",
    "plan",
]
