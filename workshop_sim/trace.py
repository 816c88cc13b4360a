"""The simulation trace: one row per segment traversed and one per event.

``moves.csv`` and ``events.csv`` are the only outputs that plots, the collision
check and metrics are derived from, so their format is fixed here once.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from workshop_sim.grid import Cell

T = TypeVar("T")

MOVE_COLUMNS = ("agv", "task", "from_row", "from_col", "to_row", "to_col", "t_depart", "t_arrive")
EVENT_COLUMNS = ("t", "agv", "task", "event", "detail")
EVENT_KINDS = frozenset(
    {
        "released",
        "assigned",
        "planned",
        "wait_start",
        "wait_end",
        "replanned",
        "deadlock",
        "yielded",
        "completed",
    }
)


def _fmt(t: float) -> str:
    # Fixed precision so that the same run gives byte-identical files.
    return f"{t:.6f}"


@dataclass(frozen=True)
class Move:
    """One segment: ``agv`` leaves ``src`` at ``t_depart`` and reaches ``dst`` at ``t_arrive``.

    ``task`` is the task id being served, or ``""`` for a move made while idle
    (e.g. yielding a parking cell).
    """

    agv: str
    task: str
    src: Cell
    dst: Cell
    t_depart: float
    t_arrive: float

    def row(self) -> list[str]:
        return [
            self.agv,
            self.task,
            *map(str, self.src),
            *map(str, self.dst),
            _fmt(self.t_depart),
            _fmt(self.t_arrive),
        ]


@dataclass(frozen=True)
class Event:
    """One simulation event; ``event`` is one of :data:`EVENT_KINDS`."""

    t: float
    agv: str
    task: str
    event: str
    detail: str = ""

    def row(self) -> list[str]:
        return [_fmt(self.t), self.agv, self.task, self.event, self.detail]


def _write(path: str | Path, columns: tuple[str, ...], records: Iterable[Move | Event]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        w.writerows(rec.row() for rec in records)


def write_moves(path: str | Path, moves: Iterable[Move]) -> None:
    """Write ``moves.csv`` with the columns :data:`MOVE_COLUMNS`."""
    _write(path, MOVE_COLUMNS, moves)


def write_events(path: str | Path, events: Iterable[Event]) -> None:
    """Write ``events.csv`` with the columns :data:`EVENT_COLUMNS`."""
    _write(path, EVENT_COLUMNS, events)


def _read(path: str | Path, columns: tuple[str, ...], parse: Callable[[dict], T]) -> list[T]:
    out = []
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) != columns:
            raise ValueError(f"{path}:1: expected columns {','.join(columns)}")
        for n, r in enumerate(reader, start=2):
            try:
                out.append(parse(r))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{path}:{n}: bad row: {exc}") from None
    return out


def _parse_move(r: dict) -> Move:
    return Move(
        r["agv"],
        r["task"],
        (int(r["from_row"]), int(r["from_col"])),
        (int(r["to_row"]), int(r["to_col"])),
        float(r["t_depart"]),
        float(r["t_arrive"]),
    )


def _parse_event(r: dict) -> Event:
    return Event(float(r["t"]), r["agv"], r["task"], r["event"], r["detail"])


def read_moves(path: str | Path) -> list[Move]:
    """Read ``moves.csv``; raises ``ValueError`` naming the file and line on bad rows."""
    return _read(path, MOVE_COLUMNS, _parse_move)


def read_events(path: str | Path) -> list[Event]:
    """Read ``events.csv``; raises ``ValueError`` naming the file and line on bad rows."""
    return _read(path, EVENT_COLUMNS, _parse_event)
