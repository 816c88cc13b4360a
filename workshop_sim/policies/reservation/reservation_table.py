"""The reservation table: who holds which cell, 2x2 block and capacity zone, over continuous time.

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

A layout's capacity zones (:class:`~workshop_sim.policies.reservation.zones.ZoneMap`)
are booked too: each stay of a schedule inside a zone is a hold of that zone
(:func:`~workshop_sim.policies.reservation.zones.zone_stays`).  Stays of
different owners may overlap, but never more than the zone's capacity at once
(with the same clearance): :meth:`ReservationTable.reserve` refuses a schedule
that would put one AGV too many inside, and an owner's open-ended stays are
lifted and put back with its cell tail.

A schedule can also be taken back: :meth:`ReservationTable.withdraw` removes
exactly the holds :meth:`ReservationTable.reserve` booked and returns them as
a :class:`Booking`, which :meth:`ReservationTable.reinstate` puts back as they
were (the batch planner tries alternatives this way).
"""

from __future__ import annotations

import heapq
import math
from bisect import bisect_left, bisect_right
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import NamedTuple

from workshop_sim.core.grid import Cell, diagonal_block
from workshop_sim.core.trace import agv_holding_intervals
from workshop_sim.policies.reservation.schedule import Schedule
from workshop_sim.policies.reservation.zones import ZoneMap, zone_stays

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
    """The holds of one withdrawn schedule: ``(is_block, key, hold)`` each, and its zone
    stays as ``(zone index, hold)``."""

    owner: str
    holds: tuple[tuple[bool, Cell, Hold], ...]
    zone_holds: tuple[tuple[int, Hold], ...] = ()


class DoubleBookingError(ValueError):
    """A schedule would hold a cell or a block that another owner holds at that time,
    or be inside a zone that is full then."""


def free_from(end: float) -> float:
    """The earliest start of another owner's hold after a hold ending at ``end``."""
    return end + CLEARANCE


def free_until(start: float) -> float:
    """The latest end of another owner's hold before a hold starting at ``start``."""
    return start - CLEARANCE


