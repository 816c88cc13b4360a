"""The SimPy workshop simulation: AGVs, tasks, planner service, conflicts, deadlocks.

Modules: :mod:`~workshop_sim.sim.workshop` (cells as resources, shared state),
:mod:`~workshop_sim.sim.agv` (the AGV process), :mod:`~workshop_sim.sim.tasks`
(release and assignment), :mod:`~workshop_sim.sim.planner_service`,
:mod:`~workshop_sim.sim.record_points`, :mod:`~workshop_sim.sim.deadlock`,
:mod:`~workshop_sim.sim.policy` (the coordination hook) and
:mod:`~workshop_sim.sim.runner` (:func:`simulate`, :func:`run_scenario`).
"""

from workshop_sim.sim.policy import POLICIES, Policy, make_policy
from workshop_sim.sim.record_points import RecordPoints
from workshop_sim.sim.runner import SimulationResult, run_scenario, simulate

__all__ = [
    "POLICIES",
    "Policy",
    "RecordPoints",
    "SimulationResult",
    "make_policy",
    "run_scenario",
    "simulate",
]
