"""Whether a trace follows the vehicle model: turns, handling and the speed profile.

``workshop-sim check`` walks each AGV's moves and events with its own state,
from the model as :mod:`workshop_sim.vehicle.motion` documents it (it does not
run or import the simulator):

* **Stands.**  Between two moves an AGV stands on a cell, from the arrival of
  the move into it to the departure of the move out of it (its start cell from
  time 0).  Every turn, handling and emergency-stop event falls within a stand,
  on the stand's cell, so the cell is held throughout (the holding rule holds a
  cell from arrival to departure).  A stand is a *stop* when it lasts, when the
  AGV turns, handles, completes a job or stops in an emergency there, at the
  pickup of the job it serves (a leg ends there: where the AGV plans its next
  leg, else the first time it reaches the pickup), and at its start cell.
* **Moves.**  A move of ``L`` m at speed ``v`` takes at least ``L/v``, plus
  ``v/(2a)`` when it leaves a stop, plus ``v/(2b)`` when it ends in one, unless
  the stop was an emergency stop (written once, on arriving): then the AGV
  arrived at speed, and stands at least ``v/(2b)`` before it moves on.  The
  AGV's last stand is a stop unless the run ended so soon after it that the
  AGV may have been on a next move, not yet written (it passed at speed).
* **Turns.**  The AGV starts facing its ``heading``; a move turns it along
  itself.  When turning takes time, a move in another direction must follow a
  ``turn_start``/``turn_end`` pair on its cell, from the heading the AGV had to
  the move's, lasting ``turn_time`` per 90 degrees.
* **Handling.**  A job with a handling time at its pickup (dropoff) is loaded
  (unloaded) there by its AGV: ``load_start``/``load_end``
  (``unload_start``/``unload_end``) on that cell, lasting the seeded draw
  :meth:`~workshop_sim.scenario.model.Scenario.handling_time` written in its
  ``duration=``; the job completes after its ``unload_end``.

A turn or a handling ends before the next one starts.  Each problem names the
row: the AGV, the cell and the time, and the line of ``events.csv``.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

from workshop_sim.core.cell import format_cell
from workshop_sim.core.grid import Cell
from workshop_sim.core.trace import Event, Move, detail_cell
from workshop_sim.scenario.model import Scenario, TaskSpec
from workshop_sim.vehicle.heading import heading_name, heading_of, parse_heading, turn_steps
from workshop_sim.vehicle.motion import move_time

#: Times in the trace have 6 decimals; differences below this are rounding.
EPS = 1e-6

#: A move may be this much (relative) faster than the model's time: speeds and times
#: are written to 6 decimals.
SPEED_TOLERANCE = 1e-5

#: The events of the vehicle model, each with the action it opens or closes.
OPENS = {"turn_start": "turn", "load_start": "load", "unload_start": "unload"}
CLOSES = {"turn_end": "turn", "load_end": "load", "unload_end": "unload"}
VEHICLE_EVENTS = frozenset({*OPENS, *CLOSES, "emergency_stop"})

#: Events after which the AGV stands still: it stopped there.
_STOPS = frozenset({"turn_start", "load_start", "unload_start", "emergency_stop", "completed"})

#: The stop of a job each handling action happens at.
_STOP_OF = {"load": "pickup", "unload": "dropoff"}


@dataclass
class _Stand:
    """An AGV standing on ``cell`` from ``arrive`` to ``depart`` (``inf``: to the end)."""

    cell: Cell
    arrive: float
    depart: float
    moved_in: bool = True  # False for the start cell
    events: list[tuple[int, Event]] = field(default_factory=list)
    stop: bool = False
    emergency: tuple[int, Event] | None = None


@dataclass
class _Service:
    """What the AGV did for the job it serves: which handling actions ended."""

    task: TaskSpec
    done: set[str] = field(default_factory=set)


def _where(line: int, e: Event) -> str:
    at = e.fields.get("at")
    cell = f" at {at}" if isinstance(at, str) else ""
    return f"events.csv:{line}: {e.agv} {e.event}{cell} at {e.t:g}"


def _move_where(m: Move) -> str:
    return f"{m.agv} {format_cell(m.src)}->{format_cell(m.dst)} at {m.t_depart:g}"


def _number(text: object) -> float | None:
    """The finite number ``text`` spells, or None."""
    try:
        value = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def read_heading(text: object) -> int | None:
    """The heading an event field names (``E``, ``NW``, ...), or None.

    Examples
    --------
    >>> read_heading("SW"), read_heading("up"), read_heading(True)
    (5, None, None)
    """
    try:
        return parse_heading(text) if isinstance(text, str) else None
    except ValueError:
        return None


def vehicle_problems(
    moves: Sequence[Move], events: Sequence[Event], scenario: Scenario, end_time: float
) -> list[str]:
    """Every way the trace breaks the vehicle model of ``scenario`` (see the module docstring).

    ``events`` are the rows of ``events.csv`` in file order (their lines are
    named); rows of unknown AGVs or without finite times are left to the other
    checks.  Without a vehicle model or handling, and without vehicle events,
    there is nothing to check.

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> from workshop_sim.scenario.model import AgvSpec
    >>> from workshop_sim.vehicle.model import VehicleModel
    >>> s = Scenario("s", GridMap.from_text("..\\n.."), (AgvSpec("A", (0, 0)),), (),
    ...              vehicle=VehicleModel(turn_time=2.0, acceleration=1.0, deceleration=1.0))
    >>> moves = [Move("A", "", (0, 0), (0, 1), 0.0, 2.0), Move("A", "", (0, 1), (1, 1), 2.0, 3.0)]
    >>> for p in vehicle_problems(moves, [], s, 5.0):
    ...     print(p)
    A 0,1->1,1 at 2: heads S, but A faces E and did not turn (no turn_start/turn_end on 0,1)
    A 0,1->1,1 at 2: takes 1 T; the motion model needs 1.5 T (1 m at 1 m/T, into a stop)
    """
    agvs = {a.id: a for a in scenario.agvs}
    own_events: dict[str, list[tuple[int, Event]]] = {a: [] for a in agvs}
    problems: list[str] = []
    for line, e in enumerate(events, start=2):
        if e.agv in agvs and math.isfinite(e.t):
            own_events[e.agv].append((line, e))
        elif not e.agv and e.event in VEHICLE_EVENTS:
            problems.append(f"events.csv:{line}: {e.event} names no AGV")
    model = scenario.vehicle
    used = not model.ideal or scenario.handles
    if not used and not any(e.event in VEHICLE_EVENTS for es in own_events.values() for _, e in es):
        return problems
    own_moves: dict[str, list[Move]] = {a: [] for a in agvs}
    for m in moves:
        if m.agv in agvs and math.isfinite(m.t_depart) and math.isfinite(m.t_arrive):
            own_moves[m.agv].append(m)
    for agv, spec in agvs.items():
        walk = _Walk(scenario, spec.id, tuple(spec.start), spec.speed, spec.start_heading)
        problems.extend(walk.run(own_moves[agv], own_events[agv], end_time))
    return problems


class _Walk:
    """One AGV's stands, moves and events, in order, with its heading."""

    def __init__(
        self, scenario: Scenario, agv: str, start: Cell, speed: float, heading: int
    ) -> None:
        self.scenario = scenario
        self.model = scenario.vehicle
        self.tasks = {t.id: t for t in scenario.tasks}
        self.agv = agv
        self.start = start
        self.speed = speed
        self.heading = heading
        self.problems: list[str] = []

    def run(
        self, moves: Sequence[Move], events: Sequence[tuple[int, Event]], end_time: float
    ) -> list[str]:
        stands = self._stands(moves, events)
        self._mark_stops(stands, moves, end_time)
        service: _Service | None = None
        for k, stand in enumerate(stands):
            service = self._stand(stand, service)
            if k < len(moves):
                self._move(moves[k], stand, stands[k + 1])
        return self.problems

    def _stands(self, moves: Sequence[Move], events: Sequence[tuple[int, Event]]) -> list[_Stand]:
        """The stands between the moves, with the events that happen in each."""
        stands = [_Stand(self.start, 0.0, moves[0].t_depart if moves else math.inf, False)]
        for k, m in enumerate(moves):
            depart = moves[k + 1].t_depart if k + 1 < len(moves) else math.inf
            stands.append(_Stand(m.dst, m.t_arrive, depart))
        arrivals = [m.t_arrive for m in moves]
        for line, e in events:
            k = bisect.bisect_right(arrivals, e.t + EPS)
            stand = stands[k]
            if e.event in VEHICLE_EVENTS and e.t > stand.depart + EPS:
                m = moves[k]
                self.problems.append(
                    f"{_where(line, e)}: while moving {format_cell(m.src)}->{format_cell(m.dst)} "
                    f"({m.t_depart:g} to {m.t_arrive:g}); it must stand still"
                )
                continue
            stand.events.append((line, e))
        return stands

    def _in_flight(self, last: _Stand, end_time: float) -> bool:
        """Whether the AGV, past its last stand's cell at speed, may still have been on its
        next move when the run ended (a move is written on arrival): the run ended
        before the longest move out of that cell, into a stop, could have arrived."""
        if not self.model.accelerating:
            return False
        grid = self.scenario.grid
        longest = max(
            (
                move_time(grid.step_length(last.cell, n), self.speed, self.model, False, True)
                for n in grid.neighbours(last.cell)
                if grid.step_allowed(last.cell, n)
            ),
            default=0.0,
        )
        return end_time < last.arrive + longest + EPS

    def _mark_stops(self, stands: list[_Stand], moves: Sequence[Move], end_time: float) -> None:
        """Which stands are stops (the module docstring's list)."""
        stands[0].stop = True
        for stand in stands:
            lasts = stand.depart < math.inf or not self._in_flight(stand, end_time)
            if stand.depart - stand.arrive > EPS and stand.arrive < end_time - EPS and lasts:
                stand.stop = True
            for line, e in stand.events:
                if e.event in _STOPS:
                    stand.stop = True
                if e.event == "emergency_stop" and stand.emergency is None:
                    stand.emergency = (line, e)
        # A leg ends at the pickup: where the AGV plans the job's next leg there (its
        # ``planned`` event), else the first time it reaches the pickup for the job.  A
        # pass before the leg ends (moving aside on the way) need not stop.
        planned = set()
        for stand in stands:
            for _line, e in stand.events:
                task = self.tasks.get(e.task)
                if (
                    e.event == "planned"
                    and task is not None
                    and task.pickup is not None
                    and stand.cell == tuple(task.pickup)
                    and not e.detail.startswith("reason=pickup")
                ):
                    planned.add(e.task)
                    stand.stop = True
        reached = ""
        for k, m in enumerate(moves):
            task = self.tasks.get(m.task)
            if task is None or task.pickup is None or reached == m.task or m.task in planned:
                continue
            if m.src == tuple(task.pickup):
                reached = m.task
            elif m.dst == tuple(task.pickup):
                reached = m.task
                stands[k + 1].stop = True

    def _stand(self, stand: _Stand, service: _Service | None) -> _Service | None:
        """Check the events of one stand; the job being served after it."""
        open_: tuple[str, int, Event] | None = None  # the action under way
        for line, e in stand.events:
            if e.event == "assigned":
                task = self.tasks.get(e.task)
                service = _Service(task) if task is not None else None
                continue
            if e.event == "completed":
                if open_ is not None:
                    self.problems.append(
                        f"{_where(line, e)}: the job completes while its {open_[0]} "
                        f"(events.csv:{open_[1]}) is under way"
                    )
                if service is not None and service.task.id == e.task:
                    self._completed(line, e, service)
                service = None
                continue
            if e.event not in VEHICLE_EVENTS:
                continue
            where = _where(line, e)
            at = detail_cell(e.fields, "at")
            if at != stand.cell:
                self.problems.append(
                    f"{where}: the trace has {self.agv} on {format_cell(stand.cell)} then"
                )
            if e.event == "emergency_stop":
                self._emergency(where, e, stand)
            elif e.event in OPENS:
                action = OPENS[e.event]
                if open_ is not None:
                    self.problems.append(
                        f"{where}: while its {open_[0]} (events.csv:{open_[1]}) is under way"
                    )
                self._opens(where, e, action, stand, service)
                open_ = (action, line, e)
            else:
                action = CLOSES[e.event]
                if open_ is None or open_[0] != action:
                    self.problems.append(f"{where}: without its {action} start on this stand")
                    continue
                self._closes(where, e, open_[2], service)
                open_ = None
        if open_ is not None and math.isfinite(stand.depart):
            action, line, e = open_
            self.problems.append(
                f"{_where(line, e)}: no {action} end before it leaves at {stand.depart:g}"
            )
        return service

    def _emergency(self, where: str, e: Event, stand: _Stand) -> None:
        if not self.model.accelerating:
            self.problems.append(f"{where}: but the vehicle model has no acceleration")
            return
        if not stand.moved_in:
            self.problems.append(f"{where}: on its start cell, where it has not moved yet")
        elif abs(e.t - stand.arrive) > EPS or (stand.emergency and stand.emergency[1] is not e):
            # The AGV arrives at speed, finds its next cell held and stops at once.
            self.problems.append(
                f"{where}: an emergency stop happens once, on arriving, at {stand.arrive:g}"
            )
        least = self.model.stop_time(self.speed)
        stood = stand.depart - stand.arrive
        if stood < least - 2 * EPS:
            self.problems.append(
                f"{where}: stands {stood:g} T, less than the {least:g} T (v/2b) an "
                "emergency stop takes"
            )

    def _opens(
        self, where: str, e: Event, action: str, stand: _Stand, service: _Service | None
    ) -> None:
        if action == "turn":
            if not self.model.turning:
                self.problems.append(f"{where}: but turning takes no time (vehicle.turn_time 0)")
            start = read_heading(e.fields.get("from"))
            if start != self.heading:
                self.problems.append(
                    f"{where}: turns from {e.fields.get('from')}, but "
                    f"{self.agv} faces {heading_name(self.heading)}"
                )
            return
        stop = _STOP_OF[action]
        if service is None or service.task.id != e.task:
            serving = f"serves {service.task.id}" if service else "serves no job"
            self.problems.append(f"{where}: for job {e.task or 'none'}, but {self.agv} {serving}")
            return
        task = service.task
        cell = getattr(task, stop)
        if cell is None or tuple(cell) != stand.cell:
            place = "has no pickup" if cell is None else f"{stop} is {format_cell(cell)}"
            self.problems.append(f"{where}: job {task.id}'s {place}")
        if self.scenario.handling(task, stop) is None:
            self.problems.append(f"{where}: job {task.id} has no handling time at its {stop}")
            return
        if action == "unload" and "load" not in service.done and self._needs(task, "pickup"):
            self.problems.append(f"{where}: job {task.id} unloads before it was loaded")
        expected = self.scenario.handling_time(task, stop)
        written = _number(e.fields.get("duration"))
        if written is None or abs(written - expected) > EPS:
            self.problems.append(
                f"{where}: duration={e.fields.get('duration')}, but job {task.id}'s "
                f"{stop} handling draws {expected:g} T"
            )

    def _closes(self, where: str, end: Event, start: Event, service: _Service | None) -> None:
        took = end.t - start.t
        if start.event == "turn_start":
            a, b = read_heading(start.fields.get("from")), read_heading(start.fields.get("to"))
            if a is None or b is None:
                self.problems.append(f"{where}: its turn_start names no headings from= to=")
                return
            if read_heading(end.fields.get("heading")) != b:
                self.problems.append(
                    f"{where}: heading={end.fields.get('heading')}, but the turn was to "
                    f"{heading_name(b)}"
                )
            steps = turn_steps(a, b)
            expected = self.model.turn_duration(steps)
            if abs(took - expected) > 2 * EPS:
                self.problems.append(
                    f"{where}: the turn {heading_name(a)}->{heading_name(b)} took {took:g} T, "
                    f"but {steps * 45} degrees take {expected:g} T"
                )
            self.heading = b
            return
        written = _number(start.fields.get("duration"))
        if written is not None and abs(took - written) > 2 * EPS:
            self.problems.append(
                f"{where}: {CLOSES[end.event]} took {took:g} T, but its start says "
                f"duration={start.fields.get('duration')}"
            )
        if service is not None:
            service.done.add(CLOSES[end.event])

    def _needs(self, task: TaskSpec, stop: str) -> bool:
        """Whether ``task`` must be handled at ``stop`` (a positive handling draw there)."""
        if stop == "pickup" and task.pickup is None:
            return False
        return self.scenario.handling_time(task, stop) > 0

    def _completed(self, line: int, e: Event, service: _Service) -> None:
        for action, stop in _STOP_OF.items():
            if self._needs(service.task, stop) and action not in service.done:
                self.problems.append(
                    f"{_where(line, e)}: job {service.task.id} completes without its {action} "
                    f"at the {stop} ({self.scenario.handling_time(service.task, stop):g} T)"
                )

    def _move(self, m: Move, before: _Stand, after: _Stand) -> None:
        """The move ``m`` from the stand ``before`` to the stand ``after``."""
        if m.src != before.cell or m.t_arrive <= m.t_depart:
            return  # a jump or a time reversal, which check_trace reports
        grid = self.scenario.grid
        if not grid.step_allowed(m.src, m.dst):
            return
        heading = heading_of(m.src, m.dst)
        if self.model.turning and heading != self.heading:
            self.problems.append(
                f"{_move_where(m)}: heads {heading_name(heading)}, but {self.agv} faces "
                f"{heading_name(self.heading)} and did not turn (no turn_start/turn_end on "
                f"{format_cell(m.src)})"
            )
        self.heading = heading
        if not self.model.accelerating:
            return  # L / v is check_trace's own rule
        length = grid.step_length(m.src, m.dst)
        took = m.t_arrive - m.t_depart
        if took < length / self.speed * (1 - SPEED_TOLERANCE) - 2 * EPS:
            return  # faster than the speed allows, which check_trace reports
        into = after.stop and after.emergency is None
        least = move_time(length, self.speed, self.model, before.stop, into)
        if took < least * (1 - SPEED_TOLERANCE) - 2 * EPS:
            why = "".join(_reasons(before.stop, into))
            self.problems.append(
                f"{_move_where(m)}: takes {took:g} T; the motion model needs {least:g} T "
                f"({length:g} m at {self.speed:g} m/T{why})"
            )


def _reasons(from_stop: bool, to_stop: bool) -> Iterator[str]:
    if from_stop:
        yield ", from a stop"
    if to_stop:
        yield ", into a stop"
