"""The coordination-policy hook: how a multi-AGV strategy steers route planning.

A policy is consulted by the planner service right before every route is
planned and is told about every route that was planned.  It never moves AGVs
itself; it only chooses the edge weight the planner uses.

What a policy can read from the :class:`~workshop_sim.sim.workshop.Workshop`:

``workshop.graph``
    The networkx grid graph.  Edge attribute ``length`` is geometric and must
    never be overwritten; a policy writes its own attribute (for example
    ``balanced_length``) and returns that name from :meth:`Policy.plan_weight`.
``workshop.record_points``
    The :class:`~workshop_sim.sim.record_points.RecordPoints` passage log.
``workshop.schedules``
    Planned schedule of every dispatched AGV: ``agv id -> [(cell, t_arrive), ...]``
    as of its latest plan, assuming no waiting.
``workshop.held_cells()``
    ``cell -> agv id`` for every cell currently held.
``workshop.now`` and ``workshop.window``
    Current simulation time and the record-point window ``W`` (T).
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import TYPE_CHECKING

from workshop_sim.errors import UserError
from workshop_sim.grid import Cell
from workshop_sim.planning.base import Weight

if TYPE_CHECKING:
    from workshop_sim.scenario.model import CoordinationSpec
    from workshop_sim.sim.workshop import Workshop


class Policy:
    """The default policy ``"none"``: plan every route on geometric lengths.

    Subclasses override :meth:`plan_weight` and :meth:`on_planned`.  They are
    built as ``cls(spec)`` with the scenario's ``CoordinationSpec``.

    Examples
    --------
    >>> Policy().plan_weight(None, "AGV1", 0.0)
    'length'
    """

    name = "none"

    def __init__(self, spec: CoordinationSpec | None = None) -> None:
        self.spec = spec

    def plan_weight(self, workshop: Workshop, agv_id: str, now: float) -> Weight:
        """The ``weight=`` for the plan that ``agv_id`` is about to make at ``now``."""
        return "length"

    def on_planned(
        self, workshop: Workshop, agv_id: str, route: Sequence[Cell], times: Sequence[float]
    ) -> None:
        """Notification: ``agv_id`` will follow ``route``, reaching ``route[k]`` at ``times[k]``."""


#: Policy name -> class or ``"module:Class"`` (resolved lazily by :func:`make_policy`).
POLICIES: dict[str, type[Policy] | str] = {
    "none": Policy,
    "load-balancing": "workshop_sim.sim.load_balancing:LoadBalancingPolicy",
}


def make_policy(spec: CoordinationSpec) -> Policy:
    """Instantiate the policy named by ``spec.policy``.

    Raises :class:`~workshop_sim.errors.UserError` for an unknown or not yet
    available policy.

    Examples
    --------
    >>> from workshop_sim.scenario.model import CoordinationSpec
    >>> make_policy(CoordinationSpec()).name
    'none'
    """
    target = POLICIES.get(spec.policy)
    if target is None:
        raise UserError(
            f"coordination.policy: unknown policy {spec.policy!r}; "
            f"choose from {', '.join(POLICIES)}"
        )
    if isinstance(target, str):
        module, cls_name = target.split(":")
        try:
            target = getattr(importlib.import_module(module), cls_name)
        except (ImportError, AttributeError):
            raise UserError(
                f"coordination.policy: {spec.policy!r} is not available in this installation"
            ) from None
    return target(spec)
