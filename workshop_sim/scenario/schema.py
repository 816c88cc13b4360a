"""The scenario document as pydantic models: types, defaults, and the JSON Schema.

These models describe what a user may *write*; they check types, ranges and
unknown keys.  Whatever needs the map or several sections at once (cells on the
map, station names, ids, reachability) is checked afterwards by
:mod:`workshop_sim.scenario.checks`, and :mod:`workshop_sim.scenario.load`
turns the result into the resolved :class:`~workshop_sim.scenario.model.Scenario`.

Every model is strict (``"1.5"`` is not a number, ``true`` is not an integer,
``.inf`` and ``.nan`` are not accepted) and forbids unknown keys.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PlainValidator,
    WithJsonSchema,
    create_model,
)
from pydantic.fields import FieldInfo

from workshop_sim.core import limits
from workshop_sim.core.traffic import ARROWS, DIRECTIONS
from workshop_sim.scenario.model import DISPATCH_RULES
from workshop_sim.vehicle.battery import CHARGER_CHOICES, FAILURE_CLOCKS, ON_FAILURE
from workshop_sim.vehicle.durations import Duration
from workshop_sim.vehicle.heading import HEADING_NAMES

#: A cell written as ``[row, col]`` (0-based) or as the name of a station.
CELL_JSON_SCHEMA: dict[str, Any] = {
    "anyOf": [
        {
            "type": "array",
            "items": {"type": "integer"},
            "minItems": 2,
            "maxItems": 2,
            "description": "[row, col], 0-based",
        },
        {"type": "string", "description": "a station name"},
    ]
}


def _cell_ref(value: Any) -> list[int] | str:
    if isinstance(value, str):
        return value
    if (
        isinstance(value, list | tuple)
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        return [int(value[0]), int(value[1])]
    raise ValueError(f"expected [row, col] with two integers or a station name, got {value!r}")


CellRef = Annotated[list[int] | str, PlainValidator(_cell_ref), WithJsonSchema(CELL_JSON_SCHEMA)]


def _identifier(value: str) -> str:
    if not limits.is_identifier(value):
        raise ValueError(f"{limits.ID_RULE}, got {value!r}")
    return value


#: A name or id (scenario name, AGV, task and station ids, id prefixes): used in file
#: names and CSV cells, so restricted to :data:`workshop_sim.core.limits.ID_PATTERN`.
Identifier = Annotated[
    str,
    AfterValidator(_identifier),
    WithJsonSchema(
        {"type": "string", "pattern": f"^{limits.ID_PATTERN}$", "maxLength": limits.MAX_ID_CHARS}
    ),
]

NonNegative = Annotated[float, Field(ge=0)]
Positive = Annotated[float, Field(gt=0)]

#: A duration written as T (a number >= 0) or a one-key distribution mapping.
DURATION_JSON_SCHEMA: dict[str, Any] = {
    "anyOf": [
        {"type": "number", "minimum": 0, "description": "T"},
        {
            "type": "object",
            "minProperties": 1,
            "maxProperties": 1,
            "description": "{constant: T} | {uniform: [low, high]} | "
            "{triangular: [low, mode, high]} | {exponential: mean}",
        },
    ]
}


def _duration(value: Any) -> Any:
    # Checked here (with the line of its key); the loader builds the Duration again.
    try:
        duration = Duration.from_data(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(str(exc)) from None
    if duration.high > limits.MAX_UNTIL and duration.kind != "exponential":
        raise ValueError(f"at most {limits.MAX_UNTIL:g} T")
    if duration.kind == "exponential" and duration.mean > limits.MAX_UNTIL:
        raise ValueError(f"a mean of at most {limits.MAX_UNTIL:g} T")
    return value


#: A duration (:class:`~workshop_sim.vehicle.durations.Duration`): a number or a distribution.
DurationRef = Annotated[Any, PlainValidator(_duration), WithJsonSchema(DURATION_JSON_SCHEMA)]

#: A heading name, N, NE, E, ... NW (:mod:`workshop_sim.vehicle.heading`).
HeadingName = Literal[HEADING_NAMES]


#: A lane direction written as ``[dr, dc]`` (a unit offset) or as an arrow.
DIRECTION_JSON_SCHEMA: dict[str, Any] = {
    "anyOf": [
        {
            "type": "array",
            "items": {"type": "integer", "minimum": -1, "maximum": 1},
            "minItems": 2,
            "maxItems": 2,
            "description": "[dr, dc], one of the eight unit offsets",
        },
        {"type": "string", "enum": list(ARROWS), "description": "an arrow of the map grid"},
    ]
}


def _direction(value: Any) -> list[int]:
    if isinstance(value, str) and value in ARROWS:
        return list(ARROWS[value])
    if (
        isinstance(value, list | tuple)
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
        and (value[0], value[1]) in DIRECTIONS
    ):
        return [int(value[0]), int(value[1])]
    raise ValueError(
        f"expected [dr, dc], one of the eight unit offsets, or one of '>', '<', '^', 'v'; "
        f"got {value!r}"
    )


DirectionRef = Annotated[
    list[int], PlainValidator(_direction), WithJsonSchema(DIRECTION_JSON_SCHEMA)
]


class _Section(BaseModel):
    # allow_inf_nan=False: `until: .inf` would let a run never end, and NaN compares false.
    model_config = ConfigDict(
        extra="forbid", strict=True, populate_by_name=True, allow_inf_nan=False
    )


class RandomMapDoc(_Section):
    """A map whose cells are obstacles independently with probability ``obstacle_density``."""

    rows: Annotated[int, Field(ge=1, le=limits.MAX_CELLS, description="number of rows")]
    cols: Annotated[int, Field(ge=1, le=limits.MAX_CELLS, description="number of columns")]
    obstacle_density: Annotated[float, Field(ge=0, le=1)] = 0.2
    seed: Annotated[int, Field(ge=0)] | None = Field(
        default=None, description="seed of the map; defaults to the scenario seed"
    )


class MapDoc(_Section):
    """The workshop floor: exactly one of ``grid``, ``file`` or ``random``."""

    grid: str | None = Field(
        default=None,
        description="rows of '.' (free), '#' or '@' (blocked) and '>', '<', '^', 'v' "
        "(free one-way cells), equal lengths",
    )
    file: str | None = Field(
        default=None, description="MovingAI .map file, relative to the scenario file"
    )
    random: RandomMapDoc | None = None
    cell_size: Positive = Field(default=1.0, description="side of one cell in metres")
    connectivity: Literal[4, 8] = 8
    corner_cutting: bool = Field(
        default=False, description="allow diagonal moves past a blocked orthogonal neighbour"
    )


Fraction = Annotated[float, Field(ge=0, le=1)]


class BatteryDoc(_Section):
    """A battery (docs/energy.md): top level for every AGV, under ``fleet`` or an AGV to override.

    Keys left out inherit from the level above (top level, then ``fleet``, then the AGV).
    """

    capacity: Positive | None = Field(default=None, description="usable capacity in kWh")
    initial: Fraction | None = Field(
        default=None, description="state of charge at time 0, a fraction 0..1; default 1"
    )
    per_metre_empty: NonNegative | None = Field(
        default=None, description="kWh per metre driven without a load; default 0"
    )
    per_metre_loaded: NonNegative | None = Field(
        default=None, description="kWh per metre driven with a load; default 0"
    )
    standing_power: NonNegative | None = Field(
        default=None, description="kW drawn while standing; default 0"
    )
    handling_power: NonNegative | None = Field(
        default=None, description="kW drawn while loading or unloading; default standing_power"
    )


class ChargerDoc(_Section):
    """A charger's power: constant, or tapering to ``taper_power`` above ``taper_above``."""

    power: Positive = Field(description="charging power in kW")
    taper_above: Annotated[float, Field(gt=0, lt=1)] | None = Field(
        default=None, description="state of charge (fraction) above which taper_power applies"
    )
    taper_power: Positive | None = Field(default=None, description="kW above taper_above")


