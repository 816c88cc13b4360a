"""Tiny reproductions of the paper's Tables 1 and 2: files, columns, internal consistency."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workshop_sim.cli import main
from workshop_sim.core.grid import GridMap
from workshop_sim.experiments import reproduce as rp
from workshop_sim.experiments import stats
from workshop_sim.planning import path_problems

TINY = {"maps": 2, "seeds": 1, "iterations": 20, "root_seed": 11}


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def num(text: str) -> float:
    return math.nan if text == "" else float(text)


def without_timings(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if not k.endswith("ms_per_iteration")} for r in rows]


@pytest.fixture(scope="module")
def table1(tmp_path_factory):
    out = tmp_path_factory.mktemp("t1") / "table1"
    res = rp.reproduce_table("table1", out_dir=out, jobs=1, **TINY)
    return res, out


@pytest.fixture(scope="module")
def table1_two_jobs(tmp_path_factory):
    out = tmp_path_factory.mktemp("t1j2") / "table1"
    res = rp.reproduce_table("table1", out_dir=out, jobs=2, **TINY)
    return res, out


@pytest.fixture(scope="module")
def table2(tmp_path_factory):
    out = tmp_path_factory.mktemp("t2") / "table2"
    res = rp.reproduce_table("table2", out_dir=out, ablation=True, **TINY)
    return res, out


def test_paper_coordinates_map_to_row_col():
    assert rp.paper_cell(*rp.PAPER_START_XY) == rp.START == (17, 2)
    assert rp.paper_cell(*rp.PAPER_GOAL_XY) == rp.GOAL == (2, 16)


@pytest.mark.parametrize("spec", [rp.TABLE1, rp.TABLE2], ids=lambda s: s.name)
def test_transcribed_paper_columns_give_the_papers_averages(spec):
    n = len(spec.variants)
    means = [float(np.mean(spec.paper_columns[v.column])) for v in spec.variants]
    assert means == pytest.approx(spec.paper_average[:n], abs=0.005)
    # The paper took its average-row reductions of the averages rounded to 2 decimals.
    rounded = [round(m, 2) for m in means]
    for c, printed in zip(spec.comparisons, spec.paper_average[n:], strict=True):
        col = [v.column for v in spec.variants]
        ours = rp.reduction(rounded[col.index(c.baseline)], rounded[col.index(c.improved)])
        assert ours == pytest.approx(printed, abs=0.01)


def test_table1_writes_every_file(table1):
    _, out = table1
    for name in (
        "table1.csv",
        "table1.md",
        "table1.json",
        "table1_runs.csv",
        "fig5_paths.png",
        "fig5_convergence.png",
        "maps/map01.map",
        "maps/map02.map",
    ):
        assert (out / name).stat().st_size > 0, name
    assert not list(out.parent.glob("*.tmp-*"))


def test_table1_columns_and_rows(table1):
    _, out = table1
    rows = read_csv(out / "table1.csv")
    header = list(rows[0])
    assert header[:6] == ["No.", "CACO", "CACOS", "CACOIS", "RPC1", "RPNCT2"]
    assert header == rp.table_columns(rp.TABLE1.variants, rp.TABLE1.comparisons)
    for v in ("CACO", "CACOS", "CACOIS"):
        for suffix in ("length_ratio", "success_rate", "dead_ant_rate", "ms_per_iteration"):
            assert f"{v}_{suffix}" in header
    assert [r["No."] for r in rows] == ["1", "2", "Average value"]


def test_reductions_are_one_minus_ratio_per_row_and_of_averages(table1):
    _, out = table1
    rows = read_csv(out / "table1.csv")
    for r in rows:
        caco, cacos, cacois = num(r["CACO"]), num(r["CACOS"]), num(r["CACOIS"])
        assert num(r["RPC1"]) == pytest.approx(100 * (1 - cacois / caco), abs=1e-5)
        assert num(r["RPNCT2"]) == pytest.approx(100 * (1 - cacois / cacos), abs=1e-5)
    maps, average = rows[:-1], rows[-1]
    for col in ("CACO", "CACOS", "CACOIS", "CACO_length_ratio", "optimum_length"):
        assert num(average[col]) == pytest.approx(np.mean([num(r[col]) for r in maps]), abs=1e-5)


def test_table_means_come_from_the_runs(table1):
    _, out = table1
    runs = read_csv(out / "table1_runs.csv")
    rows = read_csv(out / "table1.csv")
    assert len(runs) == TINY["maps"] * TINY["seeds"] * 3
    for r in rows[:-1]:
        for v in ("CACO", "CACOS", "CACOIS"):
            mine = [x for x in runs if x["map"] == r["No."] and x["variant"] == v]
            assert num(r[v]) == pytest.approx(np.mean([num(x["first_best"]) for x in mine]))
            assert num(r[f"{v}_success_rate"]) == np.mean([x["success"] == "True" for x in mine])
    for x in runs:
        assert x["error"] == ""
        assert 1 <= num(x["first_best"]) <= num(x["last_change"]) <= TINY["iterations"]
        assert num(x["length_ratio"]) >= 1 - 1e-9  # nothing beats A*
        assert 0 <= num(x["dead_ant_rate"]) <= 1


def test_every_path_is_valid_on_its_map(table1):
    res, _ = table1
    graphs = {m.index: m.grid.to_graph() for m in res.maps}
    for run in res.runs:
        assert run.success
        assert run.path[0] == rp.START and run.path[-1] == rp.GOAL
        assert path_problems(graphs[run.map], run.path) == []


def test_results_do_not_depend_on_jobs(table1, table1_two_jobs):
    (_, one), (_, two) = table1, table1_two_jobs
    assert (one / "table1.json").read_bytes() == (two / "table1.json").read_bytes()
    for name in ("table1.csv", "table1_runs.csv"):
        a, b = read_csv(one / name), read_csv(two / name)
        assert without_timings(a) == without_timings(b)
    for i in (1, 2):
        m = f"maps/map{i:02d}.map"
        assert (one / m).read_bytes() == (two / m).read_bytes()


def test_markdown_shows_paper_average_and_statistics(table1):
    _, out = table1
    md = (out / "table1.md").read_text()
    assert "**Average value (paper)** | 19.40 | 12.73 | 10.87 | 43.97% | 14.61%" in md
    assert "Average value (ours)" in md
    assert "Wilcoxon" in md and "95% CI" in md
    for label in ("RPC1: CACOIS vs CACO", "RPNCT2: CACOIS vs CACOS", "CACOS vs CACO"):
        for metric in ("first best", "last change", "length / optimum"):
            assert f"| {label} | {metric} |" in md
    assert "last change" in md and "redrawn" in md


def test_seed_changes_maps_and_first_maps_do_not_depend_on_their_number():
    a, b = rp.draw_map(1, root_seed=0), rp.draw_map(1, root_seed=1)
    assert not np.array_equal(a.grid.blocked, b.grid.blocked)
    few, more = rp.draw_maps(2, root_seed=5), rp.draw_maps(3, root_seed=5)
    for x, y in zip(few, more, strict=False):
        assert np.array_equal(x.grid.blocked, y.grid.blocked)
    for m in more:
        assert m.grid.is_free(rp.START) and m.grid.is_free(rp.GOAL)
        assert m.grid.blocked.shape == (20, 20)


def test_redraws_are_counted_when_the_goal_is_unreachable(monkeypatch):
    # A wall through every second draw forces exactly one redraw per map.
    calls = {"n": 0}
    real = rp.random_grid

    def walled(*args, **kwargs):
        grid = real(*args, **kwargs)
        calls["n"] += 1
        if calls["n"] % 2:
            blocked = np.array(grid.blocked)
            blocked[10, :] = True
            return GridMap(blocked, corner_cutting=grid.corner_cutting)
        return grid

    monkeypatch.setattr(rp, "random_grid", walled)
    maps = rp.draw_maps(2, root_seed=3)
    assert [m.redraws for m in maps] == [1, 1]


def test_table1_classic_column_equals_table2_classic_column(table1):
    # Same root seed: same maps and the same ant streams, so the same classic runs.
    res2 = rp.reproduce_table("table2", **TINY)
    caco = [r.first_best for r in table1[0].runs if r.variant == "CACO"]
    mnct = [r.first_best for r in res2.runs if r.variant == "MNCTACO"]
    assert caco == mnct


def test_table2_with_ablation(table2):
    _, out = table2
    for name in ("table2.csv", "table2.md", "table2_ablation.csv", "fig6_rho.png"):
        assert (out / name).exists(), name
    for name in ("fig7_paths.png", "fig7_convergence.png"):
        assert (out / name).exists(), name
    rows = read_csv(out / "table2.csv")
    assert list(rows[0])[:4] == ["No.", "MNCTACO", "MNCTACOIPVC", "RPMNCT"]
    for r in rows:
        base, ipvc = num(r["MNCTACO"]), num(r["MNCTACOIPVC"])
        assert num(r["RPMNCT"]) == pytest.approx(100 * (1 - ipvc / base), abs=1e-5)
    abl = read_csv(out / "table2_ablation.csv")
    assert list(abl[0])[1:5] == ["constant", "falling", "literal", "rising"]
    # The falling schedule is MNCTACOIPVC itself: the same run, reported twice.
    assert [r["falling"] for r in abl] == [r["MNCTACOIPVC"] for r in rows]
    md = (out / "table2.md").read_text()
    assert "Ablation: rho schedules" in md
    for schedule in ("falling", "literal", "rising"):
        assert f"| {schedule} vs constant | first best |" in md


def test_a_raising_planner_is_recorded_not_fatal():
    maps = rp.draw_maps(1, root_seed=0)
    runs = rp.run_protocol(maps, [rp.Variant("BROKEN", "no-such-planner")], 1, 0, iterations=2)
    assert len(runs) == 1 and not runs[0].success
    assert "unknown planner" in runs[0].error


def test_progress_bar_is_off_when_stderr_is_not_a_terminal(capsys):
    rp.reproduce_table("table2", maps=1, seeds=1, iterations=2, ants=3)
    assert capsys.readouterr().err == ""


def test_cli_reproduce(tmp_path, capsys):
    out = tmp_path / "t2"
    argv = ["reproduce", "table2", "--maps", "1", "--seeds", "2", "--iterations", "5"]
    assert main([*argv, "--seed", "4", "--out", str(out), "--jobs", "2"]) == 0
    text = capsys.readouterr().out
    assert "RPMNCT" in text and "paper 59.25%" in text and str(out) in text
    assert (out / "table2.csv").exists()


def test_cli_rejects_bad_counts(capsys):
    assert main(["reproduce", "table1", "--maps", "0"]) == 2
    assert "positive integer" in capsys.readouterr().err


def test_table1_ablation_compares_double_step_guards(tmp_path):
    out = tmp_path / "t1a"
    rp.reproduce_table("table1", maps=1, seeds=1, iterations=10, ablation=True, out_dir=out)
    rows = read_csv(out / "table1.csv")
    abl = read_csv(out / "table1_ablation.csv")
    assert list(abl[0])[1:5] == ["paper", "reinforced", "lookahead", "closer"]
    # CACOIS is the paper's literal Algorithm 1: the ablation's baseline, the same run.
    assert [r["paper"] for r in abl] == [r["CACOIS"] for r in rows]
    assert "Ablation: double-step guards of CACOIS" in (out / "table1.md").read_text()


@settings(max_examples=15, deadline=None)
@given(root=st.integers(0, 2**32 - 1), index=st.integers(1, 40), cc=st.booleans())
def test_every_protocol_map_has_a_route_between_free_start_and_goal(root, index, cc):
    m = rp.draw_map(index, root_seed=root, corner_cutting=cc)
    assert m.grid.is_free(rp.START) and m.grid.is_free(rp.GOAL)
    graph = m.grid.to_graph()
    assert path_problems(graph, m.optimum_path) == []
    assert m.optimum_path[0] == rp.START and m.optimum_path[-1] == rp.GOAL
    assert m.redraws >= 0


@settings(max_examples=40, deadline=None)
@given(pairs=st.lists(st.tuples(st.integers(1, 140), st.integers(1, 140)), min_size=1, max_size=30))
def test_paired_wilcoxon_is_symmetric_and_a_probability(pairs):
    a, b = zip(*pairs, strict=True)
    ab, ba = stats.paired_wilcoxon(a, b), stats.paired_wilcoxon(b, a)
    assert 0.0 <= ab.p_value <= 1.0
    assert ab.p_value == pytest.approx(ba.p_value)
    assert ab.median_difference == -ba.median_difference
    assert ab.n == len(pairs) and ab.n_nonzero == sum(x != y for x, y in pairs)
