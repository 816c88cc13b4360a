"""The SimPy workshop simulation: AGVs, tasks, planner service, conflicts, deadlocks.

Modules: :mod:`~workshop_sim.sim.workshop` (cells as resources, shared state),
:mod:`~workshop_sim.sim.agv` (the AGV process) with its states
(:mod:`~workshop_sim.sim.agv_state`) and messages (:mod:`~workshop_sim.sim.messages`),
:mod:`~workshop_sim.sim.fleet` (questions about the whole fleet when giving way),
:mod:`~workshop_sim.sim.tasks` (release and assignment),
:mod:`~workshop_sim.sim.planner_service`, :mod:`~workshop_sim.sim.record_points`,
:mod:`~workshop_sim.sim.deadlock` and :mod:`~workshop_sim.sim.policy` (the two
roles a coordination policy plays: route policy or motion controller).  The
policies themselves are in :mod:`workshop_sim.policies`; running a scenario, in
memory or into a results folder, is :mod:`workshop_sim.run`, above both.
"""

from workshop_sim.sim.policy import (
    ArrivalEstimates,
    ControlledAgv,
    MotionController,
    Policy,
    RoutePolicy,
    WorkshopView,
)
from workshop_sim.sim.record_points import RecordPoints

__all__ = [
    "ArrivalEstimates",
    "ControlledAgv",
    "MotionController",
    "Policy",
    "RecordPoints",
    "RoutePolicy",
    "WorkshopView",
]
