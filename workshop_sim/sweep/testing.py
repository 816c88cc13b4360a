"""Run functions for tests: importable by every worker, unlike functions in test files."""

from __future__ import annotations

from typing import Any

from workshop_sim.sweep.worker import run_scenario_dict

#: :func:`failing_run` raises for a scenario whose ``simulation.until`` is this value.
FAIL_UNTIL = 666


def failing_run(scenario: dict[str, Any], seed: int) -> dict[str, float | int]:
    """:func:`~workshop_sim.sweep.worker.run_scenario_dict`, except that it raises for one level.

    Examples
    --------
    >>> failing_run({"simulation": {"until": FAIL_UNTIL}}, 1)
    Traceback (most recent call last):
    ...
    RuntimeError: injected failure (simulation.until=666)
    """
    if scenario.get("simulation", {}).get("until") == FAIL_UNTIL:
        raise RuntimeError(f"injected failure (simulation.until={FAIL_UNTIL})")
    return run_scenario_dict(scenario, seed)
