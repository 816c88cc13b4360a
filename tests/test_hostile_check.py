"""``check`` recomputes every figure it can and accepts every folder the tool wrote.

The cases a hostile probe reported, exactly, and then the two properties:
every valid scenario's results pass ``check``, and every single tampering of a
field from a list (moves, events, metrics, scenario) is a violation.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from workshop_sim.analysis.check import check_results_dir
from workshop_sim.cli import main
from workshop_sim.core.errors import UserError
from workshop_sim.run import run_scenario
from workshop_sim.scenario.load import load_scenario, load_scenario_text

ROOT = Path(__file__).parent.parent

#: Two AGVs, a job with a pickup released at 1 and a job fixed to B; diagonal moves.
TINY = """\
name: hostile
map:
  grid: |
    ......
    ......
    ......
agvs: [{id: A, start: [0, 0]}, {id: B, start: [2, 5]}]
tasks:
  - {id: J1, pickup: [0, 3], dropoff: [2, 0], release: 1.0}
  - {id: J2, dropoff: [0, 5], agv: B}
simulation: {until: 100}
"""

FILES = ("moves.csv", "events.csv", "metrics.json", "deadlocks.csv", "workshop-sim.json")


def cli(*argv: object) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


class Templates(dict):
    """The template folders' files, named by folder (shown short in hypothesis reports)."""

    def __repr__(self) -> str:
        return f"Templates({', '.join(self)})"


@pytest.fixture(scope="module")
def templates(tmp_path_factory) -> dict[str, dict[str, bytes]]:
    """The files of clean results folders: the tiny workshop and the four-way crossing."""
    base = tmp_path_factory.mktemp("templates")
    (base / "tiny.yaml").write_text(TINY)
    out = Templates()
    for name, path in (
        ("tiny", base / "tiny.yaml"),
        ("crossing", ROOT / "scenarios" / "four_way_crossing.yaml"),
    ):
        run_scenario(load_scenario(path), base / name, plots=False)
        out[name] = {f: (base / name / f).read_bytes() for f in FILES}
    return out


def unpack(template: dict[str, bytes], folder: Path) -> Path:
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    for name, content in template.items():
        (folder / name).write_bytes(content)
    return folder


@pytest.fixture
def tiny(templates, tmp_path) -> Path:
    return unpack(templates["tiny"], tmp_path / "r")