class ChargingDoc(_Section):
    """The charging strategy of every AGV with a battery."""

    charge_below: Fraction = Field(
        default=0.3, description="after a job, charge when the state of charge is below this"
    )
    charge_until: Fraction = Field(default=0.9, description="charge until this state of charge")
    opportunity: bool = Field(default=False, description="charge while idle when a charger is free")
    choice: Literal[CHARGER_CHOICES] = Field(
        default=CHARGER_CHOICES[0],
        description="nearest-free: the nearest free charger (else the nearest); shortest-wait: "
        "the least expected travel and queue time",
    )
    reserve: Fraction = Field(
        default=0.05,
        description="state of charge kept after a job and the trip to the nearest charger",
    )


class FailuresDoc(_Section):
    """Breakdowns: top level for every AGV, under ``fleet`` or an AGV to override (key by key)."""

    mtbf: DurationRef | None = Field(
        default=None, description="T between failures; a number is the mean of an exponential"
    )
    mttr: DurationRef | None = Field(
        default=None, description="T to repair; a number is the mean of an exponential"
    )
    clock: Literal[FAILURE_CLOCKS] | None = Field(
        default=None,
        description="operating: mtbf counts working time only (default); clock: all the time",
    )
    on_failure: Literal[ON_FAILURE] | None = Field(
        default=None, description="resume the task after the repair (default), or requeue it"
    )


