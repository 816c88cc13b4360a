"""The one run function every executor calls: a scenario document and a seed in, metrics out.

It is a plain top-level function of plain data, so that it pickles by
reference and the same call runs in a local process pool, on a Dask
LocalCluster or on a remote Dask worker.  Only the scenario document (a few
kilobytes, the map inlined as text) goes out and only a flat mapping of
numbers comes back; traces stay on the worker.
"""

from __future__ import annotations

import copy
import json
from typing import Any

from workshop_sim.core.errors import UserError


def scalar_metrics(metrics: dict[str, Any]) -> dict[str, float | int]:
    """The top-level numeric entries of ``metrics.json`` (the seed excluded), in their order.

    Examples
    --------
    >>> scalar_metrics({"makespan": 3.0, "seed": 7, "per_agv": {}, "ok": True, "tasks_total": 2})
    {'makespan': 3.0, 'tasks_total': 2}
    """
    return {
        k: v
        for k, v in metrics.items()
        if isinstance(v, int | float) and not isinstance(v, bool) and k != "seed"
    }


def run_scenario_dict(scenario: dict[str, Any], seed: int) -> dict[str, float | int]:
    """Simulate the scenario document ``scenario`` with root seed ``seed``; its scalar metrics.

    The seed replaces the document's own, so it drives generated tasks, a
    random map without a seed of its own, and the planner.  The document is
    checked again (it is cheap, and a worker may run another version).

    Examples
    --------
    >>> doc = {"name": "t", "map": {"grid": "...."}, "agvs": [{"id": "A", "start": [0, 0]}],
    ...        "tasks": [{"id": "J", "dropoff": [0, 3]}]}
    >>> m = run_scenario_dict(doc, seed=5)
    >>> m["makespan"], m["throughput"], m["utilisation_moving_loaded"]
    (3.0, 333.333333, 1.0)
    """
    from workshop_sim.io.results import dumps_json
    from workshop_sim.run.simulation import simulate
    from workshop_sim.scenario.load import check_marked
    from workshop_sim.scenario.marks import MarkedDocument
    from workshop_sim.sweep.design import RUN_FILE

    data = copy.deepcopy(scenario)
    data["seed"] = int(seed)
    resolved, problems = check_marked(MarkedDocument(data, RUN_FILE))
    if resolved is None:
        raise UserError(problems)
    result = simulate(resolved, seed=int(seed))
    # Rounded as metrics.json is, so that every executor reports the same digits.
    return scalar_metrics(json.loads(dumps_json(scalar_metrics(result.metrics))))