def read_rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def write_rows(path: Path, rows: list[list[str]]) -> None:
    with open(path, "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)


def edit_metrics(folder: Path, edit) -> None:
    metrics = json.loads((folder / "metrics.json").read_text())
    edit(metrics)
    (folder / "metrics.json").write_text(json.dumps(metrics))


def rejected(folder: Path, *fragments: str) -> str:
    """Check ``folder``: exit 1, no traceback, and each fragment in the report."""
    code, out, err = cli("check", folder)
    assert code == 1, out + err
    assert err == "" and "Traceback" not in out
    for fragment in fragments:
        assert fragment in out, out
    return out


def test_the_untouched_template_passes(tiny):
    assert cli("check", tiny)[:2] == (0, f"OK {tiny}: no violations\n")


# -- the reported broken folders ---------------------------------------------------


def test_a_pickup_job_completed_without_a_visit_to_the_pickup(tiny):
    # A never stands on B's start cell; make it J1's pickup.
    edit_metrics(tiny, lambda m: m["scenario"]["tasks"][0].update(pickup=[2, 5]))
    rejected(tiny, "events.csv:", "task J1 completed by A without a visit to its pickup 2,5")


def test_a_pickup_added_where_the_agv_stood_when_assigned(tiny):
    # B starts on [2, 5]: as a pickup it is visited at once, and the bounds do not change,
    # but the dispatcher's distance to the first stop does.
    edit_metrics(tiny, lambda m: m["scenario"]["tasks"][1].update(pickup=[2, 5]))
    rejected(tiny, "task J2 assigned with distance=2.000000, but its first stop 2,5 is 0.000000")


@pytest.mark.parametrize("t", [101.0, 1e7, 1e300])
def test_moves_after_simulation_until(tiny, t):
    rows = read_rows(tiny / "moves.csv")
    rows.append(["A", "", "2", "0", "2", "1", repr(t), repr(t * 2)])
    write_rows(tiny / "moves.csv", rows)
    rejected(tiny, f"moves.csv:{len(rows)}: arrives at {t * 2:g}, after the run ended")


def test_a_job_completed_before_its_release(tiny):
    rows = read_rows(tiny / "events.csv")
    k = next(i for i, r in enumerate(rows) if r[2:4] == ["J1", "completed"])
    rows[k][0] = "0.500000"
    write_rows(tiny / "events.csv", rows)
    rejected(tiny, f"events.csv:{k + 1}: task J1 completed at 0.5, before its release at 1")


def test_a_job_whose_release_is_moved_after_its_completion(tiny):
    edit_metrics(tiny, lambda m: m["scenario"]["tasks"][0].update(release=50.0))
    rejected(tiny, "task J1 released at 1, but its release is at 50")


@pytest.mark.parametrize(
    "key", ["makespan", "total_distance", "tasks_completed", "conflicts", "end_time"]
)
def test_an_edited_figure_of_metrics_json(tiny, key):
    edit_metrics(tiny, lambda m: m.update({key: m[key] + 1}))
    rejected(tiny, f"metrics.json: {key}")


def test_scenario_tasks_emptied_while_completions_remain(tiny):
    edit_metrics(tiny, lambda m: m["scenario"].update(tasks=[]))
    rejected(
        tiny,
        "task J1 is not a task of the scenario",
        "metrics.json: tasks_total: 2 in the file, 0 recomputed from the trace",
    )


def test_a_completed_task_with_no_agv(tiny):
    edit_metrics(tiny, lambda m: m["tasks"]["J1"].update(agv=None))
    rejected(tiny, 'metrics.json: tasks.J1.agv: null in the file, "A" recomputed from the trace')


def test_a_deleted_or_edited_deadlocks_csv(templates, tmp_path):
    crossing = unpack(templates["crossing"], tmp_path / "c")
    text = (crossing / "deadlocks.csv").read_text()
    (crossing / "deadlocks.csv").write_text(text.replace("cyclic", "swap"))
    rejected(crossing, "deadlocks.csv:2: '3.000000,swap,")
    (crossing / "deadlocks.csv").unlink()
    rejected(crossing, "deadlocks.csv: missing, but workshop-sim.json lists it")


def test_an_agv_listed_twice(tiny):
    edit_metrics(tiny, lambda m: m["scenario"]["agvs"].append(m["scenario"]["agvs"][0]))
    rejected(tiny, "metrics.json: scenario.agvs.2.id: duplicate AGV id 'A'")


# -- the reported untouched folders: out of range now, refused before running ---------


@pytest.mark.parametrize(
    ("key", "value"),
    [("agvs.0.speed", v) for v in ("1e300", "1e7", "1.4e-6", "3e-7", "1e-300")]
    + [("map.cell_size", v) for v in ("1e-7", "1e-320")],
)
def test_meaningless_magnitudes_are_refused_by_validate_and_run(tmp_path, key, value):
    (tmp_path / "tiny.yaml").write_text(TINY)
    for argv in (["validate"], ["run", "--no-plots", "--out", tmp_path / "o"]):
        code, out, err = cli(argv[0], tmp_path / "tiny.yaml", "--set", f"{key}={value}", *argv[1:])
        assert code == 2 and out == ""
        line = err.strip()
        assert "\n" not in line and f": {key}: " in line and "a documented limit" in line, line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "sets",
    [
        ["agvs.0.speed=0.001", "map.cell_size=100", "simulation.until=1e7"],
        ["agvs.0.speed=1000", "agvs.1.speed=999.9999999", "map.cell_size=0.01"],
        ["agvs.0.speed=0.0013999999", "map.cell_size=0.123456789", "tasks.0.release=1.0000001"],
    ],
)
def test_extreme_but_valid_magnitudes_run_and_pass_check(tmp_path, sets):
    (tmp_path / "tiny.yaml").write_text(TINY)
    overrides = [a for s in sets for a in ("--set", s)]
    code, _out, err = cli(
        "run", tmp_path / "tiny.yaml", *overrides, "--no-plots", "--out", tmp_path / "o"
    )
    assert code == 0, err
    assert cli("check", tmp_path / "o")[:2] == (0, f"OK {tmp_path / 'o'}: no violations\n")


# -- property: whatever passes validate, run then check passes -----------------------

