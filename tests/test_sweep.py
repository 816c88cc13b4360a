"""``workshop-sim sweep``: checked sweep files, identical results on every executor, isolation,
clean stops and resumption."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from workshop_sim.cli import main
from workshop_sim.core.errors import UserError
from workshop_sim.sweep.design import load_sweep
from workshop_sim.sweep.engine import run_sweep
from workshop_sim.sweep.testing import FAIL_UNTIL, failing_run

SIZING = Path(__file__).parent.parent / "scenarios" / "sizing"


def sweep_file(tmp_path: Path, body: str, name: str = "w.yaml") -> Path:
    """A sweep file beside a copy of the sizing workshop."""
    (tmp_path / "workshop.yaml").write_text((SIZING / "workshop.yaml").read_text())
    path = tmp_path / name
    path.write_text("scenario: workshop.yaml\n" + body)
    return path


SMALL = """\
replications: 2
seed: 3
set:
  generated_tasks.count: 6
factors:
  coordination.policy: [none, load-balancing]
  fleet.count: [1, 2]
"""


def rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def errors_of(path: Path, capsys) -> list[str]:
    code = main(["sweep", str(path), "--out", str(path.parent / "out"), "--jobs", "1"])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err
    assert not (path.parent / "out").exists()  # nothing starts before the file is valid
    return err.splitlines()


# -- the sweep file ---------------------------------------------------------------------


def test_runs_are_the_product_replicated_with_common_seeds(tmp_path):
    sweep = load_sweep(sweep_file(tmp_path, SMALL))
    assert len(sweep.runs) == 8
    assert [r.run_id for r in sweep.runs] == list(range(8))
    assert sweep.runs[0].levels == (("coordination.policy", "none"), ("fleet.count", 1))
    assert sweep.runs[-1].levels == (("coordination.policy", "load-balancing"), ("fleet.count", 2))
    for k in (0, 1):  # replication k has the same seed in every combination
        assert len({r.seed for r in sweep.runs if r.replication == k}) == 1
    assert sweep.seeds[0] != sweep.seeds[1]
    assert sweep.random_sources == ("generated_tasks",)
    # the worker needs no file: the map travels as text
    assert "grid" in sweep.documents[0]["map"] and "seed" not in sweep.documents[0]


def test_bad_factor_values_point_into_the_sweep_file(tmp_path, capsys):
    path = sweep_file(
        tmp_path,
        "factors:\n"
        "  coordination.policy: [none, load-balancnig]\n"
        "  fleet.count: [2, 9]\n"
        "  fleet.speeed: [1]\n",
    )
    lines = errors_of(path, capsys)
    assert lines == [
        f"{path}:3:31: coordination.policy: unknown policy 'load-balancnig'; "
        "did you mean 'load-balancing'?",
        f"{path}:4:20: fleet.count: 9 AGVs need 9 home cells, but only 6 parking stations "
        "exist; give fleet.homes",
        f"{path}:5:3: fleet.speeed: unknown key 'speeed'; did you mean 'speed'?",
    ]


def test_sweep_file_schema_errors_have_file_line_col(tmp_path, capsys):
    path = sweep_file(
        tmp_path, "replications: 0\nfactors:\n  seed: [1, 2]\n  fleet.count: []\nrepeats: 2\n"
    )
    assert errors_of(path, capsys) == [
        f"{path}:2:15: replications: input should be greater than or equal to 1, got 0",
        f"{path}:5:16: factors.fleet.count: list should have at least 1 item after "
        "validation, not 0",
        f"{path}:6:1: repeats: unknown key 'repeats'; did you mean 'replications'?",
    ]
    path.write_text("scenario: missing.yaml\nfactors:\n  seed: [1, 2]\n")
    assert errors_of(path, capsys) == [
        f"{path}:3:3: factors.seed: the sweep sets the scenario seed itself; "
        "use replications and seed",
    ]
    path.write_text("scenario: missing.yaml\n")
    assert errors_of(path, capsys) == [
        f"{path}:1:11: scenario: scenario file 'missing.yaml': file not found"
    ]


def test_too_many_runs_is_refused_before_any_check(tmp_path, capsys):
    path = sweep_file(tmp_path, "replications: 5000\nfactors:\n  fleet.count: [1, 2, 3]\n")
    [line] = errors_of(path, capsys)
    assert line == f"{path}:3:1: factors: 15000 runs; a sweep has at most 10000"


def test_a_scenario_without_randomness_runs_each_combination_once(tmp_path, capsys):
    (tmp_path / "s.yaml").write_text(
        "name: s\nmap: {grid: '.....'}\nagvs: [{id: A, start: [0, 0]}]\n"
        "tasks: [{id: J, dropoff: [0, 4]}]\n"
    )
    path = tmp_path / "w.yaml"
    path.write_text("scenario: s.yaml\nreplications: 5\nfactors:\n  agvs.0.speed: [1, 2]\n")
    sweep = load_sweep(path)
    assert [r.replication for r in sweep.runs] == [0, 0]
    assert "no randomness" in sweep.note
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--jobs", "1"]) == 0
    assert "note: the scenario has no randomness" in capsys.readouterr().err
    assert [r["makespan"] for r in rows(tmp_path / "o")] == ["4.000000", "2.000000"]


# -- running ----------------------------------------------------------------------------


def test_replications_differ_and_the_same_sweep_gives_the_same_file(tmp_path):
    path = sweep_file(tmp_path, SMALL)
    run_sweep(load_sweep(path), tmp_path / "a", jobs=1)
    got = rows(tmp_path / "a")
    assert [r["status"] for r in got] == ["ok"] * 8
    first, second = got[2], got[3]  # fleet 2, policy none, replications 0 and 1
    assert first["seed"] != second["seed"]
    assert first["makespan"] != second["makespan"]
    run_sweep(load_sweep(path), tmp_path / "b", jobs=1)
    a = (tmp_path / "a" / "results.csv").read_bytes()
    assert a == (tmp_path / "b" / "results.csv").read_bytes()
    info = json.loads((tmp_path / "a" / "run.json").read_text())
    assert (info["executor"], info["workers"], info["status"]) == ("processes", 1, "complete")
    assert info["version"]


@pytest.mark.slow
def test_results_are_identical_with_1_and_2_processes_and_a_dask_local_cluster(tmp_path):
    path = sweep_file(tmp_path, SMALL)
    sweep = load_sweep(path)
    run_sweep(sweep, tmp_path / "j1", jobs=1)
    run_sweep(sweep, tmp_path / "j2", jobs=2)
    outcome = run_sweep(sweep, tmp_path / "dask", jobs=2, dask=True)
    assert (outcome.info["executor"], outcome.info["workers"]) == ("dask.distributed", 2)
    reference = (tmp_path / "j1" / "results.csv").read_bytes()
    assert (tmp_path / "j2" / "results.csv").read_bytes() == reference
    assert (tmp_path / "dask" / "results.csv").read_bytes() == reference
    summary = (tmp_path / "j1" / "summary.csv").read_text().splitlines()
    assert summary[0].startswith("coordination.policy,fleet.count,runs,errors,")
    assert "throughput_mean,throughput_ci_low,throughput_ci_high" in summary[0]
    assert len(summary) == 5
    run_info = json.loads((tmp_path / "dask" / "run.json").read_text())
    assert run_info["executor"] == "dask.distributed"


@pytest.mark.slow
def test_an_existing_scheduler_is_reached_through_its_address(tmp_path, capsys):
    from dask.distributed import LocalCluster

    path = sweep_file(
        tmp_path, "set:\n  generated_tasks.count: 4\nfactors:\n  fleet.count: [1, 2]\n"
    )
    run_sweep(load_sweep(path), tmp_path / "local", jobs=1)
    with LocalCluster(
        n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address
        assert (
            main(["sweep", str(path), "--out", str(tmp_path / "remote"), "--scheduler", address])
            == 0
        )
    info = json.loads((tmp_path / "remote" / "run.json").read_text())
    assert (info["executor"], info["workers"], info["address"]) == ("dask.distributed", 1, address)
    local = (tmp_path / "local" / "results.csv").read_bytes()
    assert (tmp_path / "remote" / "results.csv").read_bytes() == local
    capsys.readouterr()
    code = main(
        ["sweep", str(path), "--out", str(tmp_path / "x"), "--scheduler", "tcp://127.0.0.1:9"]
    )
    assert code == 2
    assert capsys.readouterr().err.startswith("--scheduler: cannot reach tcp://127.0.0.1:9")
    assert not (tmp_path / "x" / "results.csv").exists()


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    path = sweep_file(
        tmp_path,
        f"set:\n  generated_tasks.count: 4\nfactors:\n  simulation.until: [{FAIL_UNTIL}, 500]\n"
        "  fleet.count: [1, 2]\n",
    )
    outcome = run_sweep(load_sweep(path), tmp_path / "o", jobs=2, run_function=failing_run)
    assert (outcome.ran, outcome.errors) == (4, 2)
    got = rows(tmp_path / "o")
    assert [(r["simulation.until"], r["status"]) for r in got] == [
        (str(FAIL_UNTIL), "error"),
        (str(FAIL_UNTIL), "error"),
        ("500", "ok"),
        ("500", "ok"),
    ]
    assert got[0]["message"] == f"RuntimeError: injected failure (simulation.until={FAIL_UNTIL})"
    assert got[0]["makespan"] == "" and got[2]["makespan"] != ""
    summary = (tmp_path / "o" / "summary.csv").read_text().splitlines()
    assert summary[1].startswith(f"{FAIL_UNTIL},1,0,1,")


def test_an_existing_results_folder_is_never_overwritten(tmp_path, capsys):
    path = sweep_file(tmp_path, "set:\n  generated_tasks.count: 2\n")
    out = tmp_path / "o"
    out.mkdir()
    (out / "results.csv").write_text("mine\n")
    assert main(["sweep", str(path), "--out", str(out), "--jobs", "1"]) == 2
    assert "holds 'results.csv', which workshop-sim did not write" in capsys.readouterr().err
    assert (out / "results.csv").read_text() == "mine\n"
    assert main(["sweep", str(path), "--out", str(out), "--jobs", "1", "--resume"]) == 2
    assert "holds 'results.csv', which workshop-sim did not write" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["results.csv"]
    # a finished sweep folder of ours is refused without --resume (never overwritten)
    ours = tmp_path / "ours"
    assert main(["sweep", str(path), "--out", str(ours), "--jobs", "1"]) == 0
    before = (ours / "results.csv").read_bytes()
    assert main(["sweep", str(path), "--out", str(ours), "--jobs", "1"]) == 2
    assert "already holds results.csv" in capsys.readouterr().err
    assert (ours / "results.csv").read_bytes() == before
    marker = json.loads((ours / "workshop-sim.json").read_text())
    assert marker["files"] == ["results.csv", "run.json", "summary.csv", "sweep.png"]
    assert marker["state"] == "complete"


# -- stopping and resuming --------------------------------------------------------------

SLOW = """\
replications: 4
seed: 5
factors:
  fleet.count: [1, 2, 3, 4, 6]
