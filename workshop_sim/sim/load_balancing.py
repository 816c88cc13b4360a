"""The coordination policy ``load-balancing``: plan on segment lengths rewritten by eqs. 7–9.

Right before an AGV plans, :class:`LoadBalancingPolicy` gathers what the
other AGVs are doing around now and hands it to
:func:`workshop_sim.balancing.balanced_lengths`:

* the **actual passages** entered within ``[now - W, now)`` (the trace, and the
  record point of a segment an AGV is driving along right now);
* the **planned schedules** of the AGVs already dispatched, from where each
  AGV is now to the end of its route.  A delayed AGV is later than its plan
  says, so its remaining times are shifted by the delay, and never start
  before ``now``;
* the **cells held** by other AGVs right now (parked ones included), which make
  the segments touching them impassable (``m`` in eq. 7).

The planning AGV's own passages are left out: the weights describe the traffic
it has to plan around.  The result is written to the edge attribute
``balanced_length`` (every other edge gets its ``length`` back) and the planner
plans on it.  AGVs plan in priority order because the dispatcher wakes them in
that order; conflicts that remain are resolved by the simulation core as
usual: the urgent AGV first, the other waits or re-plans.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from workshop_sim.balancing import BALANCED_ATTR, BalancedSegment, BalancedWeights, SegmentIndex
from workshop_sim.grid import Cell
from workshop_sim.segment import Segment
from workshop_sim.sim.policy import Policy

if TYPE_CHECKING:
    from workshop_sim.sim.policy import WorkshopView

Passage = tuple[Cell, Cell, float]

_NONE = np.zeros(0, dtype=np.intp)


def _code(index: SegmentIndex, a: Cell, b: Cell) -> int:
    """The segment code of a passage ``a`` -> ``b`` (-1: a wait in place, not a passage)."""
    if a == b:
        return -1
    code = index.code.get((a, b))
    if code is None:
        raise ValueError(f"no segment {a}-{b} in the graph")
    return code


class PlannedRoute:
    """A planned schedule taken apart once: its cells, entry times and segment codes.

    Parameters
    ----------
    schedule : list of (cell, time)
        When the AGV is planned to be at each cell of its route.
    index : SegmentIndex, optional
        Gives :attr:`segments`, the code of each passage (``-1`` for a wait in place).

    Examples
    --------
    >>> plan = PlannedRoute([((0, 0), 0.0), ((0, 1), 1.0), ((0, 2), 2.0)])
    >>> which, shift = plan.remaining([(0, 1), (0, 2)], moving=False, now=1.5)
    >>> plan.passages(which), shift
    ([1], 0.5)
    """

    def __init__(
        self, schedule: Sequence[tuple[Cell, float]], index: SegmentIndex | None = None
    ) -> None:
        self.schedule = schedule
        self.cells: list[Cell] = [c for c, _t in schedule]
        self.times: list[float] = [t for _c, t in schedule]
        self.entry = np.array(self.times[:-1], dtype=float)
        # Entry times of a route never go down, so "from now on" is a suffix (found by
        # bisection); a schedule that does go back in time is scanned whole.
        self._ordered = bool(np.all(self.entry[1:] >= self.entry[:-1]))
        self.segments: np.ndarray | None = None
        if index is not None:
            self.segments = np.array(
                [_code(index, a, b) for a, b in itertools.pairwise(self.cells)], dtype=np.int64
            )

    def remaining(
        self, route: Sequence[Cell], moving: bool, now: float
    ) -> tuple[slice | np.ndarray, float]:
        """The passages still to come and the delay added to their planned times.

        The passages are an index into :attr:`entry` and :attr:`segments` (a
        slice, or an array of indices).  ``route`` is the AGV's remaining route
        (starting at the cell it stands on or is leaving); when it is not a
        suffix of the schedule the AGV left its plan (e.g. it backed off) and
        only the schedule's passages from ``now`` on count, undelayed.  A
        ``moving`` AGV's first passage is already in the record points.
        """
        cells = self.cells
        last = len(cells) - 1
        k = len(cells) - len(route)
        if route and k >= 0 and cells[k:] == (route if isinstance(route, list) else list(route)):
            k += 1 if moving else 0
            if k >= last:
                return _NONE, 0.0
            return slice(k, last), max(0.0, now - self.times[k])
        if self._ordered:
            return slice(int(np.searchsorted(self.entry, now, side="left")), last), 0.0
        return np.flatnonzero(self.entry >= now), 0.0

    def passages(self, which: slice | np.ndarray) -> list[int]:
        """The passage numbers of an index returned by :meth:`remaining`."""
        if isinstance(which, slice):
            return list(range(*which.indices(len(self.entry))))
        return which.tolist()


def remaining_passages(
    schedule: list[tuple[Cell, float]], route: list[Cell], moving: bool, now: float
) -> list[Passage]:
    """The passages still to come of a planned ``schedule``, re-timed for the delay so far.

    See :meth:`PlannedRoute.remaining` for which passages these are.

    Examples
    --------
    Planned at 0 along a row, the AGV still stands on its second cell at 3 T:

    >>> plan = [((0, 0), 0.0), ((0, 1), 1.0), ((0, 2), 2.0), ((0, 3), 3.0)]
    >>> remaining_passages(plan, [(0, 1), (0, 2), (0, 3)], moving=False, now=3.0)
    [((0, 1), (0, 2), 3.0), ((0, 2), (0, 3), 4.0)]
    """
    plan = PlannedRoute(schedule)
    which, shift = plan.remaining(route, moving, now)
    cells, times = plan.cells, plan.times
    return [(cells[i], cells[i + 1], times[i] + shift) for i in plan.passages(which)]


class LoadBalancingPolicy(Policy):
    """Plan every route on ``balanced_length`` (Section VI, Steps 1–5).

    The lengths are kept by one :class:`~workshop_sim.balancing.BalancedWeights`
    per graph, which rewrites (and announces) only the edges whose balanced
    length changed since the previous plan.
    """

    name = "load-balancing"
    # In a crowded workshop the balancer lengthens a large part of the map, where A* on
    # the geometric table expands thousands of nodes; a table of the balanced lengths
    # themselves costs one compiled Dijkstra per plan (docs/performance.md).
    heuristic = "exact"

    def __init__(self, spec=None) -> None:
        super().__init__(spec)
        self._weights: BalancedWeights | None = None
        self._plans: dict[str, PlannedRoute] = {}

    @property
    def last_table(self) -> dict[Segment, BalancedSegment]:
        """The balancer's output for the latest plan (segment -> BalancedSegment)."""
        return {} if self._weights is None else self._weights.table()

    def _gather(
        self, workshop: WorkshopView, agv_id: str, now: float, index: SegmentIndex | None
    ) -> dict[str, tuple[list[Passage], list[tuple[PlannedRoute, slice | np.ndarray, float]]]]:
        """Per other AGV: its driven passages (trace order) and its planned ones still to come.

        Finished moves come from the trace, newest first (it is appended on
        arrival, so the scan stops at the first arrival before ``now - W``); a
        move in progress is the AGV's latest passage in its segment's record point.
        Schedules are taken apart once each (:class:`PlannedRoute`, cached until
        the AGV plans again).
        """
        lo = now - workshop.window
        out: dict[str, tuple[list[Passage], list]] = {}
        for move in reversed(workshop.moves):
            if move.t_arrive < lo:
                break
            if move.agv != agv_id and lo <= move.t_depart < now:
                out.setdefault(move.agv, ([], []))[0].append((move.src, move.dst, move.t_depart))
        plans = self._plans
        for other, schedule in workshop.schedules.items():
            agv = workshop.by_id.get(other)
            if other == agv_id or agv is None or agv.parked:
                continue
            driven, planned = out.setdefault(other, ([], []))
            route = agv.route
            moving = len(agv.held) > 1 and len(route) > 1
            if moving:
                # Its latest passage of the segment it is on (entered at or before now).
                a, b = route[0], route[1]
                t = workshop.record_points.latest(a, b, other)
                if t is not None and t >= lo:
                    driven.append((a, b, t))
            plan = plans.get(other)
            if (
                plan is None
                or plan.schedule is not schedule
                or (index is not None and plan.segments is None)
            ):
                plan = plans[other] = PlannedRoute(schedule, index)
            which, shift = plan.remaining(route, moving, now)
            planned.append((plan, which, shift))
        return out

    def traffic(self, workshop: WorkshopView, agv_id: str, now: float) -> dict[str, list[Passage]]:
        """Other AGVs' passages around ``now``: driven in ``[now - W, now)`` and planned.

        Each AGV's passages are in time order (ties: driven first, newest first),
        the AGVs in id order: the order in which the balancer multiplies them.
        """
        out = {}
        for name, (driven, planned) in sorted(self._gather(workshop, agv_id, now, None).items()):
            ps = list(driven)
            for plan, which, shift in planned:
                cells, times = plan.cells, plan.times
                ps.extend((cells[i], cells[i + 1], times[i] + shift) for i in plan.passages(which))
            out[name] = sorted(ps, key=lambda p: p[2])
        return out

    def plan_weight(self, workshop: WorkshopView, agv_id: str, now: float) -> str:
        held = {c: a for c, a in workshop.held_cells().items() if a != agv_id}
        if self._weights is None or self._weights.graph is not workshop.graph:
            self._weights = BalancedWeights(workshop.graph)
            self._plans = {}
        index = self._weights.index
        gathered = self._gather(workshop, agv_id, now, index)
        names = sorted(gathered)
        driven_agv, driven_seg, driven_t = [], [], []
        planned_agv, planned_seg, planned_t, planned_shift = [], [], [], []
        for k, name in enumerate(names):
            driven, planned = gathered[name]
            for u, v, t in driven:
                driven_agv.append(k)
                driven_seg.append(_code(index, u, v))
                driven_t.append(t)
            for plan, which, shift in planned:
                planned_agv.append(k)
                planned_seg.append(plan.segments[which])
                planned_t.append(plan.entry[which])
                planned_shift.append(shift)
        lengths = np.array([len(a) for a in planned_seg], dtype=np.int64)
        agv = np.concatenate(
            (
                np.array(driven_agv, dtype=np.int64),
                np.repeat(np.array(planned_agv, np.int64), lengths),
            )
        )
        seg = np.concatenate((np.array(driven_seg, dtype=np.int64), *planned_seg))
        t = np.concatenate(
            (
                np.array(driven_t, dtype=float),
                np.concatenate((*planned_t, np.zeros(0)))
                + np.repeat(np.array(planned_shift, dtype=float), lengths),
            )
        )
        # By AGV, then time, ties in the order gathered (as traffic() sorts them): the
        # driven passages are sorted, and all come before the AGV's planned ones, which
        # start at now and are in time order already.
        n_driven = len(driven_t)
        order = np.concatenate(
            (np.lexsort((t[:n_driven], agv[:n_driven])), np.arange(n_driven, len(t)))
        )
        order = order[np.argsort(agv[order], kind="stable")]
        order = order[seg[order] >= 0]  # waits in place are no passages
        agv, seg, t = agv[order], seg[order], t[order]
        self._weights.update_codes(names, agv, seg, t, workshop.window, held)
        return BALANCED_ATTR