MAGNITUDE = st.one_of(st.sampled_from([0.001, 0.0014, 1.0, 1000.0]), st.floats(0.001, 1000.0))
CELL_SIZE = st.one_of(st.sampled_from([0.01, 0.0123456789, 1.0, 100.0]), st.floats(0.01, 100.0))


@st.composite
def scenarios(draw) -> str:
    """A small scenario as YAML text, with magnitudes anywhere in their documented ranges."""
    rows, cols = draw(st.integers(2, 4)), draw(st.integers(2, 5))
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    blocked = set(draw(st.lists(st.sampled_from(cells), max_size=2)))
    free = [c for c in cells if c not in blocked]
    n_agvs = draw(st.integers(1, min(3, len(free))))
    starts = draw(st.permutations(free))[:n_agvs]
    speeds = [draw(MAGNITUDE) for _ in starts]
    cell_size = draw(CELL_SIZE)
    step = cell_size / min(speeds)  # the slowest straight step, in T
    agvs = [
        {"id": f"A{k}", "start": list(s), "speed": v}
        for k, (s, v) in enumerate(zip(starts, speeds, strict=True))
    ]
    tasks = []
    for j in range(draw(st.integers(0, 3))):
        task = {
            "id": f"J{j}",
            "dropoff": list(draw(st.sampled_from(free))),
            "release": draw(st.floats(0, 5)) * step,
            "priority": draw(st.integers(0, 2)),
        }
        if draw(st.booleans()):
            task["pickup"] = list(draw(st.sampled_from(free)))
        if draw(st.booleans()):
            task["agv"] = draw(st.sampled_from(agvs))["id"]
        tasks.append(task)
    grid = "\n".join(
        "".join("#" if (r, c) in blocked else "." for c in range(cols)) for r in range(rows)
    )
    doc = {
        "name": "random",
        "seed": draw(st.integers(0, 2**16)),
        "map": {
            "grid": grid,
            "cell_size": cell_size,
            "connectivity": draw(st.sampled_from([4, 8])),
        },
        "agvs": agvs,
        "tasks": tasks,
        "coordination": {
            "policy": draw(st.sampled_from(["none", "load-balancing", "reservation", "pibt"]))
        },
        "simulation": {
            "until": min(1e7, 400 * step),
            "replan_after": 3 * step,
            "backoff_delay": step,
        },
    }
    return json.dumps(doc)


@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(scenarios())
def test_every_valid_scenario_runs_to_a_folder_that_passes_check(tmp_path_factory, text):
    try:
        scenario = load_scenario_text(text, "random.yaml")
    except UserError:
        assume(False)
    out = tmp_path_factory.mktemp("run") / "r"
    run_scenario(scenario, out, plots=False)
    assert check_results_dir(out) == []


# -- property: every single tampering of a listed field is caught ----------------------

DELTAS = st.sampled_from([-1.0, -0.25, -1e-5, 1e-5, 0.25, 1.0, 1e6])

#: Events whose every field takes part in a rule or a figure.
COUNTED = (
    "released",
    "assigned",
    "completed",
    "wait_start",
    "wait_end",
    "replanned",
    "deadlock",
    "yielded",
)


def _pick(draw, rows: list[list[str]], when=lambda r: True) -> int:
    choices = [i for i, r in enumerate(rows) if i > 0 and when(r)]
    assume(choices)
    return draw(st.sampled_from(choices))


def _delete_or_duplicate(rows: list[list[str]], k: int, how: str) -> None:
    if how == "delete":
        del rows[k]
    else:
        rows.insert(k, list(rows[k]))


def tamper_moves(draw, folder: Path, metrics: dict) -> str:
    rows = read_rows(folder / "moves.csv")
    k = _pick(draw, rows)
    how = draw(st.sampled_from(["time", "cell", "agv", "task", "delete", "duplicate"]))
    agvs = [a["id"] for a in metrics["scenario"]["agvs"]]
    tasks = [t["id"] for t in metrics["scenario"]["tasks"]]
    if how == "time":
        col = draw(st.sampled_from([6, 7]))
        rows[k][col] = f"{float(rows[k][col]) + draw(DELTAS):.6f}"
    elif how == "cell":
        col = draw(st.sampled_from([2, 3, 4, 5]))
        rows[k][col] = str(int(rows[k][col]) + draw(st.sampled_from([-1, 1])))
    elif how == "agv":
        rows[k][0] = draw(st.sampled_from([a for a in agvs if a != rows[k][0]]))
    elif how == "task":
        rows[k][1] = draw(st.sampled_from([t for t in [*tasks, ""] if t != rows[k][1]]))
    else:
        _delete_or_duplicate(rows, k, how)
    write_rows(folder / "moves.csv", rows)
    return f"moves.csv row {k}: {how}"


