"""The collision check: every kind of violation is caught, clean traces pass."""

from __future__ import annotations

from workshop_sim.analysis.check import check_results_dir, check_trace, holding_intervals
from workshop_sim.cli import main
from workshop_sim.core.grid import GridMap
from workshop_sim.core.trace import Move
from workshop_sim.run import run_scenario
from workshop_sim.run.testing import tiny_scenario

OPEN = GridMap.from_text("...\n...\n...")


def mv(agv, src, dst, t0, t1, task="J"):
    return Move(agv, task, src, dst, t0, t1)


def test_clean_follow_the_leader_passes():
    # B enters A's old cell exactly when A arrives in the next one: half-open intervals.
    trace = [
        mv("A", (0, 1), (0, 2), 0, 1),
        mv("B", (0, 0), (0, 1), 1, 2),
    ]
    assert check_trace(trace, OPEN) == []


def test_entering_a_cell_before_it_is_released_is_an_overlap():
    trace = [
        mv("A", (0, 1), (0, 2), 0, 1),
        mv("B", (0, 0), (0, 1), 0.5, 1.5),
    ]
    assert check_trace(trace, OPEN) == ["cell 0,1: A holds it from -inf to 1, B from 0.5 to inf"]


def test_swap_is_caught():
    trace = [mv("A", (0, 0), (0, 1), 0, 1), mv("B", (0, 1), (0, 0), 0, 1)]
    problems = check_trace(trace, OPEN)
    assert len(problems) == 2 and all(p.startswith("cell 0,") for p in problems)


def test_diagonal_crossing_of_one_block_is_caught():
    trace = [mv("A", (0, 0), (1, 1), 0, 1.414214), mv("B", (0, 1), (1, 0), 0.5, 1.914214)]
    assert check_trace(trace, OPEN) == ["block 0,0: A and B cross its diagonals at 0.5"]
    later = [trace[0], mv("B", (0, 1), (1, 0), 1.414214, 2.828428)]
    assert check_trace(later, OPEN) == []


def test_obstacle_corner_contiguity_and_time_order():
    grid = GridMap.from_text(".#\n..")
    trace = [
        mv("A", (0, 0), (0, 1), 0, 1),  # into the obstacle
        mv("B", (1, 1), (0, 0), 0, 1.414214),  # cuts the blocked corner
        mv("C", (1, 0), (1, 1), 5, 6),
        mv("C", (0, 0), (1, 0), 7, 8),  # not contiguous
        mv("D", (1, 0), (0, 0), 3, 3),  # arrives when it departs
    ]
    problems = check_trace(trace, grid, starts={"C": (1, 0), "D": (1, 0)})
    text = "\n".join(problems)
    assert "A 0,0->0,1 at 0: move into or out of an obstacle or off the map" in text
    assert "B 1,1->0,0 at 0: illegal move (not adjacent, or cuts a blocked corner)" in text
    assert "C 0,0->1,0 at 7: not contiguous, the AGV was at 1,1" in text
    assert "D 1,0->0,0 at 3: arrives at 3, not after departing" in text


def test_parked_agv_without_moves_is_held_all_run():
    trace = [mv("A", (0, 0), (0, 1), 0, 1)]
    assert check_trace(trace, OPEN, starts={"A": (0, 0), "P": (0, 1)}) == [
        "cell 0,1: P holds it from -inf to inf, A from 0 to inf"
    ]


def test_holding_intervals():
    trace = [mv("A", (0, 0), (0, 1), 0, 1), mv("A", (0, 1), (1, 1), 2, 3)]
    assert holding_intervals(trace) == [
        ((0, 0), float("-inf"), 1, "A"),
        ((0, 1), 0, 3, "A"),
        ((1, 1), 2, float("inf"), "A"),
    ]


def _results_dir(folder):
    """A clean results folder of a one-AGV run on OPEN, as ``workshop-sim run`` writes it."""
    scenario = tiny_scenario(OPEN.to_text(), [("A", (0, 0))], [dict(id="J", dropoff=(0, 2))])
    run_scenario(scenario, folder, plots=False)
    return folder


