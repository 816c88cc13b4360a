"""The registry of coordination policies: one entry per policy, by its ``coordination.policy`` name.

An entry is everything the rest of the package knows about a policy:

``name``
    What a scenario writes in ``coordination.policy`` (and ``--policy``,
    ``--policies`` of the commands).
``policy``
    The class, built as ``policy(options)`` (``policy()`` when it has no options).
``options``
    The pydantic model of its options, written under its own key
    (``coordination: {policy: reservation, reservation: {refine: 5}}``), or None.
``problems``
    Its scenario checks: ``problems(scenario)`` lists ``(key path, message)`` for
    what it cannot serve, so ``validate`` refuses the scenario before anything runs.
``mapf``
    How ``workshop-sim mapf`` runs it (:class:`MapfSupport`), or None if it does not.
``aliases``
    Flat ``coordination`` keys kept as documented aliases of its options
    (``coordination.refine`` is ``coordination.reservation.refine``).
``planner``
    For a policy that plans with its own search whatever ``planner.algorithm``
    says: the name of that search under its options, for run summaries.
``features``
    The model features it honours: the parts of the vehicle model (``turning``,
    ``acceleration``, ``handling``) and every other feature a scenario can switch on
    (:meth:`~workshop_sim.scenario.model.Scenario.features`).  ``validate``
    refuses a scenario that uses any other feature with it.

The scenario schema, the scenario checks, ``run``, ``compare``, ``sweep``,
``mapf``, ``validate``, ``schema`` and the benchmarks read :data:`POLICIES`;
no other list of policy names exists.  A new policy is one module and one call
of :func:`register`.

Examples
--------
>>> list(POLICIES)
['none', 'load-balancing', 'reservation', 'pibt', 'load-balancing-eta']
>>> entry("reservation").options_of({"refine": 5}).refine
5
>>> entry("pibt").mapf.one_shot is not None, entry("none").options is None
(True, True)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel

from workshop_sim.core.errors import UserError
from workshop_sim.core.traffic import FEATURES as TRAFFIC_FEATURES
from workshop_sim.policies.load_balancing.eta import ArrivalAwareBalancing
from workshop_sim.policies.load_balancing.policy import LoadBalancingPolicy
from workshop_sim.policies.none.policy import GeometricRoutes
from workshop_sim.policies.pibt.options import PibtOptions
from workshop_sim.policies.pibt.planner import solve as pibt_solve
from workshop_sim.policies.pibt.policy import PibtTraffic, scenario_problems
from workshop_sim.policies.reservation.options import ReservationOptions, planner_text
from workshop_sim.policies.reservation.policy import ReservationPolicy

if TYPE_CHECKING:
    from workshop_sim.scenario.model import CoordinationSpec, Scenario

#: A scenario problem: the key path it is about (``("coordination", "policy")``) and why.
Problem = tuple[tuple[str, ...], str]


def no_problems(scenario: Scenario) -> list[Problem]:
    """The scenario checks of a policy that serves every valid scenario."""
    return []


@dataclass(frozen=True)
class MapfSupport:
    """How ``workshop-sim mapf`` runs a policy on a one-shot instance.

    Attributes
    ----------
    options : mapping
        The policy's options where the command line gives none (e.g. ``refine``).
    one_shot : callable or None
        A step-synchronous solver run instead of the SimPy workshop:
        ``one_shot(grid, starts, goals, steps, following=, seed=, distances=)``
        returns the configuration of every step (one cell per agent) and raises
        ``ValueError`` for an instance it cannot solve.  Only such a solver has
        a following rule to choose.
    connectivity : tuple of int
        The map connectivities it can run on.
    """

    options: Mapping[str, Any] = field(default_factory=dict)
    one_shot: Callable[..., Sequence[Sequence[Any]]] | None = None
    connectivity: tuple[int, ...] = (4, 8)


@dataclass(frozen=True)
class PolicyEntry:
    """One coordination policy (see the module docs for what each field is for)."""

    name: str
    policy: Callable[..., Any]
    options: type[BaseModel] | None = None
    problems: Callable[[Scenario], list[Problem]] = no_problems
    mapf: MapfSupport | None = None
    aliases: Mapping[str, str] = field(default_factory=dict)
    planner: Callable[[Any], str] | None = None
    features: frozenset[str] = frozenset()

    def feature_problem(self, feature: str) -> str | None:
        """Why this policy cannot run a scenario that uses ``feature``, or None.

        Examples
        --------
        >>> PolicyEntry("x", object).feature_problem("turning")
        "policy 'x' does not model turning"
        """
        if feature in self.features:
            return None
        return f"policy {self.name!r} does not model {feature}"

    @property
    def field(self) -> str:
        """The attribute its options have on the coordination section's model (``-`` -> ``_``).

        Examples
        --------
        >>> entry("load-balancing").field
        'load_balancing'
        """
        return self.name.replace("-", "_")

    @property
    def option_names(self) -> tuple[str, ...]:
        """The keys its options model accepts (none without one)."""
        return () if self.options is None else tuple(self.options.model_fields)

    def options_of(self, written: Mapping[str, Any]) -> BaseModel | None:
        """Its options model filled from ``written`` (pydantic validates it), or None."""
        if self.options is None:
            if written:
                raise UserError(f"coordination.{self.name}: policy {self.name!r} has no options")
            return None
        return self.options.model_validate(dict(written))

    def saved_options(self, coordination: Mapping[str, Any]) -> BaseModel | None:
        """Its options as a saved resolved scenario's ``coordination`` section gives them.

        Flat aliases there are read too (results folders written before the options
        moved under the policy's key).

        Examples
        --------
        >>> entry("reservation").saved_options({"policy": "reservation", "refine": 4}).refine
        4
        """
        written = {o: coordination[a] for a, o in self.aliases.items() if a in coordination}
        return self.options_of({**written, **coordination.get(self.name, {})})

    def resolved(self, spec: CoordinationSpec) -> CoordinationSpec:
        """``spec`` with only the options that differ from their defaults, as a loaded
        scenario holds them, so that a scenario built in code saves what its file would.

        Examples
        --------
        >>> from workshop_sim.scenario.model import CoordinationSpec
        >>> entry("reservation").resolved(CoordinationSpec("reservation", options={"refine": 0}))
        CoordinationSpec(policy='reservation', window=2.0, options={})
        """
        options = self.options_of(spec.options)
        kept = {} if options is None else options.model_dump(exclude_defaults=True)
        return spec if kept == spec.options else dataclasses.replace(spec, options=kept)

    def planner_text(self, options: BaseModel | None, algorithm: str) -> str:
        """The planner a run of this policy uses: its own search, or ``planner.algorithm``.

        Examples
        --------
        >>> entry("reservation").planner_text(entry("reservation").options_of({}), "astar")
        'SIPP on length'
        >>> entry("none").planner_text(None, "aco")
        'aco'
        """
        return algorithm if self.planner is None else self.planner(options)

    def build(self, spec: CoordinationSpec) -> Any:
        """A new policy object for the resolved ``spec`` (``spec.policy`` is this entry)."""
        options = self.options_of(spec.options)
        return self.policy() if options is None else self.policy(options)


#: Policy name -> entry, in the order the commands list them.
POLICIES: dict[str, PolicyEntry] = {}


def register(new: PolicyEntry) -> PolicyEntry:
    """Add ``new`` to :data:`POLICIES` (replacing an entry of the same name); returns it.

    The scenario schema is rebuilt, so that its options are accepted under
    ``coordination.NAME`` (and in ``workshop-sim schema``) from now on.
    """
    others = [e for e in POLICIES.values() if e.name != new.name]
    taken = {"policy", "window"} | {k for e in others for k in (e.field, *e.aliases)}
    clash = sorted(taken & {new.field, *new.aliases})
    if clash:
        raise ValueError(f"policy {new.name!r}: coordination keys {clash} are taken")
    unknown = sorted(set(new.aliases.values()) - set(new.option_names))
    if unknown:
        raise ValueError(f"policy {new.name!r}: aliases of unknown options {unknown}")
    POLICIES[new.name] = new
    _refresh_schema()
    return new


def unregister(name: str) -> None:
    """Remove the entry ``name`` (and its options from the scenario schema)."""
    del POLICIES[name]
    _refresh_schema()


def _refresh_schema() -> None:
    import sys

    # Only once the schema exists: it reads the registry when it is first imported.
    schema = sys.modules.get("workshop_sim.scenario.schema")
    if schema is not None and hasattr(schema, "ScenarioDoc"):
        schema.refresh_coordination()


def entry(name: str) -> PolicyEntry:
    """The entry of the policy ``name``; a :class:`UserError` naming the choices if unknown.

    Examples
    --------
    >>> entry("nope")
    Traceback (most recent call last):
    ...
    workshop_sim.core.errors.UserError: coordination.policy: unknown policy 'nope'; choose from none, load-balancing, reservation, pibt, load-balancing-eta
    """  # noqa: E501
    found = POLICIES.get(name)
    if found is None:
        raise UserError(
            f"coordination.policy: unknown policy {name!r}; choose from {', '.join(POLICIES)}"
        )
    return found


def make_policy(spec: CoordinationSpec) -> Any:
    """Instantiate the policy named by ``spec.policy`` with ``spec.options``.

    Raises :class:`~workshop_sim.core.errors.UserError` for an unknown policy.

    Examples
    --------
    >>> from workshop_sim.scenario.model import CoordinationSpec
    >>> make_policy(CoordinationSpec()).name
    'none'
    >>> make_policy(CoordinationSpec("reservation", options={"refine": 3})).refine
    3
    """
    return entry(spec.policy).build(spec)


#: What ``compare`` runs by default: the paper's comparison, the first the baseline.
DEFAULT_COMPARISON = (GeometricRoutes.name, LoadBalancingPolicy.name)

#: Every model feature the reactive core drives (:mod:`workshop_sim.sim.agv`): the vehicle
#: model, the traffic rules (one-way lanes on the directed graph, capacity zones as
#: resources, speed zones in every move's time: :mod:`workshop_sim.sim.zones`),
#: breakdowns (:mod:`workshop_sim.sim.breakdown`) and batteries and chargers
#: (:mod:`workshop_sim.sim.charging`).
REACTIVE_FEATURES = frozenset(
    {"turning", "acceleration", "handling", "failures", "battery", *TRAFFIC_FEATURES}
)

register(
    PolicyEntry(
        GeometricRoutes.name, GeometricRoutes, mapf=MapfSupport(), features=REACTIVE_FEATURES
    )
)
register(
    PolicyEntry(
        LoadBalancingPolicy.name,
        LoadBalancingPolicy,
        mapf=MapfSupport(),
        features=REACTIVE_FEATURES,
    )
)
register(
    PolicyEntry(
        ReservationPolicy.name,
        ReservationPolicy,
        ReservationOptions,
        mapf=MapfSupport(options={"refine": 2000}),
        aliases={"weights": "weights", "refine": "refine"},
        planner=planner_text,
        # SIPP books turns, the speed profile and handling dwell, searches the directed graph,
        # books capacity zones over time and times speed-limited moves (policies/reservation/);
        # a breakdown cuts the bookings through the broken AGV's cell, a trip to a charger
        # books the charging dwell (policy.py).
        features=frozenset(
            {
                "turning",
                "acceleration",
                "handling",
                "failures",
                "battery",
                "lanes",
                "capacity-zones",
                "speed-zones",
            }
        ),
    )
)
register(
    PolicyEntry(
        PibtTraffic.name,
        PibtTraffic,
        PibtOptions,
        problems=scenario_problems,
        mapf=MapfSupport(one_shot=pibt_solve, connectivity=(4,)),
        # Turns, handling and the moves a speed zone slows take whole ticks; every move goes
        # along the successors of a one-way map; a broken-down or charging AGV is held on its
        # cell, and the others are led round it (policies/pibt/policy.py).
        features=frozenset({"turning", "handling", "lanes", "speed-zones", "failures", "battery"}),
    )
)
register(
    PolicyEntry(
        ArrivalAwareBalancing.name,
        ArrivalAwareBalancing,
        mapf=MapfSupport(),
        # It drives as load-balancing does; only which passages count differs (eta.py).
        features=REACTIVE_FEATURES,
    )
)