def tamper_events(draw, folder: Path, metrics: dict) -> str:
    rows = read_rows(folder / "events.csv")
    how = draw(st.sampled_from(["time", "agv", "kind", "delete", "duplicate"]))
    agvs = [a["id"] for a in metrics["scenario"]["agvs"]]
    if how == "time":
        k = _pick(draw, rows, lambda r: r[3] in ("released", "assigned", "completed"))
        rows[k][0] = f"{float(rows[k][0]) + draw(DELTAS):.6f}"
    elif how == "agv":
        k = _pick(draw, rows, lambda r: r[3] in ("assigned", "completed"))
        rows[k][1] = draw(st.sampled_from([a for a in agvs if a != rows[k][1]]))
    elif how == "kind":
        k = _pick(draw, rows, lambda r: r[3] in COUNTED)
        rows[k][3] = draw(st.sampled_from([e for e in COUNTED if e != rows[k][3]]))
    else:
        k = _pick(draw, rows, lambda r: r[3] in COUNTED)
        _delete_or_duplicate(rows, k, how)
    write_rows(folder / "events.csv", rows)
    return f"events.csv row {k}: {how}"


def _leaves(obj, path=()):
    if isinstance(obj, dict):
        for key, value in obj.items():
            yield from _leaves(value, (*path, key))
    else:
        yield path, obj


def tamper_figure(draw, folder: Path, metrics: dict) -> str:
    leaves = [(p, v) for p, v in _leaves(metrics) if p[0] not in ("scenario",)]
    path, value = draw(st.sampled_from(leaves))
    # Each edit keeps the file's shape (counts stay counts, cells stay cells): not exit 2.
    if isinstance(value, bool) or value is None:
        new = 0.5
    elif isinstance(value, int):
        new = value + draw(st.sampled_from([1, 2, 100]))
    elif isinstance(value, float):
        new = value + abs(draw(DELTAS))
    elif isinstance(value, str):
        new = value + "x"
    elif value and isinstance(value[0], int):  # a final cell
        new = [value[0], value[1] + 1]
    else:  # the unfinished tasks
        new = [*value, "J9"]
    target = metrics
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = new
    (folder / "metrics.json").write_text(json.dumps(metrics))
    return f"metrics.json {'.'.join(path)}: {value!r} -> {new!r}"


def _moving_agvs(folder: Path) -> list[str]:
    return sorted({r[0] for r in read_rows(folder / "moves.csv")[1:]})


