"""The SimPy workshop simulation: AGVs, tasks, planner service, conflicts, deadlocks.

Modules: :mod:`~workshop_sim.sim.workshop` (cells as resources, shared state),
:mod:`~workshop_sim.sim.agv` (the AGV process) with its states
(:mod:`~workshop_sim.sim.agv_state`) and messages (:mod:`~workshop_sim.sim.messages`),
:mod:`~workshop_sim.sim.fleet` (questions about the whole fleet when giving way),
:mod:`~workshop_sim.sim.tasks` (release and assignment),
:mod:`~workshop_sim.sim.planner_service`, :mod:`~workshop_sim.sim.record_points`,
:mod:`~workshop_sim.sim.deadlock`, :mod:`~workshop_sim.sim.policy` (the
coordination hook) with :mod:`~workshop_sim.sim.policies` (the registry) and
:mod:`~workshop_sim.sim.runner` (:func:`simulate`).  Writing a results folder is
:func:`workshop_sim.run.run_scenario`, one layer up.
"""

from workshop_sim.sim.policies import POLICIES, make_policy
from workshop_sim.sim.policy import Policy, WorkshopView
from workshop_sim.sim.record_points import RecordPoints
from workshop_sim.sim.runner import SimulationResult, simulate

__all__ = [
    "POLICIES",
    "Policy",
    "RecordPoints",
    "SimulationResult",
    "WorkshopView",
    "make_policy",
    "simulate",
]
