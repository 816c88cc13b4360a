"""Scenarios: the YAML document, its validation, and the resolved model the simulator runs.

``load_scenario``, ``load_scenario_text`` and ``validate_file`` (from
:mod:`workshop_sim.scenario.load`) are also importable from here; they are
imported lazily, so that using only :mod:`workshop_sim.scenario.model` does
not load pydantic.

Examples
--------
>>> from workshop_sim.scenario import load_scenario_text
>>> load_scenario_text("name: t\\nmap: {grid: '..'}\\nagvs: [{id: A, start: [0, 0]}]").name
't'
"""

from __future__ import annotations

from typing import Any

_LAZY = ("load_scenario", "load_scenario_text", "validate_file", "check_text")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from workshop_sim.scenario import load

        return getattr(load, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = list(_LAZY)
