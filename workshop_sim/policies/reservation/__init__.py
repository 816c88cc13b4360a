"""Coordination planned ahead in time: the reservation table and safe-interval path planning.

These modules do not depend on SimPy.  :mod:`~workshop_sim.policies.reservation.schedule`
is what a plan is (timed moves, waits included),
:mod:`~workshop_sim.policies.reservation.reservation_table` books the cells and 2x2
diagonal blocks a schedule holds, using the collision check's own holding
rule, and :mod:`~workshop_sim.policies.reservation.sipp` finds the earliest schedule
through a table, guided by the exact distance tables of
:class:`~workshop_sim.planning.distances.GoalDistances`.
"""

from workshop_sim.policies.reservation.reservation_table import (
    DoubleBookingError,
    Hold,
    ReservationTable,
)
from workshop_sim.policies.reservation.schedule import PlannedMove, Schedule
from workshop_sim.policies.reservation.sipp import Roads, plan_aside, plan_schedule

__all__ = [
    "DoubleBookingError",
    "Hold",
    "PlannedMove",
    "ReservationTable",
    "Roads",
    "Schedule",
    "plan_aside",
    "plan_schedule",
]
