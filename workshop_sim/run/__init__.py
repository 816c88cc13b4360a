"""Running a scenario: in memory (:func:`simulate`) or into a results folder (:func:`run_scenario`).

This is where the workshop (:mod:`workshop_sim.sim`) meets the policy the scenario names
(:mod:`workshop_sim.policies`).  Names load on first use, so that a process that only
simulates never imports matplotlib.
"""

from __future__ import annotations

import importlib
from typing import Any

_API = {
    "simulate": "workshop_sim.run.simulation",
    "SimulationResult": "workshop_sim.run.simulation",
    "build_simulation": "workshop_sim.run.simulation",
    "run_scenario": "workshop_sim.run.folder",
}

__all__ = list(_API)


def __getattr__(name: str) -> Any:
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'workshop_sim.run' has no attribute {name!r}")