class StationDoc(_Section):
    """A named cell: a machine, a warehouse or a parking place."""

    name: Identifier
    cell: CellRef
    kind: Literal["machine", "warehouse", "parking", "charger"] = "machine"
    handling_time: DurationRef | None = Field(
        default=None, description="T to load or unload here (a number or a distribution)"
    )
    charging: ChargerDoc | None = Field(default=None, description="a charger's power")
    queue: Annotated[list[CellRef], Field(max_length=limits.MAX_STOPS)] | None = Field(
        default=None, description="cells where AGVs wait for this charger, nearest first"
    )


class AgvDoc(_Section):
    """One vehicle, parked at ``start`` when the simulation begins."""

    id: Identifier
    start: CellRef
    speed: Positive = Field(default=1.0, description="metres per T")
    heading: HeadingName | None = Field(
        default=None, description="where it faces at the start; default E"
    )
    battery: BatteryDoc | None = Field(default=None, description="this AGV's battery keys")
    failures: FailuresDoc | None = Field(default=None, description="this AGV's failure keys")


class FleetDoc(_Section):
    """``count`` identical AGVs named ``{prefix}1..{prefix}N``, parked at ``homes`` in order."""

    count: Annotated[int, Field(ge=1, le=limits.MAX_AGVS)]
    homes: list[CellRef] | None = Field(
        default=None,
        description="home cells or station names, one per AGV; default: the parking stations",
    )
    speed: Positive = 1.0
    prefix: Identifier = "AGV"
    heading: HeadingName | None = Field(
        default=None, description="where every AGV faces at the start; default E"
    )
    battery: BatteryDoc | None = Field(default=None, description="the fleet's battery keys")
    failures: FailuresDoc | None = Field(default=None, description="the fleet's failure keys")


class HandlingDoc(_Section):
    """A job's own handling times at its pickup and dropoff (instead of the stations')."""

    pickup: DurationRef | None = None
    dropoff: DurationRef | None = None


class VehicleDoc(_Section):
    """The vehicle model of every AGV: turn time, acceleration and braking (default: ideal)."""

    turn_time: Annotated[float, Field(ge=0, le=limits.MAX_UNTIL)] = Field(
        default=0.0, description="T per 90 degrees of heading change, turning on the spot"
    )
    acceleration: Positive | None = Field(default=None, description="m/T^2; default: at once")
    deceleration: Positive | None = Field(default=None, description="m/T^2; default: at once")


