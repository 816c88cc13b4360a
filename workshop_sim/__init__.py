"""workshop-sim: AGVs in an intelligent assembly workshop, as a discrete-event simulation.

The front door: what a notebook or a script needs, one import away.

=====================  ====================================================
``load_scenario``      read and check a scenario YAML file -> ``Scenario``
``simulate``           run a ``Scenario`` in memory -> moves, events, metrics
``run_scenario``       run it and write a results folder (CSV, JSON, PNG)
``plan``               plan one route on a grid graph with a named planner
``compare_policies``   run a scenario under several policies and seeds
``load_results``       read a results folder back (moves, events, metrics)
``render_results``     draw the pictures of a results folder
``check_results_dir``  the collision check of a results folder
``load_sweep``         read and check a sweep file -> ``Sweep`` (its runs)
``run_sweep``          run a sweep on processes or Dask -> results.csv, ...
=====================  ====================================================

Each name is imported on first use (:pep:`562`), so ``import workshop_sim``
stays cheap: it loads neither SimPy, numpy, networkx nor matplotlib.

Examples
--------
>>> from pathlib import Path
>>> import workshop_sim as ws
>>> scenario = ws.load_scenario(Path(ws.__file__).parents[1] / "scenarios/four_way_crossing.yaml")
>>> run = ws.simulate(scenario)
>>> run.metrics["makespan"], run.metrics["tasks_completed"]
(11.0, 4)
>>> route = ws.plan(scenario.grid.to_graph(), (0, 3), (7, 3))
>>> len(route.path), route.length
(8, 7.0)
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Front-door name -> the module that defines it.
_API = {
    "load_scenario": "workshop_sim.scenario.load",
    "simulate": "workshop_sim.run.simulation",
    "run_scenario": "workshop_sim.run.folder",
    "plan": "workshop_sim.planning",
    "compare_policies": "workshop_sim.experiments.compare",
    "load_results": "workshop_sim.plots.derive",
    "render_results": "workshop_sim.plots",
    "check_results_dir": "workshop_sim.analysis.check",
    "load_sweep": "workshop_sim.sweep.design",
    "run_sweep": "workshop_sim.sweep.engine",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module 'workshop_sim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})
