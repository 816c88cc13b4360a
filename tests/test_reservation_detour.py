"""``coordination.reservation.detour``: going round a parked AGV instead of moving it aside.

On a ring of corridors A drives from (0, 0) to (0, 4); B is parked on (0, 2), on the short
way.  Moving B aside costs B three moves; going round costs A four T more.  A detour of
four T or more books the way round, and nobody is moved.
"""

from __future__ import annotations

from dataclasses import replace

import pytest
from pydantic import ValidationError

from workshop_sim.analysis.check import check_trace
from workshop_sim.core.grid import GridMap
from workshop_sim.policies.reservation.options import ReservationOptions
from workshop_sim.policies.reservation.planner import ReservationPlanner
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import event_lines, tiny_scenario
from workshop_sim.scenario.model import CoordinationSpec

RING = ".....\n.###.\n....."


@pytest.mark.parametrize(
    ("detour", "route", "asides"),
    [
        (0.0, [(0, 1), (0, 2), (0, 3), (0, 4)], [("B", (1, 4))]),
        (3.0, [(0, 1), (0, 2), (0, 3), (0, 4)], [("B", (1, 4))]),
        (4.0, [(1, 0), (2, 0), (2, 1), (2, 2), (2, 3), (2, 4), (1, 4), (0, 4)], []),
    ],
)
def test_the_way_round_is_booked_within_the_detour(detour, route, asides):
    planner = ReservationPlanner(GridMap.from_text(RING).to_graph(), stay=False, detour=detour)
    planner.add("A", (0, 0))
    planner.add("B", (0, 2))
    out = planner.plan("A", [(0, 4)], now=0.0)
    assert [m.dst for m in out.schedule.moves] == route
    assert [(c.owner, c.schedule.end) for c in out.asides] == asides


@pytest.mark.parametrize(
    ("detour", "log"),
    [
        (
            0.0,
            [
                "0.000 A J planned reason=dropoff to=0,4 cells=5 length=4.000000 wait=0.000000",
                "0.000 B  yielded reason=aside-for-A from=0,2 to=1,4",
                "4.000 A J completed at=0,4",
            ],
        ),
        (
            4.0,
            [
                "0.000 A J planned reason=dropoff to=0,4 cells=9 length=8.000000 wait=0.000000",
                "8.000 A J completed at=0,4",
            ],
        ),
    ],
)
def test_the_run_goes_round_or_moves_b_aside(detour, log):
    s = tiny_scenario(
        RING,
        [("A", (0, 0)), ("B", (0, 2))],
        [dict(id="J", dropoff=(0, 4), agv="A")],
        connectivity=4,
    )
    s = replace(s, coordination=CoordinationSpec("reservation", options={"detour": detour}))
    r = simulate(s)
    assert event_lines(r)[2:] == log
    assert check_trace(r.moves, s.grid, {a.id: a.start for a in s.agvs}) == []


def test_a_negative_detour_is_refused():
    with pytest.raises(ValidationError):
        ReservationOptions.model_validate({"detour": -1.0})
