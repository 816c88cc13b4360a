"""Capacity zones and speed zones in the reactive core.

A **capacity zone** of ``k`` is a ``simpy.PriorityResource(capacity=k)`` of
the workshop (a :class:`ZoneGate`).  An AGV takes it before it moves into the
zone's first cell, before it requests that cell (so an AGV that finds the zone
full waits outside it, holding only its own cell), and releases it on arrival
at a cell outside the zone.  An AGV parked inside keeps it; one that starts
inside takes it at time 0.  This is the occupancy rule of
:mod:`workshop_sim.core.traffic`: an AGV holds a zone's place over every
interval :func:`~workshop_sim.core.traffic.zone_intervals` gives it, and a
little longer when it takes the place and then waits for the cell.

A waiter for a zone waits for every holder of it: the deadlock detector
(:mod:`workshop_sim.sim.deadlock`) follows an edge from the waiter to each one.

A **speed zone** limits the moves that start or end in it
(:func:`~workshop_sim.core.traffic.move_speed_limit`), put on the graph's edges
as ``speed_limit`` by :func:`~workshop_sim.core.traffic.apply_zones`.  A move
is driven at ``min(v, limit)``: :func:`move_speed` is the one place the
reactive core, its timetables and the load balancer read it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from itertools import pairwise
from typing import TYPE_CHECKING, Any

import simpy

from workshop_sim.core.cell import Cell
from workshop_sim.core.grid_graph import touched_edges, untouched_grid

if TYPE_CHECKING:
    from workshop_sim.core.traffic import Zone
    from workshop_sim.sim.agv import Agv


class ZoneGate:
    """One capacity zone of the workshop: the zone and the resource of its places.

    Examples
    --------
    >>> from workshop_sim.core.traffic import Zone
    >>> env = simpy.Environment()
    >>> gate = ZoneGate(env, Zone("X", frozenset({(0, 1)}), capacity=2))
    >>> gate.name, gate.resource.capacity, (0, 1) in gate, gate.holders()
    ('X', 2, True, [])
    """

    def __init__(self, env: simpy.Environment, zone: Zone) -> None:
        if zone.capacity is None:
            raise ValueError(f"zone {zone.name!r} has no capacity")
        self.zone = zone
        self.name = zone.name
        self.cells = zone.cells
        self.resource = simpy.PriorityResource(env, capacity=zone.capacity)

    def __contains__(self, cell: object) -> bool:
        return cell in self.cells

    def __repr__(self) -> str:
        return f"ZoneGate({self.name!r}, {len(self.resource.users)}/{self.resource.capacity})"

    def holders(self) -> list[Agv]:
        """The AGVs holding a place, in the order they took it."""
        return [u.agv for u in self.resource.users]  # type: ignore[attr-defined]

    @property
    def full(self) -> bool:
        """Whether every place is taken."""
        return len(self.resource.users) >= self.resource.capacity


class ZoneGates:
    """The capacity zones of a workshop, by name and by cell.

    Examples
    --------
    >>> from workshop_sim.core.traffic import Zone
    >>> env = simpy.Environment()
    >>> gates = ZoneGates(env, [Zone("X", frozenset({(0, 1), (0, 2)}), capacity=1),
    ...                         Zone("S", frozenset({(0, 1)}), speed_limit=0.5)])
    >>> bool(gates), list(gates.by_name), gates.at((0, 2)), gates.at((0, 0))
    (True, ['X'], (ZoneGate('X', 0/1),), ())
    >>> bool(ZoneGates(env, []))
    False
    """

    def __init__(self, env: simpy.Environment, zones: Iterable[Zone]) -> None:
        self.by_name: dict[str, ZoneGate] = {
            z.name: ZoneGate(env, z) for z in zones if z.capacity is not None
        }
        at: dict[Cell, list[ZoneGate]] = {}
        for gate in self.by_name.values():
            for cell in sorted(gate.cells):
                at.setdefault(cell, []).append(gate)
        self._at = {c: tuple(gs) for c, gs in at.items()}

    def __bool__(self) -> bool:
        return bool(self.by_name)

    def at(self, cell: Cell) -> tuple[ZoneGate, ...]:
        """The capacity zones that contain ``cell``, in declaration order."""
        return self._at.get(cell, ())

    def entered(self, held: Mapping[str, Any], cell: Cell) -> list[ZoneGate]:
        """The zones of ``cell`` whose place is not in ``held`` (name -> request): the ones a
        move into ``cell`` enters."""
        return [g for g in self._at.get(cell, ()) if g.name not in held]


def move_speed(graph: Any, a: Cell, b: Cell, speed: float) -> float:
    """The speed (m/T) of the move ``a -> b`` at AGV speed ``speed``: ``min(speed, limit)``.

    ``limit`` is the edge's ``speed_limit``, where a speed zone limits the move.

    Examples
    --------
    >>> import networkx as nx
    >>> g = nx.Graph()
    >>> g.add_edge((0, 0), (0, 1), length=1.0, speed_limit=0.5)
    >>> g.add_edge((0, 1), (0, 2), length=1.0)
    >>> move_speed(g, (0, 0), (0, 1), 2.0), move_speed(g, (0, 1), (0, 2), 2.0)
    (0.5, 2.0)
    """
    limit = graph.edges[a, b].get("speed_limit")
    return speed if limit is None or limit >= speed else float(limit)


def route_speeds(graph: Any, path: Sequence[Cell], speed: float) -> list[float]:
    """The speed of each move of ``path`` (:func:`move_speed`).

    Examples
    --------
    >>> import networkx as nx
    >>> g = nx.path_graph([(0, 0), (0, 1), (0, 2)])
    >>> g.edges[(0, 1), (0, 2)]["speed_limit"] = 0.25
    >>> route_speeds(g, [(0, 0), (0, 1), (0, 2)], 1.0)
    [1.0, 0.25]
    """
    return [move_speed(graph, a, b, speed) for a, b in pairwise(path)]


def speed_limited(graph: Any) -> bool:
    """Whether some edge of ``graph`` carries a ``speed_limit``.

    Examples
    --------
    >>> import networkx as nx
    >>> g = nx.path_graph(3)
    >>> speed_limited(g), (g.edges[0, 1].update(speed_limit=0.5), speed_limited(g))[1]
    (False, True)
    """
    if untouched_grid(graph) is not None:  # a lazy graph: only the edges read may carry one
        return any("speed_limit" in d for _edge, d in touched_edges(graph))
    return any("speed_limit" in d for _a, _b, d in graph.edges(data=True))
