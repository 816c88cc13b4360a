"""The cells of the workshop as SimPy resources, one per node of its graph, made when first
used.

A million-cell map would otherwise hold a million resources before its first
move; a run uses those of the cells its AGVs pass.

Examples
--------
>>> import simpy
>>> from workshop_sim.core.grid import GridMap
>>> cells = CellResources(simpy.Environment(), GridMap.from_text(".#").to_graph())
>>> cells[(0, 0)] is cells[(0, 0)], (0, 0) in cells, (0, 1) in cells, len(cells)
(True, True, False, 1)
>>> cells[(0, 1)]
Traceback (most recent call last):
...
KeyError: (0, 1)
"""

from __future__ import annotations

import networkx as nx
import simpy

from workshop_sim.core.cell import Cell


class CellResources(dict[Cell, simpy.PriorityResource]):
    """``cell -> simpy.PriorityResource`` (capacity 1) for every node of ``graph``, each
    made on first lookup.

    Lookups and membership answer for every node; iterating yields the resources
    made so far, and ``len`` counts the nodes.
    """

    def __init__(self, env: simpy.Environment, graph: nx.Graph) -> None:
        super().__init__()
        self.env = env
        self.graph = graph

    def __missing__(self, cell: Cell) -> simpy.PriorityResource:
        if cell not in self.graph:
            raise KeyError(cell)
        res = self[cell] = simpy.PriorityResource(self.env, capacity=1)
        return res

    def __contains__(self, cell: object) -> bool:
        return dict.__contains__(self, cell) or cell in self.graph

    def __len__(self) -> int:
        return self.graph.number_of_nodes()
