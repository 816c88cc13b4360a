"""What the pictures show, derived from a results folder's trace.

Everything here is plain Python on :mod:`workshop_sim.trace` records, with no
matplotlib, so the rules are easy to test on their own:

* **Holding a cell.** An AGV holds a cell from the moment it starts moving into
  it until it arrives at the next cell (the simulator's and the collision
  check's rule).  Its start cell is held from 0 T, its last cell until the end
  of the trace.
* **Using a segment.** A move from ``a`` to ``b`` uses the undirected segment
  ``a-b`` from departure to arrival, whatever the direction.
* **Waiting.** ``wait_start`` opens a wait of that AGV; the next ``wait_end``,
  ``replanned`` or ``wait_start`` of the same AGV closes it; a wait never
  closed ends at the AGV's next departure, else at the end of the trace.  The
  cell waited for is ``cell=ROW,COL`` in the event's detail (or a bare
  ``ROW,COL``); for a wait for a 2x2 block (``block=...``) or without a cell it
  is the destination of the AGV's next move.
* **Busy and idle.** An AGV is busy from ``assigned`` to ``completed`` of a
  task (to the end of the trace if never completed) and idle otherwise.
* **Loaded.** A task is loaded from the moment its AGV plans the leg to the
  dropoff (the ``planned`` event with ``reason=dropoff``, logged on arrival at
  the pickup, or at assignment when there is no pickup) to completion.  When
  the events carry no legs, the pickup cells of the resolved scenario in
  ``metrics.json`` give it: the first arrival at the pickup (or the
  assignment, if the AGV is already there, or there is no pickup).  With
  neither, the loaded state is unknown and not drawn.
"""

from __future__ import annotations

import bisect
import json
import re
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from workshop_sim.errors import UserError
from workshop_sim.grid import Cell
from workshop_sim.plots.style import natural_key
from workshop_sim.plots.time_windows import TimeWindow
from workshop_sim.trace import Event, Move, read_events, read_moves

_CELL_RE = re.compile(r"(-?\d+)\s*,\s*(-?\d+)")
_KEYED_CELL_RE = re.compile(r"(?:^|\s)cell=(-?\d+),(-?\d+)")
_EPS = 1e-9


@dataclass(frozen=True)
class Results:
    """A results folder in memory: the trace and, when present, ``metrics.json``."""

    path: Path
    moves: list[Move]
    events: list[Event]
    metrics: dict[str, Any] | None = None

    @property
    def scenario(self) -> dict[str, Any]:
        """The resolved scenario saved with the run, or ``{}``."""
        return (self.metrics or {}).get("scenario") or {}

    @property
    def agvs(self) -> list[str]:
        """Every AGV id in the scenario or the trace, naturally sorted."""
        ids = {a["id"] for a in self.scenario.get("agvs", []) if "id" in a}
        ids.update(m.agv for m in self.moves)
        ids.update(e.agv for e in self.events if e.agv)
        return sorted(ids, key=natural_key)

    @property
    def end(self) -> float:
        """End of the trace in T: the last arrival or event (or the makespan, if later)."""
        return trace_end(self.moves, self.events, (self.metrics or {}).get("makespan"))

    @property
    def pickups(self) -> dict[str, Cell | None] | None:
        """Task id -> pickup cell (``None`` if none) from the scenario, or ``None`` if unknown."""
        tasks = self.scenario.get("tasks")
        if tasks is None:
            return None
        return {t["id"]: (tuple(t["pickup"]) if t.get("pickup") else None) for t in tasks}


def load_results(results_dir: str | Path) -> Results:
    """Read ``moves.csv``, ``events.csv`` and (optionally) ``metrics.json`` from a folder.

    Raises
    ------
    UserError
        The folder or one of the two CSV files is missing or malformed.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> load_results(pathlib.Path(tempfile.mkdtemp()) / "nothing")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    workshop_sim.errors.UserError: ...nothing: not a results folder (no such directory)
    """
    root = Path(results_dir)
    if not root.is_dir():
        raise UserError(f"{root}: not a results folder (no such directory)")
    missing = [n for n in ("moves.csv", "events.csv") if not (root / n).is_file()]
    if missing:
        raise UserError(f"{root}: not a results folder (missing {', '.join(missing)})")
    try:
        moves = read_moves(root / "moves.csv")
        events = read_events(root / "events.csv")
    except ValueError as exc:
        raise UserError(str(exc)) from None
    metrics = None
    if (root / "metrics.json").is_file():
        try:
            metrics = json.loads((root / "metrics.json").read_text())
        except json.JSONDecodeError as exc:
            where = f"{root / 'metrics.json'}:{exc.lineno}:{exc.colno}"
            raise UserError(f"{where}: {exc.msg}") from None
        if not isinstance(metrics, dict):
            raise UserError(f"{root / 'metrics.json'}: expected a JSON object")
    return Results(root, moves, events, metrics)