def tamper_scenario(draw, folder: Path, metrics: dict) -> str:
    s = metrics["scenario"]
    rows = read_rows(folder / "moves.csv")[1:]
    starts = {tuple(a["start"]) for a in s["agvs"]}
    visited = sorted({(int(r[4]), int(r[5])) for r in rows} | starts)
    grid = s["map"]["grid"].split("\n")
    free = [[r, c] for r, line in enumerate(grid) for c, ch in enumerate(line) if ch == "."]
    moving = [k for k, a in enumerate(s["agvs"]) if a["id"] in _moving_agvs(folder)]
    how = draw(
        st.sampled_from(
            [
                "start",
                "speed",
                "dropoff",
                "pickup",
                "release",
                "cell_size",
                "connectivity",
                "seed",
                "drop_task",
                "drop_agv",
                "twin_agv",
                "block",
                "until",
            ]
        )
    )
    if how == "start":
        a = s["agvs"][draw(st.sampled_from(moving))]
        a["start"] = draw(st.sampled_from([c for c in free if c != a["start"]]))
    elif how == "speed":
        a = s["agvs"][draw(st.sampled_from(moving))]
        a["speed"] = a["speed"] * draw(st.sampled_from([0.5, 2.0]))
    elif how == "dropoff":
        t = draw(st.sampled_from(s["tasks"]))
        t["dropoff"] = draw(st.sampled_from([c for c in free if c != t["dropoff"]]))
    elif how == "pickup":
        t = draw(st.sampled_from(s["tasks"]))
        unvisited = [c for c in free if tuple(c) not in visited]
        assume(t["pickup"] is not None or unvisited)
        t["pickup"] = None if t["pickup"] is not None else draw(st.sampled_from(unvisited))
    elif how == "release":
        t = draw(st.sampled_from(s["tasks"]))
        t["release"] += draw(st.sampled_from([0.5, 3.0]))
    elif how == "cell_size":
        s["map"]["cell_size"] *= 2
    elif how == "connectivity":
        assume(s["map"]["connectivity"] == 8)
        assume(any(r[2] != r[4] and r[3] != r[5] for r in rows))
        s["map"]["connectivity"] = 4
    elif how == "seed":
        key = draw(st.sampled_from(["top", "scenario"]))
        (metrics if key == "top" else s)["seed"] += 1
    elif how == "drop_task":
        del s["tasks"][draw(st.integers(0, len(s["tasks"]) - 1))]
    elif how == "drop_agv":
        del s["agvs"][draw(st.sampled_from(moving))]
    elif how == "twin_agv":
        s["agvs"].append(dict(draw(st.sampled_from(s["agvs"]))))
    elif how == "block":
        r, c = draw(st.sampled_from(sorted({(int(x[4]), int(x[5])) for x in rows})))
        grid[r] = grid[r][:c] + "@" + grid[r][c + 1 :]
        s["map"]["grid"] = "\n".join(grid)
    else:
        s["simulation"]["until"] = metrics["end_time"] / 2
    (folder / "metrics.json").write_text(json.dumps(metrics))
    return f"scenario {how}"


def tamper_deadlocks(draw, folder: Path, metrics: dict) -> str:
    rows = read_rows(folder / "deadlocks.csv")
    k = _pick(draw, rows)
    how = draw(st.sampled_from(["field", "delete", "duplicate"]))
    if how == "field":
        col = draw(st.integers(0, len(rows[k]) - 1))
        rows[k][col] += "x"
    else:
        _delete_or_duplicate(rows, k, how)
    write_rows(folder / "deadlocks.csv", rows)
    return f"deadlocks.csv row {k}: {how}"


TAMPERINGS = {
    "deadlocks": tamper_deadlocks,
    "moves": tamper_moves,
    "events": tamper_events,
    "figure": tamper_figure,
    "scenario": tamper_scenario,
}


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["tiny", "crossing"]), st.sampled_from(sorted(TAMPERINGS)), st.data())
def test_every_single_tampering_is_a_violation(templates, tmp_path_factory, which, kind, data):
    folder = unpack(templates[which], tmp_path_factory.getbasetemp() / "tampered" / "r")
    metrics = json.loads((folder / "metrics.json").read_text())
    what = TAMPERINGS[kind](data.draw, folder, metrics)
    try:
        problems = check_results_dir(folder)
    except UserError as exc:  # malformed (exit 2) is a rejection too, but not the one wanted
        raise AssertionError(f"{which}, {what}: input error {exc}") from None
    assert problems, f"{which}, {what}: accepted"


# -- files that are not what they seem are input errors, read no further ----------------


@pytest.mark.parametrize("name", ["moves.csv", "events.csv", "metrics.json"])
@pytest.mark.parametrize("kind", ["device", "fifo", "folder"])
def test_a_results_file_that_is_not_a_regular_file_is_refused(tiny, name, kind):
    import os

    path = tiny / name
    path.unlink()
    if kind == "device":
        path.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        path.mkdir()
    code, out, err = cli("check", tiny)
    assert (code, out) == (2, "")
    assert err.strip().startswith(f"{path}: ") and "\n" not in err.strip()
    assert ("is a folder" if kind == "folder" else "not a regular file") in err


def test_an_unreadable_event_detail_is_a_violation_not_a_traceback(tiny):
    rows = read_rows(tiny / "events.csv")
    rows.append(["7.000000", "A", "J1", "planned_wait", "cell=2,0 until=soon"])
    write_rows(tiny / "events.csv", rows)
    rejected(tiny, "its figures cannot be recomputed from the trace")


def test_an_unknown_key_in_metrics_json_is_a_violation(tiny):
    edit_metrics(tiny, lambda m: m.update(speedup=2.0))
    rejected(tiny, "metrics.json: speedup: not a figure that the trace gives")
