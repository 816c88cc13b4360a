"""The ``load-balancing`` policy in the simulation, and ``workshop-sim compare``."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import workshop_sim.run.simulation
from workshop_sim.analysis.check import check_trace
from workshop_sim.cli import main
from workshop_sim.core.errors import UserError
from workshop_sim.core.grid import GridMap
from workshop_sim.core.segment import segment_key
from workshop_sim.core.trace import Move
from workshop_sim.experiments.compare import METRICS, compare_policies
from workshop_sim.policies.load_balancing.balancing import apply_balanced_lengths, balanced_lengths
from workshop_sim.policies.load_balancing.policy import LoadBalancingPolicy, remaining_passages
from workshop_sim.policies.registry import POLICIES
from workshop_sim.run.simulation import simulate
from workshop_sim.scenario.load import load_scenario
from workshop_sim.scenario.model import AgvSpec, CoordinationSpec, Scenario, TaskSpec
from workshop_sim.sim import RecordPoints

PAPER = Path(__file__).parents[1] / "scenarios" / "paper_two_agvs.yaml"

#: An override that gives the paper scenario randomness: two jobs drawn from the seed.
GENERATED = "generated_tasks={rate: 1, count: 2, to: [[8, 4], [9, 0]]}"


def paper(policy: str) -> Scenario:
    return load_scenario(PAPER, [f"coordination.policy={policy}"])


def agv2_arrivals(result):
    return [(m.dst, round(m.t_arrive, 4)) for m in result.moves if m.agv == "AGV2"]


def test_paper_scenario_in_the_simulation_without_coordination():
    result = simulate(paper("none"))
    # Table 3's route; AGV2 waits for AGV1 to clear A46 (priority 0 beats 1).
    assert [c for c, _ in agv2_arrivals(result)] == [(4, 3), (3, 4), (3, 5), (4, 6), (5, 7), (5, 8)]
    assert result.metrics["conflicts"] == 1
    assert result.metrics["total_wait_time"] == pytest.approx(2.0)


def test_paper_scenario_in_the_simulation_with_load_balancing():
    result = simulate(paper("load-balancing"))
    assert agv2_arrivals(result) == [
        ((6, 3), 1.0),
        ((7, 4), 2.4142),
        ((7, 5), 3.4142),
        ((6, 6), 4.8284),
        ((5, 7), 6.2426),
        ((5, 8), 7.2426),
    ]
    assert result.metrics["conflicts"] == 0
    assert result.metrics["total_wait_time"] == 0
    assert check_trace(result.moves, paper("none").grid) == []
    kinds = [(e.agv, e.event) for e in result.events if e.event in ("planned", "completed")]
    assert kinds == [
        ("AGV1", "planned"),
        ("AGV2", "planned"),
        ("AGV1", "completed"),
        ("AGV2", "completed"),
    ]


def test_remaining_passages_follow_the_agv_or_fall_back_to_the_clock():
    plan = [((0, 0), 0.0), ((0, 1), 1.0), ((0, 2), 2.0)]
    # Moving on its first segment: that passage is in the record points already.
    assert remaining_passages(plan, [(0, 0), (0, 1), (0, 2)], moving=True, now=0.5) == [
        ((0, 1), (0, 2), 1.0)
    ]
    # On time: no shift.
    assert remaining_passages(plan, [(0, 0), (0, 1), (0, 2)], moving=False, now=0.0) == [
        ((0, 0), (0, 1), 0.0),
        ((0, 1), (0, 2), 1.0),
    ]
    # Off its plan (backed off to (1, 1)): the plan's passages from now on.
    assert remaining_passages(plan, [(1, 1), (0, 2)], moving=False, now=1.0) == [
        ((0, 1), (0, 2), 1.0)
    ]
    assert remaining_passages(plan, [(0, 2)], moving=False, now=5.0) == []


def test_policy_sees_driven_moving_and_planned_traffic_of_others_only():
    grid = GridMap.from_text(".....")
    rp = RecordPoints(window=2.0)
    moves = [
        Move("A", "J", (0, 3), (0, 4), 0.2, 1.2),  # the planning AGV's own: ignored
        Move("B", "K", (0, 0), (0, 1), 0.5, 1.5),  # within [now - W, now) = [-0.5, 1.5)
    ]
    for m in moves:
        rp.record(m.src, m.dst, m.agv, m.t_depart)
    rp.record((0, 3), (0, 2), "C", 1.0)  # C is driving along it right now
    ws = SimpleNamespace(
        graph=grid.to_graph(),
        window=2.0,
        record_points=rp,
        moves=moves,
        schedules={
            "A": [((0, 4), 1.2)],
            "B": [((0, 1), 1.5), ((0, 2), 2.5)],
            "C": [((0, 3), 1.0), ((0, 2), 2.0)],
        },
        by_id={
            "A": SimpleNamespace(parked=False, route=[(0, 4)], held=[(0, 4)]),
            "B": SimpleNamespace(parked=False, route=[(0, 1), (0, 2)], held=[(0, 1)]),
            "C": SimpleNamespace(parked=False, route=[(0, 3), (0, 2)], held=[(0, 3), (0, 2)]),
        },
        held_cells=lambda: {(0, 4): "A", (0, 1): "B", (0, 3): "C", (0, 2): "C"},
    )
    policy = LoadBalancingPolicy()
    assert traffic(policy, ws, "A", 1.5) == {
        "B": [((0, 0), (0, 1), 0.5), ((0, 1), (0, 2), 1.5)],
        "C": [((0, 3), (0, 2), 1.0)],
    }
    assert policy.plan_weight(ws, "A", 1.5) == "balanced_length"
    lengths = {(u, v): round(d["balanced_length"], 4) for u, v, d in ws.graph.edges(data=True)}
    # By hand, (M, m, n, N) per passage; cells held by A, the planner, do not count:
    #   B on 0,0-0,1 at 0.5: (2, 1, 1, 2)  (0,2) held by C   -> e^(1/2) e^(1/2)
    #   B on 0,1-0,2 at 1.5: (3, 2, 1, 1)  (0,2), (0,3) by C -> e^(2/3) e
    #   C on 0,2-0,3 at 1.0: (3, 1, 1, 1)  (0,1) held by B   -> e^(1/3) e
    assert lengths == {
        ((0, 0), (0, 1)): round(math.e, 4),
        ((0, 1), (0, 2)): round(math.exp(5 / 3), 4),
        ((0, 2), (0, 3)): round(math.exp(4 / 3), 4),
        ((0, 3), (0, 4)): 1.0,
    }
    # The next plan rewrites only what changed: with no traffic every edge is back to 1.
    ws.moves, ws.schedules, ws.record_points = [], {}, RecordPoints(2.0)
    ws.held_cells = dict
    policy.plan_weight(ws, "A", 10.0)
    assert all(d["balanced_length"] == 1.0 for _, _, d in ws.graph.edges(data=True))


@st.composite
def open_floors(draw):
    """An obstacle-free floor, so every instance is solvable, with 2-3 AGVs and 1-4 jobs."""
    rows, cols = draw(st.integers(3, 6)), draw(st.integers(4, 6))
    grid = GridMap(np.zeros((rows, cols), dtype=bool))
    cells = grid.free_cells()
    starts = draw(st.lists(st.sampled_from(cells), min_size=2, max_size=3, unique=True))
    jobs = draw(
        st.lists(
            st.tuples(st.sampled_from(cells), st.integers(0, 2), st.integers(0, 4)),
            min_size=1,
            max_size=4,
        )
    )
    return Scenario(
        "open",
        grid,
        tuple(AgvSpec(f"AGV{i}", c) for i, c in enumerate(starts)),
        tuple(
            TaskSpec(f"J{k}", dropoff=c, priority=p, release=float(t))
            for k, (c, p, t) in enumerate(jobs)
        ),
        coordination=CoordinationSpec("load-balancing"),
    )


@settings(max_examples=40, deadline=None)
@given(open_floors())
def test_load_balancing_runs_end_complete_and_are_collision_free(scenario):
    result = simulate(scenario, seed=3)
    assert check_trace(result.moves, scenario.grid, {a.id: a.start for a in scenario.agvs}) == []
    assert result.metrics["tasks_completed"] == len(scenario.tasks)
    again = simulate(scenario, seed=3)
    assert again.moves == result.moves


def test_compare_writes_one_row_per_policy(tmp_path):
    rows = compare_policies(PAPER, ["none", "load-balancing"], seeds=2, out_dir=tmp_path / "c")
    assert [r["policy"] for r in rows] == ["none", "load-balancing"]
    # A* and listed tasks: no randomness, so the two seeds are one run, and compare says so
    assert [(r["conflicts"], r["total_wait_time"], r["runs"]) for r in rows] == [
        (1, 2.0, 1),
        (0, 0, 1),
    ]
    assert "no randomness" in rows[0]["note"]
    with (tmp_path / "c" / "compare.csv").open() as fh:
        table = list(csv.reader(fh))
    assert table[0][: 1 + len(METRICS)] == ["policy", *METRICS]
    assert [r[0] for r in table[1:]] == ["none", "load-balancing"]
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == [
        "compare.csv",
        "compare.json",
        "compare.png",
        "runs.csv",
        "workshop-sim.json",
    ]
    saved = json.loads((tmp_path / "c" / "compare.json").read_text())
    assert saved["seeds"] == [7] and saved["scenario"]["name"] == "paper_two_agvs"
    assert saved["random_sources"] == [] and "no randomness" in saved["note"]


def test_a_failing_run_is_recorded_not_raised(monkeypatch, tmp_path):
    real = workshop_sim.run.simulation.simulate

    def flaky(scenario, seed=None):
        if seed == 8:
            raise RuntimeError("boom")
        return real(scenario, seed=seed)

    monkeypatch.setattr(workshop_sim.run.simulation, "simulate", flaky)
    # generated tasks make the seeds differ, so both seeds run
    (row,) = compare_policies(
        PAPER, ["none"], seeds=2, out_dir=tmp_path / "c", overrides=[GENERATED]
    )
    assert (row["runs"], row["errors"], row["note"]) == (1, 1, "")
    errors = [r["error"] for r in row["runs_detail"]]
    assert errors == ["", "RuntimeError: boom"]
    assert "RuntimeError: boom" in (tmp_path / "c" / "runs.csv").read_text()


def test_unknown_policy_is_a_user_error(capsys):
    with pytest.raises(UserError, match="bogus"):
        compare_policies(PAPER, ["none", "bogus"], seeds=1)
    assert main(["compare", str(PAPER), "--policies", "none,bogus", "--seeds", "1"]) == 2
    assert "bogus" in capsys.readouterr().err


def test_cli_prints_the_table_and_the_change(tmp_path, capsys):
    code = main(["compare", str(PAPER), "--seeds", "1", "--out", str(tmp_path / "o")])
    out = capsys.readouterr().out
    assert code == 0
    assert out.splitlines()[0].split()[:2] == ["policy", "makespan"]
    assert "load-balancing vs none: " in out and "conflicts -100.0%" in out
    assert (tmp_path / "o" / "compare.csv").exists()


def test_compare_without_randomness_says_so_and_runs_once(capsys):
    assert main(["compare", str(PAPER), "--policies", "none", "--seeds", "10"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("note: the scenario has no randomness")
    assert "its 10 seeds would give 10 identical runs, so it ran once" in out


def test_run_seed_draws_the_generated_tasks(tmp_path):
    def released(seed):
        out = tmp_path / f"s{seed}"
        args = ["run", str(PAPER), "--set", GENERATED, "--seed", str(seed), "--out", str(out)]
        assert main([*args, "--no-plots"]) == 0
        return json.loads((out / "metrics.json").read_text())["tasks"]

    assert released(1) != released(2)


def traffic(policy, workshop, agv_id, now):
    """Other AGVs' passages around ``now``, gathered in full: driven in ``[now - W, now)``
    (a move in progress from its record point) and planned, each AGV's in time order
    (ties: driven first, newest first), the AGVs in id order -- the order in which the
    balancer multiplies them.  The reference for the policy's kept, coded passages."""
    gathered = {name: (d, []) for name, d in policy._driven(workshop, agv_id, now).items()}
    for other, agv, schedule in policy._others(workshop, agv_id):
        driven, planned = gathered.setdefault(other, ([], []))
        planned.append(policy._planned(workshop, other, agv, schedule, driven, now, None))
    out = {}
    for name, (driven, planned) in sorted(gathered.items()):
        ps = list(driven)
        for plan, which, shift in planned:
            cells, times = plan.cells, plan.times
            ps.extend((cells[i], cells[i + 1], times[i] + shift) for i in plan.passages(which))
        out[name] = sorted(ps, key=lambda p: p[2])
    return out