def free_gaps(
    holds: Sequence[Hold], capacity: int, owner: str, soft: bool = False
) -> list[tuple[float, float]]:
    """The intervals ``(lo, hi)`` in which fewer than ``capacity`` owners other than ``owner``
    are inside a zone whose stays are ``holds``.

    ``owner`` may be inside over ``[s, e)`` iff ``lo <= s`` and ``e <= hi`` for
    one of them: each bound keeps :data:`CLEARANCE` from the stays of the
    others, as for cells.  ``soft`` ignores the other owners' open-ended stays
    (the planner may move those AGVs aside).

    Examples
    --------
    Two stays in a zone of capacity 2 leave room for a third only where they do
    not overlap; of capacity 1, B's zone is free only outside A's stay:

    >>> holds = [Hold(0.0, 4.0, "A"), Hold(2.0, 6.0, "B")]
    >>> [(round(lo, 6), round(hi, 6)) for lo, hi in free_gaps(holds, 2, "C")]
    [(-inf, 2.0), (4.0, inf)]
    >>> holds = [Hold(1.0, 3.0, "A"), Hold(3.0, INF, "A")]
    >>> [(round(lo, 6), round(hi, 6)) for lo, hi in free_gaps(holds, 1, "B")]
    [(-inf, 1.0)]
    >>> [(round(lo, 6), round(hi, 6)) for lo, hi in free_gaps(holds, 1, "B", soft=True)]
    [(-inf, 1.0), (3.0, inf)]
    """
    points = []
    for h in holds:
        if h.owner == owner or (soft and h.end == INF):
            continue
        points.append((free_until(h.start), 1, h.owner))
        if h.end != INF:
            points.append((free_from(h.end), -1, h.owner))
    # Leaving sorts before entering at one instant.  Two pieces of one owner's stay
    # overlap by the clearance, so what is counted is owners inside, not pieces.
    points.sort(key=lambda p: (p[0], p[1]))
    pieces: dict[str, int] = {}
    inside = 0
    lo = -INF
    out: list[tuple[float, float]] = []
    for t, step, who in points:
        n = pieces.get(who, 0)
        pieces[who] = n + step
        if step > 0 and n == 0:
            inside += 1
            if inside == capacity and lo < t:
                out.append((lo, t))
        elif step < 0 and n == 1:
            inside -= 1
            if inside == capacity - 1:
                lo = t
    if inside < capacity:
        out.append((lo, INF))
    return out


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

    def __init__(self, zones: ZoneMap | None = None) -> None:
        #: The capacity zones booked here (none by default).
        self.zones = ZoneMap() if zones is None else zones
        # zone index -> stays sorted by start (they may overlap, up to the capacity).
        self._zone_holds: dict[int, list[Hold]] = {}
        # owner -> its open-ended stays, lifted and put back with its cell tail.
        self._zone_tails: dict[str, list[tuple[int, Hold]]] = {}
        self._zone_expiry: list[tuple[float, int]] = []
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

    def zone_holds(self, zone: int) -> list[Hold]:
        """The stays booked in the capacity zone of index ``zone``, sorted by start."""
        return self._zone_holds.get(zone, [])

    def zone_gaps(self, zone: int, owner: str, soft: bool = False) -> list[tuple[float, float]]:
        """When ``owner`` may be inside zone ``zone``: :func:`free_gaps` of its stays."""
        return free_gaps(self.zone_holds(zone), self.zones.capacity[zone], owner, soft)

    def zone_fits(self, zone: int, owner: str, start: float, end: float) -> bool:
        """Whether ``owner`` may be inside zone ``zone`` over ``[start, end)``."""
        return any(lo <= start and end <= hi for lo, hi in self.zone_gaps(zone, owner))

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
        for zone, stay in self._zone_tails.pop(owner, ()):
            self._zone_holds[zone].remove(stay)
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
        cell_holds, block_holds = schedule_holds(owner, schedule, since)
        stays = self._stays_of(owner, schedule, since)
        for zone, h in stays:
            if not self.zone_fits(zone, owner, h.start, h.end):
                name = self.zones.zones[zone].name
                raise DoubleBookingError(
                    f"{owner}: zone {name} over [{h.start:g}, {h.end:g}) would hold more "
                    f"than {self.zones.capacity[zone]} AGVs"
                )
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
        self._add_stays(owner, stays)

    def _stays_of(self, owner: str, schedule: Schedule, since: float) -> list[tuple[int, Hold]]:
        return [
            (zone, Hold(t0, t1, owner))
            for zone, t0, t1 in zone_stays(owner, schedule, since, self.zones)
        ]

    def _add_stays(self, owner: str, stays: Sequence[tuple[int, Hold]]) -> None:
        for zone, h in stays:
            holds = self._zone_holds.setdefault(zone, [])
            holds.insert(bisect_right(holds, h.start, key=lambda x: x.start), h)
            if h.end == INF:
                self._zone_tails.setdefault(owner, []).append((zone, h))
            else:
                heapq.heappush(self._zone_expiry, (h.end, zone))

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
        cell_holds, block_holds = schedule_holds(owner, schedule, since)
        taken = [(False, k, h) for k, h in cell_holds] + [(True, k, h) for k, h in block_holds]
        for is_block, key, h in taken:
            book = self._blocks if is_block else self._cells
            holds = book[key]
            holds.remove(h)
            if not holds:
                del book[key]
            if h.end == INF:
                del self._tails[owner]
                del self._tail_owners[key]
        stays = self._stays_of(owner, schedule, since)
        for zone, h in stays:
            self._zone_holds[zone].remove(h)
        self._zone_tails.pop(owner, None)
        return Booking(owner, tuple(taken), tuple(stays))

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
                self._tail_owners[key] = booking.owner
        self._add_stays(booking.owner, booking.zone_holds)

    def truncate(self, owner: str, cell: Cell, t: float) -> list[str]:
        """Cut ``owner``'s bookings at ``t``, where it stands on ``cell``: it stays there for ever.

        Its hold of ``cell`` at ``t`` becomes open-ended (its tail) and every
        hold of it that starts at ``t`` or later, cells and blocks, is taken
        back.  Returns the other owners whose holds the new tail overlaps (they
        are booked through ``cell`` later: the caller cuts their bookings too).
        Nothing is checked: the table stays valid only once those are cut.

        Examples
        --------
        >>> from workshop_sim.policies.reservation.schedule import PlannedMove, Schedule
        >>> table = ReservationTable()
        >>> s = Schedule((0, 0), 0.0, (PlannedMove((0, 0), (0, 1), 0.0, 1.0),
        ...                            PlannedMove((0, 1), (0, 2), 3.0, 4.0)))
        >>> table.reserve("A", s, 0.0)
        >>> b = Schedule((1, 1), 0.0, (PlannedMove((1, 1), (0, 1), 5.0, 6.0),))
        >>> table.reserve("B", b, 0.0)
        >>> table.truncate("A", (0, 1), 2.0)
        ['B']
        >>> table.holds((0, 1)), table.holds((0, 2)), table.tail("A")[0]
        ([Hold(start=0.0, end=inf, owner='A'), Hold(start=5.0, end=inf, owner='B')], [], (0, 1))
        """
        old = self._tails.pop(owner, None)
        # Another owner's new tail may have taken the cell over already (it is being cut).
        if old is not None and self._tail_owners.get(old[0]) == owner:
            del self._tail_owners[old[0]]
        for is_block, book in ((False, self._cells), (True, self._blocks)):
            for key in list(book):
                holds = book[key]
                kept = []
                for h in holds:
                    if h.owner != owner:
                        kept.append(h)
                    elif not is_block and key == cell and h.start <= t < h.end:
                        tail = Hold(h.start, INF, owner)
                        kept.append(tail)
                        self._tails[owner] = (key, tail)
                        self._tail_owners[key] = owner
                    elif h.start < t:
                        kept.append(h)
                if kept == holds:
                    continue
                if kept:
                    book[key] = kept
                else:
                    del book[key]
        if owner not in self._tails:
            raise ValueError(f"{owner} does not stand on {cell[0]},{cell[1]} at {t:g}")
        _cell, tail = self._tails[owner]
        clashes = [
            h.owner for h in self.holds(cell) if h.owner != owner and free_from(h.end) > tail.start
        ]
        return list(dict.fromkeys(clashes + self._truncate_stays(owner, cell, t, tail.start)))

    def _truncate_stays(self, owner: str, cell: Cell, t: float, since: float) -> list[str]:
        """:meth:`truncate` for the zone stays: ``owner`` stays inside the zones of ``cell``
        for good (split at ``since``, where its cell tail starts), and its later stays go.

        Returns the other owners booked inside those zones later, when the zone has no
        room for them beside it."""
        self._zone_tails.pop(owner, None)
        clashes: list[str] = []
        mine = self.zones.of.get(cell, ())
        for zone, holds in self._zone_holds.items():
            kept = []
            for h in holds:
                if h.owner != owner:
                    kept.append(h)
                elif zone in mine and h.start <= t < h.end:
                    if h.start < since:
                        kept.append(Hold(h.start, since, owner))
                        heapq.heappush(self._zone_expiry, (since, zone))
                    stay = Hold(max(h.start, since), INF, owner)
                    kept.append(stay)
                    self._zone_tails.setdefault(owner, []).append((zone, stay))
                elif h.start < t:
                    kept.append(h)
            kept.sort(key=lambda h: h.start)
            holds[:] = kept
            if zone in mine and not self.zone_fits(zone, owner, since, INF):
                clashes += [h.owner for h in holds if h.owner != owner and free_from(h.end) > since]
        return clashes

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
        while self._zone_expiry and free_from(self._zone_expiry[0][0]) <= t:
            _end, zone = heapq.heappop(self._zone_expiry)
            holds = self._zone_holds.get(zone, [])
            kept = [h for h in holds if free_from(h.end) > t]
            dropped += len(holds) - len(kept)
            holds[:] = kept
        return dropped


def schedule_holds(
    owner: str, schedule: Schedule, since: float
) -> tuple[list[tuple[Cell, Hold]], list[tuple[Cell, Hold]]]:
    """The cell holds and the block holds of ``schedule``, its start held from ``since``.

    Examples
    --------
    >>> from workshop_sim.policies.reservation.schedule import PlannedMove
    >>> s = Schedule((0, 0), 1.0, (PlannedMove((0, 0), (1, 1), 1.0, 2.5),))
    >>> cells, blocks = schedule_holds("A", s, 0.0)
    >>> cells
    [((0, 0), Hold(start=0.0, end=2.5, owner='A')), ((1, 1), Hold(start=1.0, end=inf, owner='A'))]
    >>> blocks
    [((0, 0), Hold(start=1.0, end=2.5, owner='A'))]
    """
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
