"""Energy and availability of a run, recomputed from the trace alone.

Batteries, chargers and breakdowns show in ``events.csv`` as spans of an AGV's
time, each opened and closed by a pair of events (paired by
:func:`workshop_sim.core.trace.spans` as waits are):

charging
    ``charge_start`` to ``charge_end``, on a charger.
charger wait
    ``charger_wait_start`` to ``charger_wait_end``: standing in a charger's
    queue until it is free.
broken
    ``breakdown`` to ``repaired``: the AGV stands on its cell and drains nothing.

A trip to a charger is the moves whose task is ``charge:NAME``
(:func:`~workshop_sim.core.trace.is_charge_task`).  Each figure is a pure function of the trace
and the scenario, never of the simulator's state, so that ``workshop-sim
check`` recomputes it from a results folder.

Definitions
-----------
charging_time, breakdown_time
    T spent charging and broken, summed over the AGVs.
availability
    The share of the run the fleet was not broken: ``1 - breakdown_time /
    (AGVs * end_time)`` (each AGV's own in ``per_agv``); charging is its own
    share of the utilisation split, not a loss of availability.
charger_utilisation
    The share of the run the chargers spent charging: ``charging_time /
    (chargers * end_time)``; ``null`` in a scenario without chargers.
charger_wait_mean, charger_wait_p95, charger_wait_max
    Statistics of the queue wait of each charge: its charger wait, or 0 when
    the AGV found its charger free; ``null`` in a run without a charge.
charges, breakdowns, battery_empty
    Counts of ``charge_start``, ``breakdown`` and ``battery_empty`` events.
jobs_delayed_by_failure
    The jobs whose AGV broke down while serving them (from the assignment to
    the completion), or that a breakdown handed back to the queue (``requeued``).
min_soc, energy_used, energy_per_job
    The lowest state of charge of any AGV over the run, the kWh drained from
    the batteries, and that per job completed; ``null`` when no AGV has a
    battery.  The state of charge is recomputed by the drain rule of
    docs/energy.md (:func:`agv_energy`): from each AGV's initial charge, its
    moves (loaded from the leg that leaves a job's pickup, :func:`loaded_from`),
    its handling, charging and breakdown spans and its battery's figures.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from workshop_sim.analysis.operations import time_statistics
from workshop_sim.core.cell import format_cell
from workshop_sim.core.grid import Cell, GridMap
from workshop_sim.core.trace import (
    CHARGE_TASK_PREFIX,
    SPAN_EVENTS,
    Event,
    Interval,
    Move,
    detail_cell,
    moves_by_agv,
    spans,
)
from workshop_sim.scenario.model import AgvSpec, Scenario, Station
from workshop_sim.vehicle.battery import ChargeCurve

#: Times in the trace have 6 decimals; differences below this are rounding.
EPS = 1e-6


def _total(intervals: Iterable[Interval]) -> float:
    return sum((t1 - t0 for t0, t1 in intervals), 0.0)


def delayed_jobs(events: Sequence[Event]) -> list[str]:
    """The jobs a breakdown delayed (see ``jobs_delayed_by_failure``), in order of the delay.

    Examples
    --------
    >>> ev = [Event(0.0, "A", "J", "assigned"), Event(2.0, "A", "J", "breakdown", "at=0,1"),
    ...       Event(3.0, "A", "J", "requeued", "task=J"), Event(4.0, "B", "K", "breakdown")]
    >>> delayed_jobs(ev)
    ['J']
    """
    serving: dict[str, str] = {}  # AGV -> the job it serves
    out: dict[str, None] = {}
    for e in sorted(events, key=lambda e: e.t):
        if e.event == "assigned":
            serving[e.agv] = e.task
        elif e.event in ("completed", "requeued"):
            task = e.task or str(e.fields.get("task", ""))
            if e.event == "requeued" and task:
                out.setdefault(task)
            if serving.get(e.agv) == task:
                del serving[e.agv]
        elif e.event == "breakdown" and e.agv in serving:
            out.setdefault(serving[e.agv])
    return list(out)


def availability_metrics(
    events: Sequence[Event],
    agv_ids: Sequence[str],
    end_time: float,
    chargers: int = 0,
) -> dict[str, Any]:
    """The charging, charger and breakdown figures of a run, plus ``per_agv`` rows.

    ``chargers`` is the number of charger cells of the scenario.  The keys are
    always there; in a run without batteries or failures they are 0, or
    ``None`` where undefined (``null`` in ``metrics.json``).

    Examples
    --------
    >>> ev = [Event(1.0, "A", "", "charger_wait_start", "charger=C at=0,1"),
    ...       Event(3.0, "A", "", "charger_wait_end", "charger=C waited=2.000000"),
    ...       Event(3.0, "A", "", "charge_start", "at=0,0 charger=C soc=0.200000"),
    ...       Event(8.0, "A", "", "charge_end", "at=0,0 soc=0.900000")]
    >>> m = availability_metrics(ev, ["A", "B"], end_time=10.0, chargers=1)
    >>> m["charging_time"], m["charger_utilisation"], m["charger_wait_max"], m["availability"]
    (5.0, 0.5, 2.0, 1.0)
    >>> m["per_agv"]["A"]["charges"], m["per_agv"]["B"]["charging_time"]
    (1, 0.0)
    """
    per_span = spans(events, agv_ids, end_time)
    kinds = {"charge_start": "charges", "breakdown": "breakdowns", "battery_empty": "battery_empty"}
    counts = {agv: dict.fromkeys(kinds.values(), 0) for agv in agv_ids}
    for e in events:
        if e.event in kinds and e.agv in counts:
            counts[e.agv][kinds[e.event]] += 1
    per_agv: dict[str, dict[str, Any]] = {}
    for agv in agv_ids:
        broken = _total(per_span["broken"][agv])
        per_agv[agv] = {
            "charging_time": _total(per_span["charging"][agv]),
            "charger_wait_time": _total(per_span["charger_wait"][agv]),
            "breakdown_time": broken,
            "availability": 1.0 - broken / end_time if end_time > 0 else None,
            **counts[agv],
        }
    charging = sum((row["charging_time"] for row in per_agv.values()), 0.0)
    broken = sum((row["breakdown_time"] for row in per_agv.values()), 0.0)
    n_charges = sum(row["charges"] for row in per_agv.values())
    queue = [t1 - t0 for agv in agv_ids for t0, t1 in per_span["charger_wait"][agv]]
    # A charge that found its charger free waited 0.
    queue += [0.0] * max(0, n_charges - len(queue))
    span = len(agv_ids) * end_time
    out: dict[str, Any] = {
        "charging_time": charging,
        "breakdown_time": broken,
        "availability": 1.0 - broken / span if span > 0 else None,
        "charger_utilisation": charging / (chargers * end_time)
        if chargers and end_time > 0
        else None,
        "charges": n_charges,
        "breakdowns": sum(row["breakdowns"] for row in per_agv.values()),
        "battery_empty": sum(row["battery_empty"] for row in per_agv.values()),
        "jobs_delayed_by_failure": len(delayed_jobs(events)),
    }
    for stat in ("mean", "p95", "max"):
        value = time_statistics(queue)[stat]
        out[f"charger_wait_{stat}"] = None if math.isnan(value) else value
    out["per_agv"] = per_agv
    return out


#: Two states of charge closer than this are the same: the trace writes SoC to 6 decimals.
SOC_TOLERANCE = 1e-5

#: The events whose detail carries the SoC (``soc=``) the simulator had then.
SOC_EVENTS = frozenset({"charge_start", "charge_end", "to_charger"})


def loaded_from(
    events: Iterable[Event], with_pickup: Collection[str]
) -> dict[str, list[tuple[float, float]]]:
    """When the load of each job with a pickup (of ``with_pickup``) is on: its intervals.

    It goes on at the end of the pickup: the job's first ``planned`` event
    whose ``reason`` is not ``pickup`` (the leg that leaves the pickup, written
    after any loading there), and stays on to the dropoff.  A job handed back
    to the queue (``requeued``) is unloaded there; when an AGV takes it again
    it loads it again at the pickup, so each turn of the job has its own
    interval.  A job without a pickup has no load to carry: its moves drain
    the empty rate.

    Examples
    --------
    >>> loaded_from([Event(0.0, "A", "J", "planned", "reason=pickup to=0,2"),
    ...              Event(5.0, "A", "J", "planned", "reason=stop to=0,4"),
    ...              Event(7.0, "A", "J", "planned", "reason=dropoff to=0,6"),
    ...              Event(1.0, "B", "K", "planned", "reason=dropoff to=1,1")], {"J"})
    {'J': [(5.0, inf)]}
    >>> loaded_from([Event(0.0, "A", "J", "planned", "reason=dropoff to=0,6"),
    ...              Event(3.0, "A", "J", "requeued", "task=J"),
    ...              Event(8.0, "B", "J", "planned", "reason=pickup to=0,2"),
    ...              Event(9.0, "B", "J", "planned", "reason=dropoff to=0,6")], {"J"})
    {'J': [(0.0, 3.0), (9.0, inf)]}
    """
    out: dict[str, list[tuple[float, float]]] = {}
    on: dict[str, float] = {}
    for e in events:
        if e.task not in with_pickup:
            continue
        if e.event == "planned" and e.fields.get("reason") != "pickup":
            on.setdefault(e.task, e.t)
        elif e.event == "requeued" and e.task in on:
            out.setdefault(e.task, []).append((on.pop(e.task), e.t))
    for task, t in on.items():
        out.setdefault(task, []).append((t, math.inf))
    return out


def _carries(loads: Mapping[str, list[tuple[float, float]]], task: str, t: float) -> bool:
    """Whether a move of ``task`` departing at ``t`` carries its load."""
    return any(t0 <= t < t1 for t0, t1 in loads.get(task, ()))


@dataclass
class AgvEnergy:
    """One AGV's state of charge over the run, as the trace and its battery give it.

    ``points`` are ``(t, soc)`` at every change of what drains or charges the
    battery; in between the SoC is linear in time (a move drains its energy
    evenly over its time).  ``used`` and ``charged`` are kWh drained and
    charged; ``problems`` the ways the trace breaks the energy model.
    """

    points: list[tuple[float, float]] = field(default_factory=list)
    used: float = 0.0
    charged: float = 0.0
    problems: list[str] = field(default_factory=list)

    @property
    def min_soc(self) -> float:
        """The lowest state of charge over the run."""
        return min(soc for _t, soc in self.points)

    def soc_at(self, t: float) -> float:
        """The state of charge at ``t`` (the last point's after the last point).

        Examples
        --------
        >>> AgvEnergy([(0.0, 1.0), (4.0, 0.5), (4.0, 0.5), (6.0, 0.9)]).soc_at(2.0)
        0.75
        """
        times = [p[0] for p in self.points]
        k = bisect.bisect_right(times, t)
        if k == 0:
            return self.points[0][1]
        if k == len(self.points):
            return self.points[-1][1]
        (t0, s0), (t1, s1) = self.points[k - 1], self.points[k]
        return s0 if t1 == t0 else s0 + (s1 - s0) * (t - t0) / (t1 - t0)


@dataclass(frozen=True)
class _Span:
    t0: float
    t1: float
    kind: str  # "move", "handling", "charging" or "broken"
    kwh: float = 0.0  # a move's energy
    curve: ChargeCurve | None = None
    line: int = 0  # the opening event's line of events.csv


def agv_energy(
    agv: AgvSpec,
    moves: Sequence[Move],
    events: Sequence[tuple[int, Event]],
    chargers: Mapping[str, Station],
    grid: GridMap,
    end_time: float,
    loads: Mapping[str, list[tuple[float, float]]],
) -> AgvEnergy:
    """The state of charge of ``agv`` (which has a battery) by the drain rule of docs/energy.md.

    ``moves`` and ``events`` (with their line numbers in ``events.csv``) are
    the AGV's own, in time order; ``chargers`` the charger stations by name,
    ``loads`` :func:`loaded_from` of the trace.  It walks the AGV's time: each
    move drains its length at the loaded or empty rate, handling the handling
    power, charging on a charger adds what its curve gives, a broken AGV
    drains nothing, and every other instant drains the standing power.

    Examples
    --------
    >>> from workshop_sim.vehicle.battery import Battery
    >>> a = AgvSpec("A", (0, 0), battery=Battery(1.0, 0.5, per_metre_empty=0.1, standing_kw=36.0))
    >>> mv = [Move("A", "", (0, 0), (0, 1), 10.0, 11.0)]
    >>> e = agv_energy(a, mv, [], {}, GridMap.from_text(".."), 12.0, {})
    >>> [(t, round(soc, 6)) for t, soc in e.points]
    [(0.0, 0.5), (10.0, 0.4), (11.0, 0.3), (12.0, 0.29)]
    """
    battery = agv.battery
    assert battery is not None
    out = AgvEnergy()
    segments: list[_Span | None] = []
    for m in moves:
        loaded = bool(m.task) and _carries(loads, m.task, m.t_depart)
        length = grid.step_length(m.src, m.dst)
        segments.append(_Span(m.t_depart, m.t_arrive, "move", battery.drive_energy(length, loaded)))
    opened: dict[str, tuple[int, Event]] = {}
    closes = {stop: name for name, (_start, stop) in SPAN_EVENTS.items()}
    for line, e in events:
        if e.event in ("load_start", "unload_start", "charge_start", "breakdown"):
            opened[e.event] = (line, e)
        elif e.event in ("load_end", "unload_end") and f"{e.event[:-4]}_start" in opened:
            line0, start = opened.pop(f"{e.event[:-4]}_start")
            segments.append(_Span(start.t, e.t, "handling", line=line0))
        elif e.event in closes and closes[e.event] != "charger_wait":
            kind = closes[e.event]
            first = SPAN_EVENTS[kind][0]
            if first in opened:
                line0, start = opened.pop(first)
                segments.append(_standing_span(kind, start, e.t, line0, chargers))
    for first, (line0, start) in opened.items():
        kind = {"charge_start": "charging", "breakdown": "broken"}.get(first, "handling")
        segments.append(_standing_span(kind, start, end_time, line0, chargers))
    segments = sorted((s for s in segments if s is not None), key=lambda s: (s.t0, s.t1))

    cap = battery.capacity_kwh
    t, soc = 0.0, battery.initial_soc
    out.points.append((t, soc))

    def stand(until: float) -> None:
        nonlocal t, soc
        if until > t:
            kwh = battery.standing_energy(until - t)
            soc -= kwh / cap
            out.used += kwh
            t = until
            out.points.append((t, soc))

    for seg in segments:
        if seg.t0 < t - EPS:
            out.problems.append(
                f"{agv.id}: {seg.kind} at {seg.t0:g} overlaps what it did until {t:g}"
            )
        stand(seg.t0)
        t0, t1 = max(t, seg.t0), max(t, seg.t1)
        if seg.kind == "move":
            soc -= seg.kwh / cap
            out.used += seg.kwh
        elif seg.kind == "handling":
            kwh = battery.handling_energy(t1 - t0)
            soc -= kwh / cap
            out.used += kwh
        elif seg.kind == "charging" and seg.curve is not None:
            knee = seg.curve.knee
            if soc < knee and t0 + seg.curve.charge_time(soc, knee, cap) < t1:
                # The power changes at the knee: a point there keeps the chart exact.
                out.points.append((t0 + seg.curve.charge_time(soc, knee, cap), knee))
            after = seg.curve.soc_after(soc, t1 - t0, cap)
            out.charged += max(0.0, after - soc) * cap
            soc = max(soc, after)
        t = t1
        out.points.append((t, soc))
    stand(end_time)
    return out


def _standing_span(
    kind: str, start: Event, t1: float, line: int, chargers: Mapping[str, Station]
) -> _Span | None:
    """A handling, charging or broken span from ``start`` to ``t1``; None for a charge that
    names no charger or happens off its cell, which is only standing (check reports it)."""
    if kind != "charging":
        return _Span(start.t, t1, kind, line=line)
    station = chargers.get(str(start.fields.get("charger", "")))
    if station is None or detail_cell(start.fields, "at") != tuple(station.cell):
        return None
    return _Span(start.t, t1, "charging", curve=station.charging, line=line)


def energy_by_agv(
    scenario: Scenario,
    moves: Sequence[Move],
    events: Sequence[Event],
    end_time: float,
) -> dict[str, AgvEnergy]:
    """:func:`agv_energy` of every AGV with a battery.

    Examples
    --------
    >>> from workshop_sim.scenario.model import AgvSpec
    >>> s = Scenario("line", GridMap.from_text("..."), (AgvSpec("A", (0, 0)),), ())
    >>> energy_by_agv(s, [], [], end_time=2.0)
    {}
    """
    chargers = {s.name: s for s in scenario.chargers}
    loads = loaded_from(events, {t.id for t in scenario.tasks if t.pickup is not None})
    own_moves = moves_by_agv(moves)
    own_events: dict[str, list[tuple[int, Event]]] = {}
    for line, e in enumerate(events, start=2):
        own_events.setdefault(e.agv, []).append((line, e))
    return {
        a.id: agv_energy(
            a,
            own_moves.get(a.id, []),
            sorted(own_events.get(a.id, []), key=lambda le: le[1].t),
            chargers,
            scenario.grid,
            end_time,
            loads,
        )
        for a in scenario.agvs
        if a.battery is not None
    }


def energy_metrics(
    scenario: Scenario,
    moves: Sequence[Move],
    events: Sequence[Event],
    end_time: float,
    energy: Mapping[str, AgvEnergy] | None = None,
) -> dict[str, Any]:
    """Every energy and availability figure of ``metrics.json``, plus ``per_agv`` rows.

    :func:`availability_metrics` with the scenario's chargers, and the state of
    charge: ``min_soc`` (the lowest over the run), ``energy_used`` (kWh drained)
    and ``energy_per_job`` (``energy_used`` per job completed, added by the
    caller), ``null`` when no AGV has a battery (each AGV's ``min_soc`` and
    ``energy_used``, ``null`` when it has none).  ``energy`` is
    :func:`energy_by_agv` when the caller has it already.

    Examples
    --------
    >>> from workshop_sim.scenario.model import AgvSpec
    >>> s = Scenario("line", GridMap.from_text("..."), (AgvSpec("A", (0, 0)),), ())
    >>> m = energy_metrics(s, [], [], end_time=2.0)
    >>> m["min_soc"], m["availability"], m["per_agv"]["A"]["min_soc"]
    (None, 1.0, None)
    """
    agv_ids = [a.id for a in scenario.agvs]
    out = availability_metrics(events, agv_ids, end_time, len(scenario.chargers))
    if energy is None:
        energy = energy_by_agv(scenario, moves, events, end_time)
    for agv, row in out["per_agv"].items():
        own = energy.get(agv)
        row["min_soc"] = None if own is None else own.min_soc
        row["energy_used"] = None if own is None else own.used
    out["min_soc"] = min((e.min_soc for e in energy.values()), default=None)
    out["energy_used"] = sum((e.used for e in energy.values()), 0.0) if energy else None
    out["energy_per_job"] = None
    return out


def charge_tasks(scenario: Scenario) -> list[str]:
    """The task column of the trips to each charger of ``scenario`` (``charge:NAME``).

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> from workshop_sim.scenario.model import AgvSpec
    >>> charge_tasks(Scenario("s", GridMap.from_text(".."), (AgvSpec("A", (0, 0)),), ()))
    []
    """
    return [f"{CHARGE_TASK_PREFIX}{s.name}" for s in scenario.chargers]


def _where(line: int, e: Event) -> str:
    return f"events.csv:{line}: {e.agv} {e.event} at {e.t:g}"


def _position(agv: AgvSpec, moves: Sequence[Move], t: float) -> tuple[int, int]:
    """Where ``agv`` stands at ``t``: the end of its last move arrived by then, else its start."""
    k = bisect.bisect_right([m.t_arrive for m in moves], t + EPS)
    return tuple(moves[k - 1].dst) if k else tuple(agv.start)  # type: ignore[return-value]


def _moves_within(moves: Sequence[Move], t0: float, t1: float) -> Move | None:
    """The first move that runs at some time inside ``(t0, t1)``, or None."""
    return next((m for m in moves if m.t_depart < t1 - EPS and m.t_arrive > t0 + EPS), None)


def energy_problems(
    scenario: Scenario, moves: Sequence[Move], events: Sequence[Event], end_time: float
) -> list[str]:
    """Every way the trace breaks the energy and breakdown model; empty when it keeps it.

    Recomputed from the moves, the handling, charging and breakdown events and
    the battery of each AGV (:func:`energy_by_agv`), never from the simulator:

    * the state of charge never falls below 0, and no ``battery_empty`` is written;
    * the ``soc=`` of each ``charge_start``, ``charge_end`` and ``to_charger`` is
      the recomputed one (a higher one is a charge that rose without a charger);
    * a charge happens on the cell of the charger it names, the AGV standing
      there throughout, one AGV per charger at a time;
    * an AGV waits for a charger on one of its queue cells or where it left for it;
    * a broken AGV stands on its cell until it is repaired;
    * only an AGV with a battery has energy events, only one with failures breaks down.

    Each problem names the row of ``events.csv`` (or the AGV and the time).

    Examples
    --------
    >>> from workshop_sim.vehicle.battery import Battery, ChargeCurve
    >>> s = Scenario("line", GridMap.from_text("..."),
    ...              (AgvSpec("A", (0, 0), battery=Battery(1.0, 0.5, standing_kw=36.0)),), (),
    ...              stations=(Station("C", (0, 2), "charger", charging=ChargeCurve(36.0)),))
    >>> ev = [Event(2.0, "A", "", "charge_start", "at=0,0 charger=C soc=0.480000"),
    ...       Event(3.0, "A", "", "charge_end", "at=0,0 soc=0.490000")]
    >>> for p in energy_problems(s, [], ev, end_time=3.0):
    ...     print(p)
    events.csv:2: A charge_start at 2: charges at 0,0, but charger C is at 0,2: the charge rises without a charger
    events.csv:3: A charge_end at 3: soc=0.49, but the trace gives 0.47: the charge rises without a charger
    """  # noqa: E501
    problems: list[str] = []
    agvs = {a.id: a for a in scenario.agvs}
    chargers = {s.name: s for s in scenario.chargers}
    energy = energy_by_agv(scenario, moves, events, end_time)
    own_moves = moves_by_agv(moves)
    for agv, own in energy.items():
        problems.extend(own.problems)
        low = next((p for p in own.points if p[1] < -SOC_TOLERANCE), None)
        if low is not None:
            problems.append(
                f"{agv}: the charge falls below 0 at {low[0]:g} (soc {low[1]:.6f}): it ran empty"
            )
    rising = "the charge rises without a charger"
    charging: dict[str, list[tuple[float, float, str]]] = {}
    left_from: dict[str, Cell] = {}  # where each AGV stood when it last left for a charger
    per_span = spans(events, list(agvs), end_time)
    for line, e in enumerate(events, start=2):
        agv = agvs.get(e.agv)
        if agv is None or not (e.event in SOC_EVENTS or e.event.startswith(("charge", "battery"))):
            if agv is not None and e.event in ("breakdown", "repaired"):
                problems.extend(_breakdown_problems(line, e, agv, own_moves.get(agv.id, [])))
            continue
        where = _where(line, e)
        if agv.battery is None:
            problems.append(f"{where}: {agv.id} has no battery")
            continue
        if e.event == "battery_empty":
            problems.append(f"{where}: the AGV ran empty")
        written = e.fields.get("soc")
        if e.event in SOC_EVENTS:
            soc = _soc_value(written)
            fresh = energy[agv.id].soc_at(e.t)
            if soc is None:
                problems.append(f"{where}: no soc= figure ({e.detail!r})")
            elif soc > fresh + SOC_TOLERANCE:
                problems.append(f"{where}: soc={soc:g}, but the trace gives {fresh:.6g}: {rising}")
            elif soc < fresh - SOC_TOLERANCE:
                problems.append(f"{where}: soc={soc:g}, but the trace gives {fresh:.6g}")
        own = own_moves.get(agv.id, [])
        if e.event == "to_charger":
            left_from[agv.id] = _position(agv, own, e.t)
        if e.event == "charge_start":
            name = str(e.fields.get("charger", ""))
            station, at = chargers.get(name), detail_cell(e.fields, "at")
            stands = _position(agv, own, e.t)
            if station is None:
                problems.append(f"{where}: {name!r} is not a charger of the scenario: {rising}")
                continue
            if at != tuple(station.cell) or stands != tuple(station.cell):
                there = at if at != tuple(station.cell) else stands
                problems.append(
                    f"{where}: charges at {format_cell(there)}, but charger {name} is at "
                    f"{format_cell(station.cell)}: {rising}"
                )
            end = next((t1 for t0, t1 in per_span["charging"][agv.id] if t0 == e.t), e.t)
            moving = _moves_within(own, e.t, end)
            if moving is not None:
                problems.append(
                    f"{where}: moves at {moving.t_depart:g} while charging (until {end:g}): "
                    f"{rising}"
                )
            charging.setdefault(name, []).append((e.t, end, agv.id))
        elif e.event == "charger_wait_start":
            problems.extend(_queue_problems(line, e, agv, own, chargers, left_from.get(agv.id)))
    for agv, broken in per_span["broken"].items():
        for t0, t1 in broken:
            moving = _moves_within(own_moves.get(agv, []), t0, t1)
            if moving is not None:
                problems.append(
                    f"{agv}: moves at {moving.t_depart:g} while broken (from {t0:g} to {t1:g})"
                )
    for name, uses in sorted(charging.items()):
        uses.sort()
        for (a0, a1, a), (b0, _b1, b) in itertools.pairwise(uses):
            if b0 < a1 - EPS:
                problems.append(
                    f"charger {name}: {a} charges from {a0:g} to {a1:g}, {b} from {b0:g}: "
                    "one AGV at a time"
                )
    return problems


def _soc_value(text: object) -> float | None:
    try:
        value = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _queue_problems(
    line: int,
    e: Event,
    agv: AgvSpec,
    moves: Sequence[Move],
    chargers: Mapping[str, Station],
    left_from: Cell | None,
) -> list[str]:
    """Where an AGV waits for a charger: on the cell it names, a queue cell of it, or where it
    stood when it left for the charger (``left_from``), or its home."""
    where = _where(line, e)
    name = str(e.fields.get("charger", ""))
    station, at = chargers.get(name), detail_cell(e.fields, "at")
    if station is None:
        return [f"{where}: {name!r} is not a charger of the scenario"]
    stands = _position(agv, moves, e.t)
    if at != stands:
        return [
            f"{where}: waits at {e.fields.get('at')}, but the trace has it at {format_cell(stands)}"
        ]
    if stands not in {tuple(c) for c in station.queue} | {tuple(agv.start), left_from}:
        return [
            f"{where}: waits for {name} at {format_cell(stands)}, neither one of its queue "
            "cells nor where the AGV left for it"
        ]
    return []


def _breakdown_problems(line: int, e: Event, agv: AgvSpec, moves: Sequence[Move]) -> list[str]:
    """A breakdown or repair happens to an AGV that can break down, where it stands."""
    if agv.failures is None:
        return [f"{_where(line, e)}: {agv.id} has no failures"]
    stands, at = _position(agv, moves, e.t), detail_cell(e.fields, "at")
    if at is not None and at != stands:
        return [
            f"{_where(line, e)}: at {format_cell(at)}, but the trace has it at "
            f"{format_cell(stands)}"
        ]
    return []
