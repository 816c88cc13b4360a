"""Deadlock forensics: each kind on a tiny trace, and every shipped scenario's deadlocks kinded."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

from workshop_sim.analysis.deadlock_kinds import (
    DEADLOCKS_FILE,
    Deadlock,
    DeadlockKind,
    classify_deadlocks,
    deadlocks_by_kind,
    deadlocks_csv,
    read_deadlocks,
)
from workshop_sim.core.errors import UserError
from workshop_sim.core.grid import GridMap
from workshop_sim.core.trace import Event, Move
from workshop_sim.plots.deadlocks import draw_deadlocks, results_deadlocks
from workshop_sim.plots.derive import load_results
from workshop_sim.plots.layout import results_grid
from workshop_sim.run import run_scenario
from workshop_sim.run.simulation import simulate
from workshop_sim.scenario.load import load_scenario

SCENARIOS = sorted((Path(__file__).parents[1] / "scenarios").glob("*.yaml"))

OPEN = GridMap.from_text("......\n......")
LANE = GridMap.from_text("......\n##.###")


def _nose_to_nose(detail: str, task_b: str = "K") -> tuple[list[Move], list[Event]]:
    # A at (0,1) and B at (0,2), each waiting for the other's cell.
    mv = [Move("A", "J", (0, 0), (0, 1), 0.0, 1.0), Move("B", task_b, (0, 3), (0, 2), 0.0, 1.0)]
    ev = [
        Event(1.0, "A", "J", "wait_start", "cell=0,2 holder=B"),
        Event(1.0, "B", task_b, "wait_start", "cell=0,1 holder=A"),
        Event(1.0, "B", task_b, "deadlock", detail),
        Event(1.0, "B", task_b, "wait_end", "cell=0,1 waited=0.000000 outcome=backoff"),
    ]
    return mv, ev


def test_nose_to_nose_on_a_single_lane_is_head_on():
    mv, ev = _nose_to_nose("cycle=B>A>B victim=B action=backoff via=0,3")
    (d,) = classify_deadlocks(mv, ev, LANE)
    assert (d.kind, d.agvs, d.cells, d.wants) == (
        DeadlockKind.HEAD_ON,
        ("B", "A"),
        ((0, 2), (0, 1)),
        ((0, 1), (0, 2)),
    )
    assert (d.resolution, d.victim, d.via) == ("backoff", "B", (0, 3))
    assert deadlocks_csv([d]).splitlines()[1] == (
        '1.000000,head-on,B>A>B,"0,2 0,1","0,1 0,2",backoff,B,"0,3"'
    )


def test_nose_to_nose_with_room_to_pass_is_a_swap():
    mv, ev = _nose_to_nose("cycle=B>A>B victim=B action=replan via=1,2")
    assert [d.kind for d in classify_deadlocks(mv, ev, OPEN)] == [DeadlockKind.SWAP]


def test_a_member_without_a_task_makes_it_parked_blocker():
    mv, ev = _nose_to_nose("cycle=B>A>B victim=A action=backoff via=0,0", task_b="")
    assert [d.kind for d in classify_deadlocks(mv, ev, LANE)] == [DeadlockKind.PARKED_BLOCKER]


def test_asking_a_parked_agv_makes_it_parked_blocker():
    mv, ev = _nose_to_nose("cycle=B>A>B victim=P action=ask via=1,2")
    ev[2] = Event(1.0, "P", "", "deadlock", ev[2].detail)
    assert [d.kind for d in classify_deadlocks(mv, ev, OPEN)] == [DeadlockKind.PARKED_BLOCKER]


@pytest.mark.parametrize(
    "detail",
    ["cycle=B>A>B victim=C action=backoff via=1,2", "cycle=B>A>B action=none"],
    ids=["outsider-makes-room", "no-way-out"],
)
def test_a_cycle_that_cannot_free_itself_is_gridlock(detail):
    mv, ev = _nose_to_nose(detail)
    assert [d.kind for d in classify_deadlocks(mv, ev, OPEN)] == [DeadlockKind.GRIDLOCK]


def test_three_or_more_in_a_loop_is_cyclic():
    # Three parked-at-start AGVs in a 2x2 square, each wanting the next one's cell.
    starts = {"A": (0, 0), "B": (0, 1), "C": (1, 0)}
    ev = [
        Event(0.0, "A", "J", "wait_start", "cell=0,1 holder=B"),
        Event(0.0, "B", "K", "wait_start", "cell=1,0 holder=C"),
        Event(0.0, "C", "L", "wait_start", "cell=0,0 holder=A"),
        Event(0.0, "C", "L", "deadlock", "cycle=C>A>B>C victim=C action=backoff via=1,1"),
    ]
    (d,) = classify_deadlocks([], ev, GridMap.from_text("..\n.."), starts)
    assert d.kind == DeadlockKind.CYCLIC
    assert (d.cells, d.wants) == (((1, 0), (0, 0), (0, 1)), ((0, 0), (0, 1), (1, 0)))


def test_a_trace_that_cannot_be_rebuilt_is_unknown_and_counted():
    ev = [Event(1.0, "A", "J", "deadlock", "victim=A action=replan")]
    ds = classify_deadlocks([], ev, OPEN)
    assert [d.kind for d in ds] == [DeadlockKind.UNKNOWN]
    assert deadlocks_by_kind(ds)["unknown"] == 1


@pytest.fixture(scope="module")
def shipped(shipped_run) -> dict[str, Path]:
    # Each run_scenario(load_scenario(path), folder, plots=False), made once per session.
    return {path.stem: shipped_run(path.stem) for path in SCENARIOS}


def test_every_deadlock_of_every_shipped_scenario_has_a_kind(shipped):
    total = 0
    for name, folder in shipped.items():
        results = load_results(folder)
        ds = results_deadlocks(results)
        assert len(ds) == results.metrics["deadlocks"], name
        assert all(d.kind is not DeadlockKind.UNKNOWN for d in ds), (name, ds)
        assert all(None not in d.cells and None not in d.wants for d in ds), (name, ds)
        total += len(ds)
    assert total > 0


def test_the_shipped_examples_show_their_kind(shipped):
    kinds = {n: deadlocks_by_kind(results_deadlocks(load_results(f))) for n, f in shipped.items()}
    assert kinds["corridor_passing_bay"]["head-on"] == 1
    assert kinds["four_way_crossing"]["cyclic"] == 1


def test_deadlocks_png_marks_each_kind(shipped):
    art = draw_deadlocks(load_results(shipped["four_way_crossing"])).chart_artists
    assert art.cells == {"cyclic": [(3, 4), (3, 3), (4, 3), (4, 4)]}
    assert "cyclic (1)" in [t.get_text() for t in art.legend.get_texts()]


def _logged_and_rebuilt(moves, events, grid, starts) -> tuple[list[str], list[str]]:
    logged = [e.fields.get("kind") for e in events if e.event == "deadlock"]
    rebuilt = [str(d.kind) for d in classify_deadlocks(moves, events, grid, starts)]
    return logged, rebuilt


def test_the_kind_the_resolver_logs_is_the_kind_rebuilt_from_the_trace(shipped):
    for name, folder in shipped.items():
        results = load_results(folder)
        grid, _ = results_grid(results)
        starts = {a["id"]: tuple(a["start"]) for a in results.scenario["agvs"]}
        logged, rebuilt = _logged_and_rebuilt(results.moves, results.events, grid, starts)
        assert logged == rebuilt, name


def test_random_workshops_rebuild_every_logged_kind():
    # The golden test's 20 dense random workshops: their deadlocks, kinded twice.
    spec = importlib.util.spec_from_file_location("golden", Path(__file__).with_name("golden.py"))
    golden = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(golden)
    seen = []
    for i in range(golden.N_RANDOM):
        scenario = golden.random_workshop(i)
        r = simulate(scenario)
        starts = {a.id: tuple(a.start) for a in scenario.agvs}
        logged, rebuilt = _logged_and_rebuilt(r.moves, r.events, scenario.grid, starts)
        assert logged == rebuilt, i
        assert "unknown" not in rebuilt, i
        seen += rebuilt
    assert seen, "the random workshops should have deadlocks"


def test_deadlocks_csv_reads_back_row_for_row(shipped):
    for name, folder in shipped.items():
        text = (folder / DEADLOCKS_FILE).read_text()
        assert deadlocks_csv(read_deadlocks(folder / DEADLOCKS_FILE)) == text, name


def test_a_deadlock_row_with_unknown_cells_reads_back():
    d = Deadlock(
        2.0, DeadlockKind.UNKNOWN, ("A", "B"), (None, (0, 1)), (None, None), "none", "", None
    )
    assert Deadlock.from_row(d.row()) == d
    empty = Deadlock(2.0, DeadlockKind.UNKNOWN, (), (), (), "", "", None)
    assert Deadlock.from_row(empty.row()) == empty


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("t,kind\n", ":1: expected columns t,kind,cycle"),
        (
            deadlocks_csv([]) + '1.0,odd,A>B>A,"0,1 0,2","0,2 0,1",backoff,B,\n',
            ":2: bad row: 'odd'",
        ),
        (deadlocks_csv([]) + '1.0,swap,A>B>A,"0,1","0,2 0,1",backoff,B,\n', ":2: bad row: 1 cells"),
    ],
)
def test_a_bad_deadlocks_csv_is_one_line_naming_the_line(tmp_path, text, needle):
    path = tmp_path / DEADLOCKS_FILE
    path.write_text(text)
    with pytest.raises(ValueError, match=re.escape(needle)):
        read_deadlocks(path)


def test_the_plots_read_the_deadlocks_the_run_wrote(shipped, tmp_path):
    # The kinds shown are deadlocks.csv's, not a second classification of the trace.
    folder = tmp_path / "crossing"
    folder.mkdir()
    for f in shipped["four_way_crossing"].iterdir():
        (folder / f.name).write_bytes(f.read_bytes())
    csv = folder / DEADLOCKS_FILE
    csv.write_text(csv.read_text().replace(",cyclic,", ",gridlock,"))
    assert [d.kind for d in results_deadlocks(load_results(folder))] == [DeadlockKind.GRIDLOCK]
    csv.write_text("broken\n")
    with pytest.raises(UserError, match=r"deadlocks\.csv:1: expected columns"):
        results_deadlocks(load_results(folder))
    csv.unlink()  # a folder without one is classified from its trace
    assert [d.kind for d in results_deadlocks(load_results(folder))] == [DeadlockKind.CYCLIC]


def test_a_run_classifies_its_deadlocks_once(monkeypatch, tmp_path):
    import workshop_sim.analysis.metrics
    import workshop_sim.plots.deadlocks
    import workshop_sim.run.simulation

    calls = []

    def counted(*args, **kwargs):
        calls.append(1)
        return classify_deadlocks(*args, **kwargs)

    for module in (
        workshop_sim.analysis.metrics,
        workshop_sim.plots.deadlocks,
        workshop_sim.run.simulation,
    ):
        monkeypatch.setattr(module, "classify_deadlocks", counted)
    scenario = load_scenario(Path(__file__).parents[1] / "scenarios" / "four_way_crossing.yaml")
    result = run_scenario(scenario, tmp_path / "out", plots=False, html=True)
    assert len(calls) == 1
    assert result.metrics["deadlocks_by_kind"]["cyclic"] == 1
    assert read_deadlocks(tmp_path / "out" / DEADLOCKS_FILE) == [
        Deadlock.from_row(d.row()) for d in result.deadlocks
    ]
