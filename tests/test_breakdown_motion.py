"""Breakdowns with acceleration and braking: an AGV that breaks at speed brakes there.

A corridor ``......``; A drives from 0,0 to 0,5 with acceleration 1 and
deceleration 2 m/T² at 1 m/T: leaving a stop costs 0.5 T, braking into one
0.25 T.  Its failure falls due after 2 T of work (operating clock), in its
second move, which it was to pass at speed: the failure takes effect at that
move's arrival, an unforeseen stop (``emergency_stop``), and the AGV stands at
least its braking time there, however short the repair.
"""

from __future__ import annotations

import dataclasses

import pytest

from workshop_sim.analysis.vehicle_check import vehicle_problems
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import event_lines, move_lines, timed_scenario
from workshop_sim.vehicle.battery import Failures
from workshop_sim.vehicle.durations import Duration


def corridor_run(policy: str, repair: float):
    """A's run along the corridor under ``policy``, its failures repaired in ``repair`` T."""
    s = timed_scenario(
        "......",
        [("A", (0, 0))],
        [dict(id="J", dropoff=(0, 5))],
        policy=policy,
        acceleration=1.0,
        deceleration=2.0,
    )
    failures = Failures(Duration.constant(2.0), Duration.constant(repair))
    s = dataclasses.replace(s, agvs=(dataclasses.replace(s.agvs[0], failures=failures),))
    r = simulate(s)
    assert vehicle_problems(r.moves, r.events, s, r.metrics["end_time"]) == []
    return r


KINDS = {"emergency_stop", "breakdown", "repaired", "planned_wait", "completed"}


@pytest.mark.parametrize("policy", ["none", "reservation"])
def test_an_agv_that_breaks_down_at_speed_makes_an_emergency_stop(policy):
    r = corridor_run(policy, 5.0)
    # 0,1->0,2 was to be passed at speed (1 T): A stops there unforeseen, and once
    # repaired leaves from a stop (1.5 T); its next failure falls due in the same way.
    assert event_lines(r, KINDS) == [
        "2.500 A J emergency_stop at=0,2",
        "2.500 A J breakdown at=0,2",
        "7.500 A J repaired at=0,2",
        "10.000 A J emergency_stop at=0,4",
        "10.000 A J breakdown at=0,4",
        "15.000 A J repaired at=0,4",
        "16.750 A J completed at=0,5",
    ]
    assert move_lines(r) == [
        "A 0,0->0,1 0-1.5",
        "A 0,1->0,2 1.5-2.5",
        "A 0,2->0,3 7.5-9",
        "A 0,3->0,4 9-10",
        "A 0,4->0,5 15-16.75",
    ]


def test_a_repair_shorter_than_the_braking_leaves_after_the_braking():
    # Repaired 0.1 T after the stop, A still brakes until 2.75 (0.25 T): under none it
    # sets off then; reservation books its rest from then, and keeps to the booking.
    none = corridor_run("none", 0.1)
    reservation = corridor_run("reservation", 0.1)
    assert (
        move_lines(none)
        == move_lines(reservation)
        == [
            "A 0,0->0,1 0-1.5",
            "A 0,1->0,2 1.5-2.5",
            "A 0,2->0,3 2.75-4.25",
            "A 0,3->0,4 4.25-5.25",
            "A 0,4->0,5 5.5-7.25",
        ]
    )
    assert event_lines(reservation, KINDS | {"reservation_miss"}) == [
        "2.500 A J emergency_stop at=0,2",
        "2.500 A J breakdown at=0,2",
        "2.600 A J repaired at=0,2",
        "2.600 A J planned_wait cell=0,2 until=2.750000",
        "5.250 A J emergency_stop at=0,4",
        "5.250 A J breakdown at=0,4",
        "5.350 A J repaired at=0,4",
        "5.350 A J planned_wait cell=0,4 until=5.500000",
        "7.250 A J completed at=0,5",
    ]
