"""benchmarks/reference_aco.py, the ACO benchmark's per-ant reference, still runs and plans validly.

The reference is what ``bench_aco.py`` measures the vectorised colony against, so it must
keep working as the package changes under it.  A small colony keeps the test cheap; the
benchmark itself runs on one map with one variant to check its wiring to the reference.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from workshop_sim.core.grid import random_grid
from workshop_sim.core.seeding import derive_rng
from workshop_sim.planning import plan
from workshop_sim.planning.aco import VARIANTS
from workshop_sim.planning.base import path_length, path_problems

BENCHMARKS = Path(__file__).parents[1] / "benchmarks"


def _load(name: str):
    """Import ``benchmarks/NAME.py`` (not a package) under its own name, as the benchmark does."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_reference_colony_plans_valid_routes_and_the_benchmark_runs(monkeypatch, capsys):
    reference = _load("reference_aco")
    start, goal = (9, 0), (0, 9)
    grid = random_grid(10, 10, 0.2, derive_rng(0, "reference-test"), keep_free=[start, goal])
    graph = grid.to_graph()
    optimum = plan(graph, start, goal, "astar")
    assert optimum.success
    for variant, spec in VARIANTS.items():
        for guard in ("reinforced", "paper") if spec.double_step else ("reinforced",):
            route = reference.reference_colony(
                graph,
                start,
                goal,
                variant,
                rng=derive_rng(0, "reference-test", variant, guard),
                step_guard=guard,
                ants=8,
                iterations=10,
            )
            label = f"{variant} [{guard}]"
            if not route.success:  # every ant died: the reference reports it as the package does
                assert route.length == float("inf"), label
                continue
            assert route.path[0] == start and route.path[-1] == goal, label
            assert path_problems(graph, route.path) == [], label
            assert route.length == pytest.approx(path_length(graph, route.path)), label
            assert route.length >= optimum.length - 1e-9, label

    bench = _load("bench_aco")
    monkeypatch.chdir(BENCHMARKS.parent)
    argv = ["--maps", "1", "--reference-maps", "1", "--variants", "aco-simplify"]
    assert bench.main([*argv, "--step-guards", "reinforced"]) == 0
    out = capsys.readouterr().out
    assert "| aco-simplify |" in out and "x |" in out  # a row with its speed-up