class CheckedBalancing(LoadBalancingPolicy):
    """Load balancing that, at every plan, recomputes the weights from ``traffic()`` in full."""

    plans = 0

    def plan_weight(self, workshop, agv_id, now):
        attr = super().plan_weight(workshop, agv_id, now)
        graph = nx.Graph((u, v, {"length": d}) for u, v, d in workshop.graph.edges(data="length"))
        held = {c: a for c, a in workshop.held_cells().items() if a != agv_id}
        table = balanced_lengths(
            graph, traffic(self, workshop, agv_id, now), workshop.window, occupied=held
        )
        apply_balanced_lengths(graph, table)
        assert {segment_key(u, v): d[attr] for u, v, d in workshop.graph.edges(data=True)} == {
            segment_key(u, v): d[attr] for u, v, d in graph.edges(data=True)
        }
        assert self.last_table == table
        CheckedBalancing.plans += 1
        return attr


def test_incremental_weights_equal_a_full_rewrite_at_every_plan(monkeypatch):
    scenario = load_scenario(Path(__file__).parents[1] / "scenarios" / "workshop_6agv.yaml")
    assert scenario.coordination.policy == "load-balancing"
    monkeypatch.setitem(
        POLICIES,
        "load-balancing",
        dataclasses.replace(POLICIES["load-balancing"], policy=CheckedBalancing),
    )
    CheckedBalancing.plans = 0
    simulate(scenario)
    assert CheckedBalancing.plans > 20


