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

from collections import defaultdict
from typing import TYPE_CHECKING

from workshop_sim.balancing import BALANCED_ATTR, BalancedSegment, BalancedWeights
from workshop_sim.grid import Cell
from workshop_sim.segment import Segment
from workshop_sim.sim.policy import Policy

if TYPE_CHECKING:
    from workshop_sim.sim.policy import WorkshopView

Passage = tuple[Cell, Cell, float]


def remaining_passages(
    schedule: list[tuple[Cell, float]], route: list[Cell], moving: bool, now: float
) -> list[Passage]:
    """The passages still to come of a planned ``schedule``, re-timed for the delay so far.

    ``route`` is the AGV's remaining route (starting at the cell it stands on or
    is leaving); when it is not a suffix of the schedule the AGV left its plan
    (e.g. it backed off) and only the schedule's passages from ``now`` on count.
    A ``moving`` AGV's first passage is already in the record points.

    Examples
    --------
    Planned at 0 along a row, the AGV still stands on its second cell at 3 T:

    >>> plan = [((0, 0), 0.0), ((0, 1), 1.0), ((0, 2), 2.0), ((0, 3), 3.0)]
    >>> remaining_passages(plan, [(0, 1), (0, 2), (0, 3)], moving=False, now=3.0)
    [((0, 1), (0, 2), 3.0), ((0, 2), (0, 3), 4.0)]
    """
    cells = [c for c, _t in schedule]
    k = len(cells) - len(route)
    if route and k >= 0 and cells[k:] == list(route):
        k += 1 if moving else 0
        if k >= len(cells) - 1:
            return []
        shift = max(0.0, now - schedule[k][1])
        return [
            (schedule[i][0], schedule[i + 1][0], schedule[i][1] + shift)
            for i in range(k, len(cells) - 1)
        ]
    return [
        (schedule[i][0], schedule[i + 1][0], schedule[i][1])
        for i in range(len(cells) - 1)
        if schedule[i][1] >= now
    ]


class LoadBalancingPolicy(Policy):
    """Plan every route on ``balanced_length`` (Section VI, Steps 1–5).

    The lengths are kept by one :class:`~workshop_sim.balancing.BalancedWeights`
    per graph, which rewrites (and announces) only the edges whose balanced
    length changed since the previous plan.
    """

    name = "load-balancing"

    def __init__(self, spec=None) -> None:
        super().__init__(spec)
        self._weights: BalancedWeights | None = None

    @property
    def last_table(self) -> dict[Segment, BalancedSegment]:
        """The balancer's output for the latest plan (segment -> BalancedSegment)."""
        return {} if self._weights is None else self._weights.table()

    def traffic(self, workshop: WorkshopView, agv_id: str, now: float) -> dict[str, list[Passage]]:
        """Other AGVs' passages around ``now``: driven in ``[now - W, now)`` and planned.

        Finished moves come from the trace, newest first (it is appended on
        arrival, so the scan stops at the first arrival before ``now - W``); a
        move in progress is the AGV's latest passage in its segment's record point.
        """
        lo = now - workshop.window
        out: dict[str, list[Passage]] = defaultdict(list)
        for move in reversed(workshop.moves):
            if move.t_arrive < lo:
                break
            if move.agv != agv_id and lo <= move.t_depart < now:
                out[move.agv].append((move.src, move.dst, move.t_depart))
        for other, schedule in workshop.schedules.items():
            agv = workshop.by_id.get(other)
            if other == agv_id or agv is None or agv.parked:
                continue
            route = list(agv.route)
            moving = len(agv.held) > 1 and len(route) > 1
            if moving:
                # Its latest passage of the segment it is on (entered at or before now).
                a, b = route[0], route[1]
                t = next(
                    (t for who, t in reversed(workshop.record_points.log(a, b)) if who == other),
                    None,
                )
                if t is not None and t >= lo:
                    out[other].append((a, b, t))
            out[other].extend(remaining_passages(schedule, route, moving, now))
        return {a: sorted(ps, key=lambda p: p[2]) for a, ps in sorted(out.items())}

    def plan_weight(self, workshop: WorkshopView, agv_id: str, now: float) -> str:
        held = {c: a for c, a in workshop.held_cells().items() if a != agv_id}
        if self._weights is None or self._weights.graph is not workshop.graph:
            self._weights = BalancedWeights(workshop.graph)
        self._weights.update(self.traffic(workshop, agv_id, now), workshop.window, occupied=held)
        return BALANCED_ATTR