class DispatchDoc(_Section):
    """How released tasks are given to free AGVs, and how many may be open at once."""

    rule: Literal[DISPATCH_RULES] = Field(
        default=DISPATCH_RULES[0],
        description="task-order: each task in priority order to the AGV that reaches it first; "
        "nearest-task: each free AGV takes the nearest task; matching: a minimum-cost assignment "
        "of free AGVs to tasks",
    )
    pool: Annotated[int, Field(ge=1, le=limits.MAX_TASKS)] | None = Field(
        default=None,
        description="at most this many tasks released and not completed; the next is released "
        "when one completes (default: no limit)",
    )
    job_weight: Annotated[float, Field(ge=0, le=1000)] = Field(
        default=0.0,
        description="nearest-task and matching: add this times each task's own route "
        "(pickup to dropoff) to its cost, so that short tasks go first when tasks queue",
    )
    end_game: bool = Field(
        default=False,
        description="matching: once every task is released and no more wait than AGVs take "
        "part, pair them for the earliest latest completion (the makespan)",
    )
    routes: bool = Field(
        default=False,
        description="matching: once every task is released, keep a route of the queued tasks "
        "per AGV for the earliest makespan, each parked AGV taking its route's first task; "
        "implies end_game",
    )


class TaskDoc(_Section):
    """One transport job: drive to ``pickup`` (if any), through ``stops``, then to ``dropoff``."""

    id: Identifier
    dropoff: CellRef
    pickup: CellRef | None = None
    stops: Annotated[list[CellRef], Field(max_length=limits.MAX_STOPS)] | None = Field(
        default=None, description="cells visited in order after the pickup, before the dropoff"
    )
    priority: float = Field(default=0.0, description="lower is more urgent; ties FIFO")
    release: NonNegative = Field(default=0.0, description="time (T) the job becomes available")
    agv: Identifier | None = Field(default=None, description="fix the job to this AGV id")
    handling: HandlingDoc | None = Field(
        default=None, description="handling times of this job, instead of its stations'"
    )


class PriorityDistributionDoc(_Section):
    """Priorities drawn from ``values`` with probabilities proportional to ``weights``."""

    values: Annotated[list[float], Field(min_length=1)]
    weights: list[NonNegative] | None = Field(
        default=None, description="relative weights, one per value; default: all equal"
    )


def _fixed_priority(value: Any) -> Any:
    # A bare number is the one-value distribution; keeping a single model (not a
    # union) gives error locations without pydantic's union-member tags.
    if isinstance(value, int | float) and not isinstance(value, bool):
        return {"values": [value]}
    return value


PRIORITY_JSON_SCHEMA: dict[str, Any] = {
    "anyOf": [
        {"type": "number", "description": "every job gets this priority"},
        {
            "type": "object",
            "properties": {
                "values": {"type": "array", "items": {"type": "number"}, "minItems": 1},
                "weights": {"type": "array", "items": {"type": "number", "minimum": 0}},
            },
            "required": ["values"],
            "additionalProperties": False,
            "description": "priorities drawn from values, with relative weights",
        },
    ],
    "default": 0,
}


class GeneratedTasksDoc(_Section):
    """Jobs arriving as a Poisson process, with stations drawn from choices.

    Give exactly one of ``count`` (number of jobs) or ``horizon`` (jobs arriving
    before this time).
    """

    rate: Positive = Field(description="mean arrivals per T")
    count: Annotated[int, Field(ge=1, le=limits.MAX_TASKS)] | None = None
    horizon: Positive | None = None
    start: NonNegative = Field(default=0.0, description="time (T) the arrivals begin")
    priority: Annotated[
        PriorityDistributionDoc,
        BeforeValidator(_fixed_priority),
        WithJsonSchema(PRIORITY_JSON_SCHEMA),
    ] = Field(default_factory=lambda: PriorityDistributionDoc(values=[0]))
    from_: list[CellRef] | None = Field(
        default=None, alias="from", description="pickup choices; omit for jobs without pickup"
    )
    to: Annotated[list[CellRef], Field(min_length=1, description="dropoff choices")]
    prefix: Identifier = "G"


