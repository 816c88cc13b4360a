"""The paper's worked example: the layout, Tables 3–5 and the end without overlap."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from workshop_sim.core.grid import GridMap
from workshop_sim.experiments.example import reproduce_example, run_example
from workshop_sim.experiments.paper_layout import (
    TABLE3_ROUTE,
    TABLE5_ROUTE,
    canonical_shortest_route,
    layout_report,
    search_layout,
    shortest_routes,
)
from workshop_sim.scenario.load import load_scenario

SCENARIO = Path(__file__).parents[1] / "scenarios" / "paper_two_agvs.yaml"
TABLE3 = ["A64", "A54", "A45", "A46", "A57", "A68", "A69"]
TABLE5 = ["A64", "A74", "A85", "A86", "A77", "A68", "A69"]
TIMES = [0.0, 1.0, 2.4142, 3.4142, 4.8284, 6.2426, 7.2426]


@pytest.fixture(scope="module")
def result():
    return run_example(SCENARIO)


def test_table3_routes_conflict_on_a45_a46(result):
    assert result["before"]["AGV1"]["path"] == ["A43", "A44", "A45", "A46", "A47", "A48"]
    assert result["before"]["AGV1"]["times"] == [0, 1, 2, 3, 4, 5]
    assert result["before"]["AGV2"]["path"] == TABLE3
    assert [round(t, 4) for t in result["before"]["AGV2"]["times"]] == TIMES
    where = {(c["kind"], c["where"]) for c in result["conflicts_before"]}
    assert where == {("segment", "A45-A46"), ("cell", "A45"), ("cell", "A46")}
    (seg,) = [c for c in result["conflicts_before"] if c["kind"] == "segment"]
    assert (round(seg["t_start"], 4), seg["t_end"]) == (2.4142, 3.0)


def test_table4_exactly(result):
    rows = [
        (r["segment"], round(r["alpha"], 4), round(r["P"], 4), round(r["L"], 4), r["n"], r["N"])
        for r in result["table4"]
    ]
    assert rows == [
        ("A43-A44", 1.0, 1.6487, 1.6487, 1, 2),
        ("A44-A45", 1.0, 1.6487, 1.6487, 1, 2),
        ("A45-A46", 1.0, 1.6487, 1.6487, 1, 2),
        ("A46-A47", 1.0, 1.6487, 1.6487, 1, 2),
        ("A47-A48", 1.0, 2.7183, 2.7183, 1, 1),
    ]
    assert [(r["M"], r["m"]) for r in result["table4"]] == [
        (8, 0),
        (9, 0),
        (10, 0),
        (11, 0),
        (11, 0),
    ]


def test_table5_and_no_overlap_after_balancing(result):
    assert result["after"]["AGV1"] == result["before"]["AGV1"]
    assert result["after"]["AGV2"]["path"] == TABLE5
    assert [round(t, 4) for t in result["after"]["AGV2"]["times"]] == TIMES
    assert result["conflicts_after"] == []
    # Both routes are 3 + 3 sqrt 2 m: the balancer bought the detour for free.
    assert result["lengths"]["before"]["AGV2"] == pytest.approx(result["lengths"]["after"]["AGV2"])


def test_shipped_layout_is_consistent_and_is_the_search_result():
    grid = load_scenario(SCENARIO).grid
    report = layout_report(grid)
    assert report["consistent"], report["problems"]
    assert (report["M1"], report["paper_overlap"]) == (8, 7)
    found, info = search_layout(seed=2024, tries=700, density=0.3)
    assert info["index"] == 688
    assert np.array_equal(found.blocked, grid.blocked)


def test_ties_are_broken_the_same_way_by_astar_and_by_the_stated_rule():
    graph = load_scenario(SCENARIO).grid.to_graph()
    start, goal = TABLE3_ROUTE[0], TABLE3_ROUTE[-1]
    assert shortest_routes(graph, start, goal) == [TABLE3_ROUTE, TABLE5_ROUTE]
    assert canonical_shortest_route(graph, start, goal) == TABLE3_ROUTE


def test_layout_report_names_what_is_wrong():
    empty = GridMap(np.zeros((10, 10), dtype=bool), corner_cutting=True)
    report = layout_report(empty)
    assert not report["consistent"]
    assert any("AGV#2" in p for p in report["problems"])


def test_reproduce_writes_every_file_and_is_deterministic(tmp_path):
    a = reproduce_example(tmp_path / "a")
    reproduce_example(tmp_path / "b")
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == [
        "example.json",
        "example.md",
        "fig10_time_windows.png",
        "fig11_paths.png",
        "fig12_time_windows.png",
        "workshop-sim.json",
    ]
    text = (tmp_path / "a" / "example.json").read_text()
    assert text == (tmp_path / "b" / "example.json").read_text()
    data = json.loads(text)
    assert set(data["table4"][0]) == {"segment", "alpha", "P", "L", "M", "m", "n", "N"}
    assert data["conflicts_after"] == [] and len(data["conflicts_before"]) == len(
        a["conflicts_before"]
    )
    md = (tmp_path / "a" / "example.md").read_text()
    assert "| A47-A48 | 11 | 0 | 1.0000 | 1 | 1 | 2.7183 | 2.7183 |" in md
