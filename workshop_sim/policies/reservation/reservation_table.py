"""The reservation table: who holds which cell and which 2x2 block, over continuous time.

Holding follows the collision check's rule exactly (one home:
:func:`workshop_sim.core.trace.holding_intervals`): an AGV holds a cell from the
moment it departs towards it until it arrives in the cell after it, and holds
its last cell for ever (an open-ended *tail*: a parked AGV keeps its cell).
A diagonal move also holds its 2x2 block (:func:`workshop_sim.core.grid.diagonal_block`)
while it lasts; the simulator gives each block one resource, so any two
diagonal moves through one block are kept apart, not only crossing ones.

Two holds of one cell or one block by different owners must be at least
:data:`CLEARANCE` apart.  The gap is far below the 6 decimals of a trace but far
above floating-point rounding, so that an AGV that departs at its planned
instant never finds the cell still held by one whose arrival, computed by
SimPy as ``now + delay``, is an ulp late.

Every owner has exactly one tail once it is known to the table.  A new
schedule continues from the tail: :meth:`ReservationTable.lift_tail` takes it
away for planning and :meth:`ReservationTable.reserve` books the schedule,
holding its start cell from the tail's start.  :meth:`ReservationTable.reserve`
refuses (:class:`DoubleBookingError`, nothing changed) any schedule that overlaps
another owner's hold, so the table cannot double-book.

A schedule can also be taken back: :meth:`ReservationTable.withdraw` removes
exactly the holds :meth:`ReservationTable.reserve` booked and returns them as
a :class:`Booking`, which :meth:`ReservationTable.reinstate` puts back as they
were (the batch planner tries alternatives this way).
"""

from __future__ import annotations

import heapq
import math
from bisect import bisect_left, bisect_right
from collections.abc import Iterator
from dataclasses import dataclass
from typing import NamedTuple

from workshop_sim.core.grid import Cell, diagonal_block
from workshop_sim.core.trace import agv_holding_intervals
from workshop_sim.policies.reservation.schedule import Schedule

#: Minimum gap (T) between two owners' holds of the same cell or block.
CLEARANCE = 1e-9

INF = math.inf


class Hold(NamedTuple):
    """``owner`` holds a cell or a block over ``[start, end)``; ``end`` is inf for a tail."""

    start: float
    end: float
    owner: str


@dataclass(frozen=True)
class Booking:
    """The holds of one withdrawn schedule: ``(is_block, key, hold)`` each."""

    owner: str
    holds: tuple[tuple[bool, Cell, Hold], ...]


class DoubleBookingError(ValueError):
    """A schedule would hold a cell or a block that another owner holds at that time."""


def free_from(end: float) -> float:
    """The earliest start of another owner's hold after a hold ending at ``end``."""
    return end + CLEARANCE


def free_until(start: float) -> float:
    """The latest end of another owner's hold before a hold starting at ``start``."""
    return start - CLEARANCE


def _clashes(holds: list[Hold], start: float, end: float, owner: str) -> Hold | None:
    """The first hold of another owner in ``holds`` that ``[start, end)`` comes too close to.

    Holds of one cell never overlap, so sorted by start they are sorted by end too.
    """
    k = bisect_left(holds, end, key=lambda h: free_until(h.start))
    # Walk back by index: a cell on a busy aisle has many future holds, and
    # copying them for every check would make booking grow with traffic.
    for i in range(k - 1, -1, -1):
        h = holds[i]
        if free_from(h.end) <= start:
            break
        if h.owner != owner:
            return h
    return None