def test_passages_kept_within_an_instant_equal_a_full_gathering(monkeypatch):
    """A crowded open floor: many AGVs plan at the same instant (the first batch, the
    candidates of each deadlock), so most passages come from the per-instant store; the
    weights must still equal a full rewrite from ``traffic()`` at every plan."""
    from workshop_sim.policies.load_balancing import policy as load_balancing
    from workshop_sim.scenario.model import PlannerSpec, SimulationSpec

    rng = np.random.default_rng(7)
    grid = GridMap.from_text("\n".join(["." * 10] * 8))
    free = sorted(grid.to_graph().nodes)
    picks = rng.choice(len(free), size=18, replace=False)
    agvs = tuple(AgvSpec(f"A{k:02d}", free[int(p)]) for k, p in enumerate(picks))
    stops = rng.choice(len(free), size=(36, 2))
    tasks = tuple(
        TaskSpec(f"J{j}", pickup=free[int(a)], dropoff=free[int(b)], release=float(j // 18))
        for j, (a, b) in enumerate(stops)
    )
    scenario = Scenario(
        "crowded",
        grid,
        agvs,
        tasks,
        seed=3,
        planner=PlannerSpec(algorithm="astar"),
        coordination=CoordinationSpec(policy="load-balancing"),
        simulation=SimulationSpec(until=2000, replan_after=3.0),
    )
    taken_apart = []
    of = load_balancing._Passages.of
    monkeypatch.setattr(
        load_balancing._Passages, "of", classmethod(lambda cls, *a: taken_apart.append(1) or of(*a))
    )
    monkeypatch.setitem(
        POLICIES,
        "load-balancing",
        dataclasses.replace(POLICIES["load-balancing"], policy=CheckedBalancing),
    )
    CheckedBalancing.plans = 0
    result = simulate(scenario)
    assert result.metrics["tasks_completed"] == 36
    assert CheckedBalancing.plans > 60
    # Without the store every plan takes apart all 17 other AGVs' passages.
    assert len(taken_apart) < 0.8 * 17 * CheckedBalancing.plans
