"""PIBT and ``workshop-sim mapf``: exact small runs, valid moves, SoC accounting, bad input."""

from __future__ import annotations

import dataclasses
import itertools
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workshop_sim.analysis.check import check_results_dir, check_trace
from workshop_sim.cli import main
from workshop_sim.core.grid import GridMap, random_grid
from workshop_sim.core.trace import Move
from workshop_sim.io.movingai import read_map, read_scen, write_scen
from workshop_sim.mapf.instance import MapfInstance, load_instance, random_scen_rows
from workshop_sim.mapf.solve import final_arrivals, solve_instance
from workshop_sim.policies.pibt.planner import Pibt, PibtError, solve
from workshop_sim.run.testing import random_workshops
from workshop_sim.scenario.model import CoordinationSpec

# A corridor with one pocket below its middle: b sits on its goal in the way of a.
POCKET = "...\n#.#"


def test_pibt_pushes_an_agent_off_its_goal_by_priority_inheritance():
    # b is at its goal, so it never moves on its own: only a's inherited priority moves it.
    g = GridMap.from_text(POCKET, connectivity=4)
    configs = solve(g, [(0, 0), (0, 1)], [(0, 2), (0, 1)], 20, following=True)
    assert configs == [[(0, 0), (0, 1)], [(0, 1), (1, 1)], [(0, 2), (0, 1)]]


def test_without_following_the_pusher_waits_until_the_cell_is_vacant():
    g = GridMap.from_text(POCKET, connectivity=4)
    configs = solve(g, [(0, 0), (0, 1)], [(0, 2), (0, 1)], 20, following=False)
    assert configs == [
        [(0, 0), (0, 1)],
        [(0, 0), (1, 1)],  # b leaves for the pocket; a may not follow it in this step
        [(0, 1), (1, 1)],
        [(0, 2), (1, 1)],
        [(0, 2), (0, 1)],
    ]


def test_pibt_backtracks_when_the_child_has_no_way_out():
    # a at the end wants (0, 1) where b stands; b's only other cell is a's: b fails, a stays.
    g = GridMap.from_text("..", connectivity=4)
    pibt = Pibt(g, [(0, 0), (0, 1)], [(0, 1), (0, 0)])
    assert pibt.step() == [(0, 0), (0, 1)]


def test_pibt_refuses_8_connected_maps():
    with pytest.raises(PibtError, match="4-connected"):
        Pibt(GridMap.from_text("..."), [(0, 0)], [(0, 2)])


def _mapf_conflicts(configs):
    """Vertex and swap conflicts of a step-synchronous plan (the MAPF rule)."""
    out = []
    for t in range(1, len(configs)):
        if len(set(configs[t])) != len(configs[t]):
            out.append(f"vertex conflict at step {t}")
        before = {c: i for i, c in enumerate(configs[t - 1])}
        for i, c in enumerate(configs[t]):
            j = before.get(c)
            if j is not None and j != i and configs[t][j] == configs[t - 1][i]:
                out.append(f"swap of {i} and {j} at step {t}")
    return out