"""


def start(path: Path, out: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parent.parent)}
    cmd = [
        sys.executable,
        "-m",
        "workshop_sim",
        "sweep",
        str(path),
        "--out",
        str(out),
        "--jobs",
        "1",
    ]
    return subprocess.Popen(
        cmd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        text=True,
    )


def wait_for_rows(out: Path, n: int, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        path = out / "results.csv"
        if path.exists() and len(path.read_text().splitlines()) > n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the sweep did not get going")


@pytest.mark.slow
def test_resume_after_a_kill_keeps_every_finished_row_and_runs_only_the_rest(tmp_path, capsys):
    path = sweep_file(tmp_path, SLOW)
    out = tmp_path / "o"
    proc = start(path, out)
    wait_for_rows(out, 3, proc)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, no chance to clean up
    proc.communicate()
    kept = (out / "results.csv").read_text().splitlines()
    finished = len(kept) - 1
    assert 3 <= finished < 20
    assert main(["sweep", str(path), "--out", str(out), "--resume", "--jobs", "2"]) == 0
    info = json.loads((out / "run.json").read_text())
    assert (info["runs_this_session"], info["runs_finished"]) == (20 - finished, 20)
    final = (out / "results.csv").read_text().splitlines()
    assert set(kept) <= set(final) and len(final) == 21
    run_sweep(load_sweep(path), tmp_path / "fresh", jobs=2)
    assert (tmp_path / "fresh" / "results.csv").read_text().splitlines() == final


@pytest.mark.slow
def test_sigterm_stops_cleanly_and_keeps_the_rows(tmp_path):
    path = sweep_file(tmp_path, SLOW)
    out = tmp_path / "o"
    proc = start(path, out)
    wait_for_rows(out, 2, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "Traceback" not in err
    assert "interrupted (SIGTERM): rerun with --resume" in err
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "interrupted (SIGTERM)"
    assert len(rows(out)) == info["runs_finished"] >= 2
    assert not (out / "summary.csv").exists()


# -- the worked example -----------------------------------------------------------------


def test_the_fleet_sizing_example_runs_and_finds_a_knee(tmp_path, capsys):
    out = tmp_path / "sizing"
    code = main(["sweep", str(SIZING / "fleet.sweep.yaml"), "--out", str(out), "--jobs", "2"])
    printed = capsys.readouterr().out
    assert code == 0
    assert "30 of 30 runs finished" in printed
    assert "knee (coordination.policy=none):" in printed
    info = json.loads((out / "run.json").read_text())
    assert set(info["knee"]) == {"coordination.policy=none", "coordination.policy=load-balancing"}
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_sweep_rejects_bad_options(capsys):
    # main returns the usage error's exit code (one line on stderr) instead of raising.
    assert main(["sweep", "x.yaml", "--jobs", "0"]) == 2
    assert main(["sweep", "x.yaml", "--scheduler", "localhost"]) == 2
    assert "expected tcp://HOST:PORT" in capsys.readouterr().err
    with pytest.raises(UserError):
        load_sweep("no/such/sweep.yaml")