def test_check_cli_exit_codes(tmp_path, capsys):
    clean = _results_dir(tmp_path / "clean")
    assert main(["check", str(clean)]) == 0
    assert capsys.readouterr().out == f"OK {clean}: no violations\n"
    bad = _results_dir(tmp_path / "bad")
    lines = (bad / "moves.csv").read_text().splitlines()
    lines[1] = lines[1].replace("A,J,0,0,0,1,", "A,J,0,0,0,2,")
    (bad / "moves.csv").write_text("\n".join(lines) + "\n")
    assert main(["check", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "A 0,0->0,2 at 0: illegal move" in out and f"violation(s) in {bad}" in out
    assert check_results_dir(bad) != []
    assert main(["check", str(tmp_path / "missing")]) == 2


def test_a_folder_without_events_is_an_input_error(tmp_path, capsys):
    folder = _results_dir(tmp_path / "r")
    (folder / "events.csv").unlink()
    assert main(["check", str(folder)]) == 2
    assert "events.csv: no such file" in capsys.readouterr().err


# -- the trace against the scenario: tiny logs, exact messages ------------------------


def _line(**kw):
    from workshop_sim.scenario.model import AgvSpec, Scenario, SimulationSpec, TaskSpec

    return Scenario(
        "line",
        GridMap.from_text("...."),
        (AgvSpec("A", (0, 0)),),
        (TaskSpec("J", dropoff=(0, 2), **kw),),
        simulation=SimulationSpec(until=10.0),
    )


def ev(t, agv, task, event, detail=""):
    from workshop_sim.core.trace import Event

    return Event(float(t), agv, task, event, detail)


CLEAN_LOG = [
    ev(0, "", "J", "released", "priority=0"),
    ev(0, "A", "J", "assigned", "from=0,0 distance=2.000000"),
    ev(2, "A", "J", "completed", "at=0,2"),
]
CLEAN_MOVES = [mv("A", (0, 0), (0, 1), 0, 1), mv("A", (0, 1), (0, 2), 1, 2)]


def test_a_clean_log_has_no_problems():
    from workshop_sim.analysis.consistency import log_problems

    assert log_problems(CLEAN_MOVES, CLEAN_LOG, _line(), end_time=2.0) == []


def test_task_life_out_of_order_and_by_another_agv():
    from workshop_sim.analysis.consistency import log_problems

    log = [CLEAN_LOG[0], CLEAN_LOG[2], CLEAN_LOG[1]]
    assert log_problems(CLEAN_MOVES, log, _line(), end_time=2.0) == [
        "events.csv:3: task J completed while queued",
        "events.csv:4: at 0, before the row above (2)",
        "metrics.json: end_time 2: tasks remain open, so the run ends at simulation.until 10",
    ]


def test_waits_open_and_close_in_pairs():
    from workshop_sim.analysis.consistency import log_problems

    log = [*CLEAN_LOG[:2], ev(0, "A", "J", "wait_end", "cell=0,1"), CLEAN_LOG[2]]
    assert log_problems(CLEAN_MOVES, log, _line(), end_time=2.0) == [
        "events.csv:4: A: wait_end without a wait_start"
    ]


def test_a_move_names_the_task_its_agv_serves():
    from workshop_sim.analysis.consistency import log_problems

    moves = [mv("A", (0, 0), (0, 1), 0, 1, task=""), CLEAN_MOVES[1]]
    assert log_problems(moves, CLEAN_LOG, _line(), end_time=2.0) == [
        "moves.csv:2: A moves for no task arriving at 1, but serves J then"
    ]


def test_the_run_ends_at_the_last_completion():
    from workshop_sim.analysis.consistency import log_problems

    assert log_problems(CLEAN_MOVES, CLEAN_LOG, _line(), end_time=3.0) == [
        "metrics.json: end_time 3: every task is completed, the last at 2, when the run ends"
    ]