@st.composite
def small_instances(draw):
    seed = draw(st.integers(0, 10_000))
    rng = np.random.default_rng(seed)
    rows, cols = draw(st.integers(2, 7)), draw(st.integers(2, 7))
    grid = random_grid(rows, cols, draw(st.sampled_from([0.0, 0.1, 0.25])), rng, connectivity=4)
    free = grid.free_cells()
    n = draw(st.integers(1, max(1, len(free) // 2)))
    if len(free) < n:
        n = len(free)
    starts = [free[k] for k in rng.choice(len(free), n, replace=False)]
    goals = [free[k] for k in rng.choice(len(free), n, replace=False)]
    return grid, starts, goals, seed


@settings(max_examples=60, deadline=None)
@given(small_instances())
def test_pibt_moves_are_valid_in_both_rules(inst):
    grid, starts, goals, seed = inst
    for following in (True, False):
        configs = solve(grid, starts, goals, 30, following=following, seed=seed)
        assert configs[0] == [tuple(s) for s in starts]
        for a, b in itertools.pairwise(configs):
            assert all(u == v or grid.step_allowed(u, v) for u, v in zip(a, b, strict=True))
        assert _mapf_conflicts(configs) == []
    # Without following the trace also passes the workshop's own collision check.
    instance = MapfInstance("h", grid, tuple(starts), tuple(goals))
    r = solve_instance(instance, "pibt", until=30, seed=seed)
    assert check_trace(r.moves, grid, dict(zip(instance.agent_ids, starts, strict=True))) == []


@pytest.mark.parametrize(("n", "anchor"), [(50, 1376), (100, 3220), (200, 6916), (400, 18864)])
def test_pibt_soc_within_ten_percent_of_the_reference_pibt(data_dir, n, anchor):
    # The anchor: the reference Python PIBT on the first N rows, 4-connected.
    inst = load_instance(
        data_dir / "random-32-32-10.map", data_dir / "random-32-32-10-random-1.scen", n, 4
    )
    r = solve_instance(inst, "pibt", following=True)
    assert r.success
    assert abs(r.summary()["soc"] - anchor) <= 0.10 * anchor


def test_soc_accounting_by_hand():
    # Every figure below is counted by hand from this trace:
    #   a1: (0,0) -> (0,3), moves at t = 0, 1, 2: final arrival 3, optimum 3
    #   a2: (1,0) -> (1,0), never moves: final arrival 0, optimum 0
    #   a3: (0,3) -> (1,3), there at 1, leaves, back at 5: final arrival 5, optimum 1
    #   SoC 3 + 0 + 5 = 8 (lb 4), makespan 5 (lb 3)
    g = GridMap.from_text("....\n.#..", connectivity=4)
    inst = MapfInstance("hand", g, ((0, 0), (1, 0), (0, 3)), ((0, 3), (1, 0), (1, 3)))
    moves = [
        Move("a3", "g3", (0, 3), (1, 3), 0.0, 1.0),
        Move("a1", "g1", (0, 0), (0, 1), 0.0, 1.0),
        Move("a1", "g1", (0, 1), (0, 2), 1.0, 2.0),
        Move("a3", "g3", (1, 3), (1, 2), 1.0, 2.0),  # a3 leaves its goal ...
        Move("a1", "g1", (0, 2), (0, 3), 2.0, 3.0),
        Move("a3", "g3", (1, 2), (1, 3), 4.0, 5.0),  # ... and is back for good at 5
    ]
    assert final_arrivals(inst, moves) == [3.0, 0.0, 5.0]
    assert inst.single_agent_optima() == [3.0, 0.0, 1.0]
    from workshop_sim.mapf.solve import MapfResult

    r = MapfResult(inst, "hand", moves, [], end_time=5.0, runtime_s=0.0, optima=[3.0, 0.0, 1.0])
    s = r.summary()
    assert (s["success"], s["soc"], s["soc_lb"], s["makespan"], s["makespan_lb"]) == (
        True,
        8.0,
        4.0,
        5.0,
        3.0,
    )
    # Ending off its goal counts the end time and fails the run.
    r = MapfResult(inst, "hand", moves[:-1], [], end_time=9.0, runtime_s=0.0, optima=[3, 0, 1])
    assert (r.success, r.summary()["soc"]) == (False, 3.0 + 0.0 + 9.0)


@pytest.mark.parametrize("policy", ["pibt", "none", "load-balancing"])
def test_mapf_on_the_tunnel_writes_a_clean_trace(data_dir, tmp_path, capsys, policy):
    out = tmp_path / policy
    files = [str(data_dir / "tunnel.map"), str(data_dir / "tunnel.scen")]
    options = ["--agents", "4", "--policy", policy, "--connectivity", "4", "--until", "60"]
    code = main(["mapf", *files, *options, "--json", "--out", str(out)])
    summary = json.loads(capsys.readouterr().out)
    assert code == (0 if summary["success"] else 1)
    assert set(summary) == {
        "success",
        "soc",
        "soc_lb",
        "makespan",
        "makespan_lb",
        "runtime_s",
        "agents",
        "policy",
    }
    assert (summary["agents"], summary["policy"], summary["soc_lb"]) == (4, policy, 9.0)
    assert check_results_dir(out) == []
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["mapf"]["soc"] == summary["soc"]


@pytest.mark.parametrize("seed", range(4))
def test_mapf_on_small_random_instances_every_trace_clean(tmp_path, seed):
    grid = random_grid(8, 8, 0.15, np.random.default_rng(seed), connectivity=4)
    from workshop_sim.io.movingai import write_map

    write_map(grid, tmp_path / "r.map")
    write_scen(tmp_path / "r.scen", random_scen_rows(grid, 6, seed, "r.map"))
    for policy in ("pibt", "none"):
        out = tmp_path / f"{policy}-out"
        argv = ["mapf", str(tmp_path / "r.map"), str(tmp_path / "r.scen"), "--agents", "6"]
        main([*argv, "--policy", policy, "--connectivity", "4", "--until", "80", "--out", str(out)])
        assert check_results_dir(out) == []


def _one_line_error(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_bad_input_exits_2_with_one_line(data_dir, tmp_path, capsys):
    m, s = str(data_dir / "random-32-32-10.map"), str(data_dir / "random-32-32-10-random-1.scen")
    pibt = ["mapf", m, s, "--agents", "5", "--policy", "pibt"]
    assert "4-connected" in _one_line_error(capsys, pibt)
    assert "between 1 and the 461 rows" in _one_line_error(
        capsys, ["mapf", m, s, "--agents", "462", "--policy", "none"]
    )
    assert "--following" in _one_line_error(
        capsys, [*pibt, "--connectivity", "4", "--following", "--out", str(tmp_path / "o")]
    )
    assert (
        "no such file"
        in _one_line_error(
            capsys, ["mapf", m, str(tmp_path / "nope.scen"), "--agents", "1", "--policy", "none"]
        ).lower()
    )
    rows = read_scen(s)[:2]
    grid = read_map(m)
    blocked = next(c for c in ((r, c) for r in range(32) for c in range(32)) if not grid.is_free(c))
    bad = tmp_path / "bad.scen"
    write_scen(bad, [rows[0], rows[1].__class__(**{**rows[1].__dict__, "start": blocked})])
    line = _one_line_error(capsys, ["mapf", m, str(bad), "--agents", "2", "--policy", "none"])
    assert line.startswith(f"{bad}:3:") and ": start: " in line and "obstacle" in line
    write_scen(bad, [rows[0], rows[1].__class__(**{**rows[1].__dict__, "goal": rows[0].goal})])
    line = _one_line_error(capsys, ["mapf", m, str(bad), "--agents", "2", "--policy", "none"])
    assert ": goal: " in line and "also the goal of line 2" in line
    assert not (tmp_path / "o").exists()


def test_random_scen_rows_are_seeded_and_the_shipped_warehouse_scen_is_theirs(data_dir):
    grid = read_map(data_dir / "warehouse-10-20-10-2-1.map", connectivity=4)
    rows = random_scen_rows(grid, 1000, 1, "warehouse-10-20-10-2-1.map")
    shipped = read_scen(data_dir / "warehouse-10-20-10-2-1-random-1.scen")
    assert [(r.start, r.goal) for r in rows] == [(r.start, r.goal) for r in shipped]
    assert [r.optimal_length for r in rows[:20]] == pytest.approx(
        [r.optimal_length for r in shipped[:20]]
    )


def test_workshop_run_sends_agvs_that_gave_way_back_to_their_goal():
    # b parks on its goal in a's way; it moves into the pocket, and a later round brings it back.
    g = GridMap.from_text(POCKET, connectivity=4)
    inst = MapfInstance("pocket", g, ((0, 0), (0, 1)), ((0, 2), (0, 1)))
    r = solve_instance(inst, "none", until=100)
    assert r.success and r.arrivals[1] > 0
    assert any(m.agv == "a2" and m.dst == (1, 1) for m in r.moves)
    assert check_trace(r.moves, g, dict(zip(inst.agent_ids, inst.starts, strict=True))) == []


def test_pibt_as_a_lifelong_workshop_policy_serves_every_task_cleanly():
    from workshop_sim.run.simulation import simulate
    from workshop_sim.run.testing import tiny_scenario

    grid = "......\n.#..#.\n......\n.#..#."
    agvs = [("A", (0, 0)), ("B", (2, 5)), ("C", (3, 0))]
    tasks = [
        dict(id="J1", pickup=(0, 5), dropoff=(3, 2)),
        dict(id="J2", pickup=(2, 0), dropoff=(0, 3), release=1.0),
        dict(id="J3", pickup=(3, 5), dropoff=(0, 0), release=2.0),
        dict(id="J4", dropoff=(2, 2), agv="C", release=2.0),
    ]
    s = tiny_scenario(grid, agvs, tasks, connectivity=4)
    s = dataclasses.replace(s, coordination=CoordinationSpec(policy="pibt"))
    r = simulate(s)
    assert r.metrics["unfinished_tasks"] == []
    assert check_trace(r.moves, s.grid, {a: c for a, c in agvs}) == []
    # Unit ticks: every move takes one T and starts on a whole T.
    assert all(m.t_arrive - m.t_depart == 1.0 and m.t_depart == int(m.t_depart) for m in r.moves)
    assert r.metrics["conflicts"] == 0


def test_pibt_workshop_policy_refuses_8_connected_maps():
    from workshop_sim.core.errors import UserError
    from workshop_sim.run.simulation import simulate
    from workshop_sim.run.testing import tiny_scenario

    s = tiny_scenario("...", [("A", (0, 0))], [dict(id="J", dropoff=(0, 2))])
    s = dataclasses.replace(s, coordination=CoordinationSpec(policy="pibt"))
    with pytest.raises(UserError, match="4-connected"):
        simulate(s)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.data())
def test_pibt_workshop_traces_are_always_clean(data):
    from workshop_sim.run.simulation import simulate

    s = data.draw(random_workshops().filter(lambda w: w.grid.connectivity == 4))
    s = dataclasses.replace(s, coordination=CoordinationSpec(policy="pibt"))
    r = simulate(s)
    assert check_trace(r.moves, s.grid, {a.id: a.start for a in s.agvs}) == []
    assert r.metrics["end_time"] <= s.simulation.until