def cell_label(cell: Sequence[int]) -> str:
    """Row label of a cell.

    Examples
    --------
    >>> cell_label((3, 4))
    '3,4'
    """
    return f"{cell[0]},{cell[1]}"


def segment_label(a: Sequence[int], b: Sequence[int]) -> str:
    """Row label of the undirected segment between two cells, smaller cell first.

    Examples
    --------
    >>> segment_label((2, 3), (1, 3)) == segment_label((1, 3), (2, 3)) == "1,3-2,3"
    True
    """
    lo, hi = sorted((tuple(a), tuple(b)))
    return f"{cell_label(lo)}-{cell_label(hi)}"


def trace_end(
    moves: Iterable[Move], events: Iterable[Event] = (), makespan: float | None = None
) -> float:
    """Last arrival or event time, or ``makespan`` if later; 0 for an empty trace.

    Examples
    --------
    >>> trace_end([Move("AGV1", "J1", (0, 0), (0, 1), 0.0, 1.0)], [], makespan=0.5)
    1.0
    """
    times = [m.t_arrive for m in moves] + [e.t for e in events]
    if makespan is not None:
        times.append(float(makespan))
    return max(times, default=0.0)


def moves_by_agv(moves: Iterable[Move]) -> dict[str, list[Move]]:
    """Each AGV's moves in time order (the trace is ordered by time, not by AGV)."""
    out: dict[str, list[Move]] = defaultdict(list)
    for m in moves:
        out[m.agv].append(m)
    return {a: sorted(ms, key=lambda m: (m.t_depart, m.t_arrive)) for a, ms in out.items()}


def cell_windows(moves: Iterable[Move], end: float | None = None) -> list[TimeWindow]:
    """Holding intervals ``(cell_label, agv, t_from, t_to)`` of every cell an AGV occupied.

    Examples
    --------
    One AGV moving (0,0) -> (0,1) -> (0,2) in 2 T, trace ending at 5 T:

    >>> cell_windows([Move("A", "J", (0, 0), (0, 1), 0.0, 1.0),
    ...               Move("A", "J", (0, 1), (0, 2), 1.0, 2.0)], end=5.0)
    [('0,0', 'A', 0.0, 1.0), ('0,1', 'A', 0.0, 2.0), ('0,2', 'A', 1.0, 5.0)]
    """
    per_agv = moves_by_agv(moves)
    if end is None:
        end = trace_end(m for ms in per_agv.values() for m in ms)
    out: list[TimeWindow] = []
    for agv, ms in per_agv.items():
        held_since = 0.0
        held = ms[0].src
        for m in ms:
            if m.src != held:
                # A gap in the trace (it should not happen): close the old hold there.
                out.append((cell_label(held), agv, held_since, m.t_depart))
                held_since = m.t_depart
            out.append((cell_label(m.src), agv, held_since, m.t_arrive))
            held, held_since = m.dst, m.t_depart
        out.append((cell_label(held), agv, held_since, max(end, held_since)))
    return out


def segment_windows(moves: Iterable[Move]) -> list[TimeWindow]:
    """``(segment_label, agv, t_depart, t_arrive)`` for every move.

    Examples
    --------
    >>> segment_windows([Move("A", "J", (0, 1), (0, 0), 0.0, 1.0)])
    [('0,0-0,1', 'A', 0.0, 1.0)]
    """
    return [(segment_label(m.src, m.dst), m.agv, m.t_depart, m.t_arrive) for m in moves]


def used_by_several(windows: Iterable[TimeWindow]) -> set[str]:
    """Row labels that more than one AGV has a window on.

    Examples
    --------
    >>> sorted(used_by_several([("a", "X", 0, 1), ("a", "Y", 2, 3), ("b", "X", 0, 1)]))
    ['a']
    """
    agvs: dict[str, set[str]] = defaultdict(set)
    for row, agv, _t0, _t1 in windows:
        agvs[row].add(agv)
    return {row for row, who in agvs.items() if len(who) > 1}