class ReservationTable:
    """Cells and 2x2 blocks booked over continuous time.

    Examples
    --------
    >>> from workshop_sim.policies.reservation.schedule import PlannedMove, Schedule
    >>> table = ReservationTable()
    >>> table.park("A", (0, 0), 0.0)
    >>> table.park("B", (0, 2), 0.0)
    >>> since = table.lift_tail("A").start
    >>> s = Schedule((0, 0), 0.0, (PlannedMove((0, 0), (0, 1), 0.0, 1.0),))
    >>> table.reserve("A", s, since)
    >>> table.holds((0, 0)), table.holds((0, 1))
    ([Hold(start=0.0, end=1.0, owner='A')], [Hold(start=0.0, end=inf, owner='A')])
    >>> table.lift_tail("B").start
    0.0
    >>> bad = Schedule((0, 2), 0.0, (PlannedMove((0, 2), (0, 1), 0.5, 1.5),))
    >>> table.reserve("B", bad, 0.0)
    Traceback (most recent call last):
    ...
    workshop_sim.policies.reservation.reservation_table.DoubleBookingError: B: cell 0,1 ...
    """

    def __init__(self) -> None:
        self._cells: dict[Cell, list[Hold]] = {}
        self._blocks: dict[Cell, list[Hold]] = {}
        self._tails: dict[str, tuple[Cell, Hold]] = {}
        # cell -> owner of the open-ended hold there, kept with _tails (the planner
        # asks on every search whom a route runs into).
        self._tail_owners: dict[Cell, str] = {}
        # (end, is_block, key) of every finite hold, for releasing past ones.
        self._expiry: list[tuple[float, bool, Cell]] = []

    # -- reading ------------------------------------------------------------------
    @property
    def cell_book(self) -> dict[Cell, list[Hold]]:
        """``cell -> holds`` sorted by start, cells without holds left out (read only)."""
        return self._cells

    @property
    def block_book(self) -> dict[Cell, list[Hold]]:
        """``block -> holds`` like :attr:`cell_book`, for 2x2 blocks (read only)."""
        return self._blocks

    def holds(self, cell: Cell) -> list[Hold]:
        """The holds of ``cell``, sorted by start (do not modify)."""
        return self._cells.get(cell, [])

    def block_holds(self, block: Cell) -> list[Hold]:
        """The holds of the 2x2 block whose upper-left cell is ``block``, sorted by start."""
        return self._blocks.get(block, [])

    def tail(self, owner: str) -> tuple[Cell, Hold] | None:
        """``(cell, hold)`` of ``owner``'s open-ended hold, or None."""
        return self._tails.get(owner)

    def tails(self) -> dict[Cell, str]:
        """``cell -> owner`` of every open-ended hold (read only)."""
        return self._tail_owners

    def holder(self, cell: Cell, t: float) -> str | None:
        """Who holds ``cell`` at time ``t``, if anyone."""
        holds = self.holds(cell)
        k = bisect_right(holds, t, key=lambda h: h.start)
        if k and holds[k - 1].end > t:
            return holds[k - 1].owner
        return None

    def __iter__(self) -> Iterator[tuple[str, Cell, Hold]]:
        """Every hold as ``("cell" or "block", key, hold)``."""
        for kind, book in (("cell", self._cells), ("block", self._blocks)):
            for key, holds in book.items():
                for h in holds:
                    yield kind, key, h

    # -- booking ----------------------------------------------------------------------
    def park(self, owner: str, cell: Cell, since: float) -> None:
        """Book ``cell`` for ``owner`` from ``since`` for ever (a new owner, or a tail put back)."""
        if owner in self._tails:
            raise ValueError(f"{owner} already has an open-ended hold")
        self.reserve(owner, Schedule(cell, since), since)

    def lift_tail(self, owner: str) -> Hold:
        """Take away ``owner``'s open-ended hold (to plan its next schedule) and return it."""
        cell, hold = self._tails.pop(owner)
        del self._tail_owners[cell]
        # Nothing can be booked after an open-ended hold: it is the cell's last.
        holds = self._cells[cell]
        if holds[-1] is hold:
            holds.pop()
        else:
            holds.remove(hold)
        return hold

    def reserve(self, owner: str, schedule: Schedule, since: float) -> None:
        """Book every hold of ``schedule`` for ``owner``, holding its start from ``since``.

        ``owner`` must have no tail (see :meth:`lift_tail`).  Raises
        :class:`DoubleBookingError`, and books nothing, when a hold comes closer than
        :data:`CLEARANCE` to another owner's.
        """
        if owner in self._tails:
            raise ValueError(f"{owner}: lift its open-ended hold before reserving")
        cell_holds, block_holds = _holds_of(owner, schedule, since)
        for what, book, new in (
            ("cell", self._cells, cell_holds),
            ("block", self._blocks, block_holds),
        ):
            for key, h in new:
                other = _clashes(book.get(key, []), h.start, h.end, owner)
                if other is not None:
                    raise DoubleBookingError(
                        f"{owner}: {what} {key[0]},{key[1]} over [{h.start:g}, {h.end:g}) "
                        f"overlaps {other.owner}'s hold over [{other.start:g}, {other.end:g})"
                    )
        for is_block, book, new in (
            (False, self._cells, cell_holds),
            (True, self._blocks, block_holds),
        ):
            for key, h in new:
                holds = book.setdefault(key, [])
                holds.insert(bisect_right(holds, h.start, key=lambda x: x.start), h)
                if h.end == INF:
                    self._tails[owner] = (key, h)
                    self._tail_owners[key] = owner
                else:
                    heapq.heappush(self._expiry, (h.end, is_block, key))

    def withdraw(self, owner: str, schedule: Schedule, since: float) -> Booking:
        """Take back the holds that ``reserve(owner, schedule, since)`` booked.

        The owner is left with no hold of that schedule (nor a tail); the
        returned :class:`Booking` puts them back with :meth:`reinstate`.

        Examples
        --------
        >>> from workshop_sim.policies.reservation.schedule import PlannedMove, Schedule
        >>> table = ReservationTable()
        >>> s = Schedule((0, 0), 0.0, (PlannedMove((0, 0), (0, 1), 0.0, 1.0),))
        >>> table.reserve("A", s, 0.0)
        >>> booking = table.withdraw("A", s, 0.0)
        >>> table.holds((0, 0)), table.holds((0, 1)), table.tail("A")
        ([], [], None)
        >>> table.reinstate(booking)
        >>> table.holds((0, 1)), table.tail("A")
        ([Hold(start=0.0, end=inf, owner='A')], ((0, 1), Hold(start=0.0, end=inf, owner='A')))
        """
        cell_holds, block_holds = _holds_of(owner, schedule, since)
        taken = [(False, k, h) for k, h in cell_holds] + [(True, k, h) for k, h in block_holds]
        for is_block, key, h in taken:
            book = self._blocks if is_block else self._cells
            holds = book[key]
            holds.remove(h)
            if not holds:
                del book[key]
            if h.end == INF:
                del self._tails[owner]
        return Booking(owner, tuple(taken))

    def reinstate(self, booking: Booking) -> None:
        """Put back the holds of a withdrawn schedule.

        No clash check: they were valid when booked, and the caller must have
        withdrawn everything booked since (re-checking them in another order
        could disagree by a rounding error of the clearance test).
        """
        for is_block, key, h in booking.holds:
            book = self._blocks if is_block else self._cells
            holds = book.setdefault(key, [])
            holds.insert(bisect_right(holds, h.start, key=lambda x: x.start), h)
            if h.end == INF:
                self._tails[booking.owner] = (key, h)

    def release_before(self, t: float) -> int:
        """Forget every hold that ended more than :data:`CLEARANCE` before ``t``; returns how many.

        Such holds can no longer constrain a schedule that starts at ``t`` or later.
        """
        dropped = 0
        while self._expiry and free_from(self._expiry[0][0]) <= t:
            _end, is_block, key = heapq.heappop(self._expiry)
            book = self._blocks if is_block else self._cells
            holds = book.get(key)
            if holds is None:
                continue
            gone = 0
            while gone < len(holds) and free_from(holds[gone].end) <= t:
                gone += 1
            if gone == len(holds):
                del book[key]
            elif gone:
                del holds[:gone]
            dropped += gone
        return dropped


def _holds_of(
    owner: str, schedule: Schedule, since: float
) -> tuple[list[tuple[Cell, Hold]], list[tuple[Cell, Hold]]]:
    """The cell holds and the block holds of ``schedule``, its start held from ``since``."""
    cell_holds = [
        (h.cell, Hold(h.t_from, h.t_to, owner))
        for h in agv_holding_intervals(owner, schedule.start, schedule.moves, since=since)
    ]
    block_holds = [
        (diagonal_block(m.src, m.dst), Hold(m.t_depart, m.t_arrive, owner))
        for m in schedule.moves
        if m.diagonal
    ]
    return cell_holds, block_holds
