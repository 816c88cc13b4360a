"""PIBT's known incompleteness, pinned: two AGVs that must swap places in a dead end.

docs/algorithms.md ("PIBT stays incomplete") and docs/benchmarks.md ("Known limits") describe
it. The case is kept as a strict expected failure so that a fix shows at once; the dispatch
pool property leaves pibt's completion to this test.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from workshop_sim.analysis.check import check_trace
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import tiny_scenario


def _dead_end_swap():
    # (3, 0) is a dead end: A delivers J1 there, then must leave past B, which waits at (3, 1)
    # to deliver J2 to the same cell. PIBT moves neither onto the other's cell.
    s = tiny_scenario(
        "#...\n....\n#...\n....",
        [("A", (0, 1)), ("B", (0, 2))],
        [
            dict(id="J1", dropoff=(3, 0)),
            dict(id="J2", dropoff=(3, 0)),
            dict(id="J3", dropoff=(0, 1)),
        ],
        connectivity=4,
    )
    return replace(s, coordination=replace(s.coordination, policy="pibt"))


def test_the_dead_end_swap_keeps_its_trace_clean_and_terminates():
    s = _dead_end_swap()
    result = simulate(s)
    assert check_trace(result.moves, s.grid, {a.id: a.start for a in s.agvs}) == []
    assert result.metrics["tasks_completed"] >= 1


@pytest.mark.xfail(strict=True, reason="PIBT cannot swap two AGVs in a dead end")
def test_the_dead_end_swap_completes_every_job():
    assert simulate(_dead_end_swap()).metrics["tasks_completed"] == 3