@dataclass(frozen=True)
class Wait:
    """An AGV standing still, blocked, from ``t_start`` to ``t_end``; ``cell`` is what it wanted."""

    agv: str
    task: str
    t_start: float
    t_end: float
    cell: Cell | None = None


def _parse_cell(text: str) -> Cell | None:
    text = text or ""
    match = _KEYED_CELL_RE.search(text)
    if match is None and "=" not in text:
        match = _CELL_RE.search(text)
    return (int(match.group(1)), int(match.group(2))) if match else None


def waits(events: Iterable[Event], moves: Iterable[Move], end: float | None = None) -> list[Wait]:
    """The waits of every AGV, paired from ``wait_start`` with the rule of the module docstring.

    Examples
    --------
    >>> ev = [Event(1.0, "A", "J", "wait_start", "0,2"), Event(3.0, "A", "J", "wait_end", "")]
    >>> waits(ev, [])
    [Wait(agv='A', task='J', t_start=1.0, t_end=3.0, cell=(0, 2))]
    """
    moves = list(moves)
    per_agv = moves_by_agv(moves)
    if end is None:
        end = trace_end(moves, [])
    out: list[Wait] = []
    open_: dict[str, Event] = {}

    departs = {a: [m.t_depart for m in ms] for a, ms in per_agv.items()}

    def next_move(agv: str, t: float) -> Move | None:
        i = bisect.bisect_left(departs.get(agv, []), t - _EPS)
        return per_agv[agv][i] if i < len(departs.get(agv, [])) else None

    def close(start: Event, t_end: float) -> None:
        cell = _parse_cell(start.detail)
        if cell is None:
            nxt = next_move(start.agv, start.t)
            cell = nxt.dst if nxt is not None else None
        out.append(Wait(start.agv, start.task, start.t, max(t_end, start.t), cell))

    for e in sorted(events, key=lambda e: e.t):
        if e.event in ("wait_end", "replanned", "wait_start") and e.agv in open_:
            close(open_.pop(e.agv), e.t)
        if e.event == "wait_start":
            open_[e.agv] = e
    for agv, start in open_.items():
        nxt = next_move(agv, start.t)
        close(start, nxt.t_depart if nxt is not None else max(end, start.t))
    return sorted(out, key=lambda w: (w.t_start, natural_key(w.agv)))


def wait_windows(wait_list: Iterable[Wait]) -> list[TimeWindow]:
    """Waits as windows on the row of the cell waited for; waits with no known cell are left out."""
    return [(cell_label(w.cell), w.agv, w.t_start, w.t_end) for w in wait_list if w.cell]


@dataclass(frozen=True)
class TaskSpan:
    """One task served by one AGV: assigned, loaded (or ``None`` if unknown) and completed times."""

    agv: str
    task: str
    t_assigned: float
    t_completed: float
    t_loaded: float | None = None
    completed: bool = True


