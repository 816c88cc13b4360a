"""Policy ``none``: every route is planned on the geometric ``length`` of its segments.

Conflicts are left to the reactive core of :mod:`workshop_sim.sim`: the AGV
waits, re-plans around held cells, or gives way when the deadlock resolver
tells it to.
"""

from __future__ import annotations

from workshop_sim.planning.base import Weight
from workshop_sim.sim.policy import RoutePolicy, WorkshopView


class GeometricRoutes(RoutePolicy):
    """The ``none`` policy: plans on ``length``, with the fast search's geometric heuristic.

    Examples
    --------
    >>> GeometricRoutes().plan_weight(None, "AGV1", 0.0)
    'length'
    """

    name = "none"

    def plan_weight(self, workshop: WorkshopView, agv_id: str, now: float) -> Weight:
        return "length"
