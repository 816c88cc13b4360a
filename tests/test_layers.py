"""The layers of docs/architecture.md hold: every import goes down, never up.

The check reads the source with :mod:`ast` (nothing is imported), so it sees
imports inside functions and under ``TYPE_CHECKING`` too.  A module that is not
in :data:`LAYERS` (a new one) is not checked until it is added here and to
docs/architecture.md.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parents[1] / "workshop_sim"

#: Top-level module or subpackage of workshop_sim -> its layer (higher calls lower).
LAYERS = {
    # 0 foundation: what a cell, a segment, a grid, a trace and an error are.
    "cell": 0,
    "segment": 0,
    "grid": 0,
    "movingai": 0,
    "errors": 0,
    "seeding": 0,
    "trace": 0,
    "results": 0,
    "limits": 0,
    # 1 pure functions over a trace, and route planning.
    "metrics": 1,
    "check": 1,
    "consistency": 1,
    "deadlock_kinds": 1,
    "operations": 1,
    "planning": 1,
    # 2 over planning: the load balancer's equations, distance tables, lower bounds; scenario input.
    "balancing": 2,
    "distances": 2,
    "lower_bounds": 2,
    "pibt": 2,
    "scenario": 2,
    # 3 the SimPy simulation.
    "sim": 3,
    # 4 results folders: written (run, and the MAPF solver's), drawn (plots).
    "run": 4,
    "mapf": 4,
    "plots": 4,
    "replay": 4,
    # 5 front ends.
    "experiments": 5,
    "sweep": 5,
    "cli": 5,
    "__main__": 5,
}
FOUNDATION = {name for name, layer in LAYERS.items() if layer == 0}

#: Upward imports that are deliberate: (importing module, imported module) -> why.
EXCEPTIONS = {
    ("workshop_sim.scenario.checks", "workshop_sim.sim.policies"): (
        "the scenario check looks policy names up in the one registry, at check time"
    ),
}


def _imports(path: Path) -> list[str]:
    """Every ``workshop_sim...`` module imported anywhere in the file at ``path``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append(node.module)
    return [name for name in out if name.split(".")[0] == "workshop_sim"]


def _module(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _top(module: str) -> str | None:
    """``workshop_sim.sim.agv`` -> ``sim``; the root package itself -> ``None``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


SOURCES = sorted(PACKAGE.rglob("*.py"))


def _upward_imports() -> list[str]:
    problems = []
    for path in SOURCES:
        module = _module(path)
        here = _top(module)
        if here not in LAYERS:
            continue
        for target in _imports(path):
            there = _top(target)
            # The root package only offers __version__ at import time (its front door is lazy).
            if there is None or there not in LAYERS or there == here:
                continue
            if LAYERS[there] > LAYERS[here] and (module, target) not in EXCEPTIONS:
                problems.append(
                    f"{module} (layer {LAYERS[here]}) imports {target} (layer {LAYERS[there]})"
                )
    return problems


def test_every_import_goes_down_a_layer():
    assert _upward_imports() == []


@pytest.mark.parametrize("name", sorted(FOUNDATION))
def test_foundation_imports_only_foundation(name):
    paths = [p for p in SOURCES if _top(_module(p)) == name]
    assert paths
    for path in paths:
        above = [t for t in _imports(path) if _top(t) not in FOUNDATION | {None}]
        assert above == [], f"{path.name} imports {above}"


def test_balancing_imports_nothing_from_sim():
    assert not [t for t in _imports(PACKAGE / "balancing.py") if _top(t) == "sim"]


def test_the_exceptions_are_still_needed():
    found = {(_module(p), t) for p in SOURCES for t in _imports(p)}
    assert set(EXCEPTIONS) <= found, "remove exceptions that no longer occur"