def task_spans(
    events: Iterable[Event],
    moves: Iterable[Move],
    pickups: Mapping[str, Cell | None] | None = None,
    end: float | None = None,
) -> list[TaskSpan]:
    """Busy spans of every AGV, with the loading time when the legs or pickups are known.

    Examples
    --------
    >>> ev = [Event(0.0, "A", "J", "assigned"), Event(2.0, "A", "J", "completed")]
    >>> mv = [Move("A", "J", (0, 0), (0, 1), 0.0, 1.0), Move("A", "J", (0, 1), (0, 2), 1.0, 2.0)]
    >>> task_spans(ev, mv, {"J": (0, 1)})
    [TaskSpan(agv='A', task='J', t_assigned=0.0, t_completed=2.0, t_loaded=1.0, completed=True)]
    >>> task_spans(ev, mv)[0].t_loaded is None
    True
    >>> leg = Event(1.0, "A", "J", "planned", "reason=dropoff to=0,2")
    >>> task_spans([ev[0], leg, ev[1]], mv)[0].t_loaded
    1.0
    """
    moves = list(moves)
    if end is None:
        end = trace_end(moves, events)
    per_agv = moves_by_agv(moves)
    assigned: dict[tuple[str, str], float] = {}
    to_dropoff: dict[tuple[str, str], float] = {}
    legs: dict[tuple[str, str, float], float | None] = {}
    spans: list[tuple[str, str, float, float, bool]] = []
    for e in sorted(events, key=lambda e: e.t):
        if e.event == "assigned" and e.agv:
            assigned[(e.agv, e.task)] = e.t
            to_dropoff.pop((e.agv, e.task), None)
        elif e.event == "planned" and "reason=dropoff" in e.detail:
            to_dropoff.setdefault((e.agv, e.task), e.t)
        elif e.event == "completed" and (e.agv, e.task) in assigned:
            spans.append((e.agv, e.task, assigned.pop((e.agv, e.task)), e.t, True))
            legs[(e.agv, e.task, e.t)] = to_dropoff.pop((e.agv, e.task), None)
    for (a, t), t0 in assigned.items():
        spans.append((a, t, t0, max(end, t0), False))
        legs[(a, t, max(end, t0))] = to_dropoff.get((a, t))

    def position_at(agv: str, t: float) -> Cell | None:
        ms = per_agv.get(agv, [])
        before = [m for m in ms if m.t_arrive <= t + _EPS]
        if before:
            return before[-1].dst
        return ms[0].src if ms else None

    out = []
    for agv, task, t0, t1, done in spans:
        loaded = legs.get((agv, task, t1))
        if loaded is None and pickups is not None and task in pickups:
            pickup = pickups[task]
            if pickup is None or position_at(agv, t0) == pickup:
                loaded = t0
            else:
                arrivals = [
                    m.t_arrive
                    for m in per_agv.get(agv, [])
                    if m.dst == pickup and t0 - _EPS <= m.t_arrive <= t1 + _EPS
                ]
                loaded = min(arrivals) if arrivals else None
        out.append(TaskSpan(agv, task, t0, t1, loaded, done))
    return sorted(out, key=lambda s: (s.t_assigned, natural_key(s.agv), s.task))


def routes(moves: Iterable[Move]) -> dict[str, list[Cell]]:
    """AGV id -> the sequence of cells it visited (start cell first).

    Examples
    --------
    >>> routes([Move("A", "J", (0, 0), (0, 1), 0.0, 1.0), Move("A", "J", (0, 1), (1, 1), 1.0, 2.0)])
    {'A': [(0, 0), (0, 1), (1, 1)]}
    """
    out = {}
    for agv, ms in moves_by_agv(moves).items():
        cells = [ms[0].src]
        for m in ms:
            if m.src != cells[-1]:
                cells.append(m.src)
            cells.append(m.dst)
        out[agv] = cells
    return dict(sorted(out.items(), key=lambda kv: natural_key(kv[0])))


def positions_at(moves: Iterable[Move], agvs: Sequence[str], times: Sequence[float]):
    """Where each AGV is at each time, as an array of shape ``(len(agvs), len(times), 2)``.

    Coordinates are ``(row, col)`` floats, interpolated linearly along the move
    under way; before its first move an AGV stands on that move's start cell,
    after its last one on the last cell.  AGVs that never move are ``nan``.

    Examples
    --------
    >>> pos = positions_at([Move("A", "J", (0, 0), (0, 2), 1.0, 3.0)], ["A"], [0.0, 2.0, 9.0])
    >>> pos[0].tolist()
    [[0.0, 0.0], [0.0, 1.0], [0.0, 2.0]]
    """
    import numpy as np

    times = np.asarray(times, dtype=float)
    out = np.full((len(agvs), len(times), 2), np.nan)
    per_agv = moves_by_agv(moves)
    for i, agv in enumerate(agvs):
        ms = per_agv.get(agv)
        if not ms:
            continue
        t0 = np.array([m.t_depart for m in ms])
        t1 = np.array([m.t_arrive for m in ms])
        src = np.array([m.src for m in ms], dtype=float)
        dst = np.array([m.dst for m in ms], dtype=float)
        # The last move that has started by each time; -1 means none yet.
        k = np.searchsorted(t0, times, side="right") - 1
        before = k < 0
        k = np.clip(k, 0, len(ms) - 1)
        span = np.maximum(t1[k] - t0[k], _EPS)
        frac = np.clip((times - t0[k]) / span, 0.0, 1.0)
        frac[before] = 0.0
        out[i] = src[k] + frac[:, None] * (dst[k] - src[k])
    return out