class PlannerDoc(_Section):
    """The route planner and its parameters (the ACO ones are ignored by A*)."""

    algorithm: str = "astar"
    ants: Annotated[int, Field(ge=1, le=limits.MAX_ANTS)] | None = None
    iterations: Annotated[int, Field(ge=1, le=limits.MAX_ITERATIONS)] | None = None
    alpha: Annotated[float, Field(ge=0, le=limits.MAX_EXPONENT)] | None = None
    beta: Annotated[float, Field(ge=0, le=limits.MAX_EXPONENT)] | None = None
    rho: Annotated[float, Field(ge=0, le=1)] | None = None
    q: Positive | None = None
    rho_max: Annotated[float, Field(ge=0, le=1)] | None = None
    rho_min: Annotated[float, Field(ge=0, le=1)] | None = None
    rho_schedule: Literal["constant", "falling", "literal", "rising"] | None = None
    tau0: Positive | None = None
    step_guard: (
        Annotated[
            str,
            Field(pattern=f"^({limits.STEP_GUARD_PATTERN})$"),
        ]
        | None
    ) = None

    def params(self) -> dict[str, Any]:
        """The parameters that were given, as planner keyword arguments.

        Examples
        --------
        >>> PlannerDoc(algorithm="aco", ants=10).params()
        {'ants': 10}
        """
        return self.model_dump(exclude={"algorithm"}, exclude_none=True)


class CoordinationBase(_Section):
    """How AGVs share the floor, and the record-point window W.

    The coordination section is this model plus, for every registered policy
    with options, the key named after the policy holding them, and the
    policy's flat aliases (:mod:`workshop_sim.policies.registry`).
    """

    policy: str = "none"
    window: Positive = Field(default=2.0, description="record-point window W in T")


def _with_bounds(info: FieldInfo) -> Any:
    """The annotation of an options field with its bounds (``ge``, ``le``, ...), or None."""
    ann = Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation
    return ann | None


def coordination_doc() -> type[CoordinationBase]:
    """The coordination section's model for the policies registered now.

    Examples
    --------
    >>> doc = coordination_doc().model_validate({"policy": "reservation",
    ...                                          "reservation": {"refine": 5}})
    >>> doc.reservation.refine, doc.refine
    (5, None)
    """
    from workshop_sim.policies.registry import POLICIES

    names = {"type": "string", "enum": list(POLICIES), "description": "a registered policy"}
    fields: dict[str, Any] = {"policy": (Annotated[str, WithJsonSchema(names)], "none")}
    for entry in POLICIES.values():
        if entry.options is None:
            continue
        fields[entry.field] = (
            entry.options | None,
            Field(
                default=None,
                alias=entry.name,
                description=f"options of policy {entry.name} (used when it is the policy)",
            ),
        )
        for flat, option in entry.aliases.items():
            info = entry.options.model_fields[option]
            fields[flat] = (
                _with_bounds(info),
                Field(
                    default=None,
                    description=f"alias of {entry.name}.{option}: {info.description}",
                ),
            )
    return create_model(
        "CoordinationDoc", __base__=CoordinationBase, __doc__=CoordinationBase.__doc__, **fields
    )


CoordinationDoc = coordination_doc()


class SimulationDoc(_Section):
    """When to stop, how long a blocked AGV waits before re-planning, and the warm-up."""

    until: Annotated[float, Field(gt=0, le=limits.MAX_UNTIL)] = Field(
        default=1000.0, description="time cap in T"
    )
    replan_after: Positive = Field(
        default=3.0, description="wait (T) before a blocked AGV re-plans"
    )
    backoff_delay: Positive = Field(
        default=1.0,
        description="pause (T) after a back-off, and between a parked AGV's tries to move aside",
    )
    warmup: NonNegative = Field(
        default=0.0,
        description="start (T) of the steady state for throughput_steady and lead/queue times",
    )


class LaneDoc(_Section):
    """One-way cells, in one of three forms: ``from``/``to`` (a straight run whose cells all
    get the direction from -> to), ``path`` (consecutive adjacent cells, each with the
    direction of the step out of it, the last with that of the step into it), or
    ``cells`` with a ``direction``."""

    from_: CellRef | None = Field(
        default=None, alias="from", description="first cell of a straight run"
    )
    to: CellRef | None = Field(default=None, description="last cell of the run")
    path: Annotated[list[CellRef], Field(max_length=limits.MAX_CELLS)] | None = Field(
        default=None, description="consecutive adjacent cells, in the direction of travel"
    )
    cells: Annotated[list[CellRef], Field(max_length=limits.MAX_CELLS)] | None = Field(
        default=None, description="cells that all get direction"
    )
    direction: DirectionRef | None = Field(
        default=None, description="[dr, dc] or an arrow; only with cells"
    )


