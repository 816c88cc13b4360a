"""The registry of coordination policies, by the name a scenario's ``coordination.policy`` uses."""

from __future__ import annotations

from typing import TYPE_CHECKING

from workshop_sim.core.errors import UserError
from workshop_sim.policies.load_balancing.policy import LoadBalancingPolicy
from workshop_sim.policies.pibt.policy import PibtTraffic
from workshop_sim.policies.reservation.policy import ReservationPolicy
from workshop_sim.sim.policy import Policy

if TYPE_CHECKING:
    from workshop_sim.scenario.model import CoordinationSpec

#: Policy name -> class (built as ``cls(spec)``).
POLICIES: dict[str, type[Policy]] = {
    Policy.name: Policy,
    LoadBalancingPolicy.name: LoadBalancingPolicy,
    ReservationPolicy.name: ReservationPolicy,
    PibtTraffic.name: PibtTraffic,
}


def make_policy(spec: CoordinationSpec) -> Policy:
    """Instantiate the policy named by ``spec.policy``.

    Raises :class:`~workshop_sim.core.errors.UserError` for an unknown policy.

    Examples
    --------
    >>> from workshop_sim.scenario.model import CoordinationSpec
    >>> make_policy(CoordinationSpec()).name
    'none'
    >>> make_policy(CoordinationSpec(policy="load-balancing")).name
    'load-balancing'
    """
    cls = POLICIES.get(spec.policy)
    if cls is None:
        raise UserError(
            f"coordination.policy: unknown policy {spec.policy!r}; "
            f"choose from {', '.join(POLICIES)}"
        )
    return cls(spec)
