"""A schedule: the timed moves one AGV has committed to, waits included.

A schedule starts with the AGV standing on ``start`` at ``t_start`` and lists
its moves in order.  The time between arriving in a cell and departing from it
is a planned wait.  After its last move the AGV stays where it is.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from workshop_sim.core.grid import Cell
from workshop_sim.core.trace import Move


@dataclass(frozen=True)
class PlannedMove:
    """Leave ``src`` at ``t_depart`` and reach the neighbouring ``dst`` at ``t_arrive``."""

    src: Cell
    dst: Cell
    t_depart: float
    t_arrive: float

    @property
    def diagonal(self) -> bool:
        return self.src[0] != self.dst[0] and self.src[1] != self.dst[1]


@dataclass(frozen=True)
class Schedule:
    """Timed moves from ``start`` (standing there from ``t_start``).

    ``reached`` gives, for each waypoint the schedule was planned through,
    how many moves are done when the AGV first stands on it.

    Examples
    --------
    >>> s = Schedule((0, 0), 0.0, (PlannedMove((0, 0), (0, 1), 2.0, 3.0),), (1,))
    >>> s.end, s.t_end, s.planned_wait
    ((0, 1), 3.0, 2.0)
    >>> list(s.waits())
    [((0, 0), 0.0, 2.0)]
    """

    start: Cell
    t_start: float
    moves: tuple[PlannedMove, ...] = ()
    reached: tuple[int, ...] = ()

    @property
    def end(self) -> Cell:
        """Where the AGV stands after the last move."""
        return self.moves[-1].dst if self.moves else self.start

    @property
    def t_end(self) -> float:
        """When the last move arrives (``t_start`` without moves)."""
        return self.moves[-1].t_arrive if self.moves else self.t_start

    @property
    def cells(self) -> list[Cell]:
        """The cells visited in order, starting with ``start``."""
        return [self.start, *(m.dst for m in self.moves)]

    def waits(self) -> Iterator[tuple[Cell, float, float]]:
        """Every planned wait as ``(cell, from, until)``, in order."""
        cell, t = self.start, self.t_start
        for m in self.moves:
            if m.t_depart > t:
                yield cell, t, m.t_depart
            cell, t = m.dst, m.t_arrive

    @property
    def planned_wait(self) -> float:
        """Total planned waiting time in T."""
        return sum(t1 - t0 for _c, t0, t1 in self.waits())

    def as_trace(self, agv: str, task: str = "") -> list[Move]:
        """The moves as trace records, as the simulator would write them."""
        return [Move(agv, task, m.src, m.dst, m.t_depart, m.t_arrive) for m in self.moves]