class RectDoc(_Section):
    """The cells of a rectangle, ``from`` and ``to`` its opposite corners (both included)."""

    from_: CellRef = Field(alias="from")
    to: CellRef


class ZoneDoc(_Section):
    """A named set of cells (``cells`` or ``rect``) with a capacity and/or a speed limit."""

    name: Identifier
    cells: Annotated[list[CellRef], Field(max_length=limits.MAX_CELLS)] | None = None
    rect: RectDoc | None = Field(
        default=None, description="a rectangle; its blocked cells are not part of the zone"
    )
    capacity: Annotated[int, Field(ge=1, le=limits.MAX_AGVS)] | None = Field(
        default=None, description="at most this many AGVs inside at once"
    )
    speed_limit: Positive | None = Field(default=None, description="m/T inside the zone")


class ScenarioDoc(_Section):
    """A workshop scenario as written in YAML.

    Examples
    --------
    >>> doc = ScenarioDoc.model_validate({"name": "t", "map": {"grid": "..."},
    ...                                   "agvs": [{"id": "A", "start": [0, 0]}]})
    >>> doc.agvs[0].speed, doc.simulation.until
    (1.0, 1000.0)
    """

    model_config = ConfigDict(
        extra="forbid",
        strict=True,
        populate_by_name=True,
        allow_inf_nan=False,
        title="workshop-sim scenario",
    )

    name: Identifier = Field(description="names the default results folder results/NAME")
    description: str | None = None
    seed: int = Field(default=0, ge=0, description="root seed of every random stream in the run")
    map: MapDoc
    stations: list[StationDoc] = Field(default_factory=list)
    agvs: Annotated[list[AgvDoc], Field(max_length=limits.MAX_AGVS)] | None = Field(
        default=None, description="give agvs or fleet"
    )
    fleet: FleetDoc | None = None
    tasks: Annotated[list[TaskDoc], Field(max_length=limits.MAX_TASKS)] = Field(
        default_factory=list
    )
    generated_tasks: GeneratedTasksDoc | None = None
    planner: PlannerDoc = Field(default_factory=PlannerDoc)
    coordination: CoordinationDoc = Field(default_factory=CoordinationDoc)
    simulation: SimulationDoc = Field(default_factory=SimulationDoc)
    vehicle: VehicleDoc = Field(default_factory=VehicleDoc)
    dispatch: DispatchDoc = Field(default_factory=DispatchDoc)
    battery: BatteryDoc | None = Field(default=None, description="every AGV's battery")
    charging: ChargingDoc | None = Field(
        default=None, description="the charging strategy (needs a battery)"
    )
    failures: FailuresDoc | None = Field(default=None, description="every AGV's breakdowns")
    lanes: Annotated[list[LaneDoc], Field(max_length=limits.MAX_CELLS)] = Field(
        default_factory=list, description="one-way cells (beside the arrows of map.grid)"
    )
    zones: Annotated[list[ZoneDoc], Field(max_length=limits.MAX_CELLS)] = Field(
        default_factory=list, description="capacity and speed zones"
    )


def refresh_coordination() -> None:
    """Rebuild the coordination section from the registry (after a policy is registered)."""
    global CoordinationDoc
    CoordinationDoc = coordination_doc()
    info = ScenarioDoc.model_fields["coordination"]
    info.annotation = CoordinationDoc
    info.default_factory = CoordinationDoc
    ScenarioDoc.model_rebuild(force=True)


def json_schema() -> dict[str, Any]:
    """The JSON Schema of a scenario file, for editor completion.

    Examples
    --------
    >>> s = json_schema()
    >>> s["title"], "map" in s["required"], s["additionalProperties"]
    ('workshop-sim scenario', True, False)
    """
    return ScenarioDoc.model_json_schema(by_alias=True)
