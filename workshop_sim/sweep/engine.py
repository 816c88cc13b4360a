"""Running a sweep: submit the runs, record each as it finishes, summarise at the end.

The loop keeps at most a few runs per worker in flight, records every
finished run at once in ``results.csv`` (a run that raised gets
``status=error`` and its message, and the sweep goes on), and on Ctrl-C or
SIGTERM cancels what has not started, stops the workers and returns what it
finished; ``--resume`` then runs only the rest.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, wait
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from workshop_sim import __version__
from workshop_sim.errors import UserError
from workshop_sim.results import write_json
from workshop_sim.sweep.design import Run, Sweep
from workshop_sim.sweep.executors import open_executor, stop_processes
from workshop_sim.sweep.results_file import FILE_NAME, ResultsFile, fixed_columns, run_row
from workshop_sim.sweep.summary import draw_sweep, knees, summarise, write_summary
from workshop_sim.sweep.worker import run_scenario_dict

#: Runs kept in flight per worker: enough to keep workers busy, few enough to stop quickly.
IN_FLIGHT_PER_WORKER = 2

#: The files a sweep writes into its folder (it touches nothing else there).
OUTPUTS = (FILE_NAME, "summary.csv", "sweep.png", "run.json")

RunFunction = Callable[[dict[str, Any], int], dict[str, Any]]


class Stopped(KeyboardInterrupt):
    """SIGTERM, turned into an interrupt so that the sweep stops the same way as on Ctrl-C."""


@dataclass
class SweepOutcome:
    """What a sweep did: counts, the knee per line, whether it was interrupted."""

    out_dir: Path
    total: int
    done_before: int
    ran: int = 0
    errors: int = 0
    interrupted: str | None = None
    knees: dict[str, Any] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def finished(self) -> int:
        return self.done_before + self.ran


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Stopped` (main thread only)."""

    def handler(signum: int, frame: object) -> None:
        raise Stopped("SIGTERM")

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _prepare(out_dir: Path, sweep: Sweep, resume: bool) -> ResultsFile:
    path = out_dir / FILE_NAME
    if resume:
        if not path.is_file():
            raise UserError(f"--resume: {path} not found; run the sweep without --resume first")
        return ResultsFile.resume(path, sweep)
    present = [name for name in OUTPUTS if (out_dir / name).exists()]
    if present:
        raise UserError(
            f"--out: {out_dir} already holds {', '.join(present)}; "
            "add --resume to continue that sweep, or choose another folder"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    return ResultsFile.create(path, sweep)


def _progress(total: int, initial: int, enabled: bool | None):
    from tqdm import tqdm

    show = sys.stderr.isatty() if enabled is None else enabled
    return tqdm(total=total, initial=initial, unit="run", disable=not show, file=sys.stderr)


def run_sweep(
    sweep: Sweep,
    out_dir: str | Path,
    jobs: int | None = None,
    dask: bool = False,
    scheduler: str | None = None,
    resume: bool = False,
    plot: str = "throughput",
    run_function: RunFunction = run_scenario_dict,
    progress: bool | None = None,
) -> SweepOutcome:
    """Run every run of ``sweep`` not yet in ``out_dir/results.csv``, then summarise.

    Parameters
    ----------
    sweep : Sweep
        From :func:`workshop_sim.sweep.design.load_sweep`.
    out_dir : path
        Results folder: ``results.csv``, ``summary.csv``, ``sweep.png``, ``run.json``.
    jobs : int, optional
        Worker processes (or LocalCluster workers with ``dask``); default: the cores.
    dask, scheduler
        Run on a Dask LocalCluster, or on the cluster at ``scheduler``.
    resume : bool
        Continue the sweep in ``out_dir``, running only the runs it lacks.
    plot : str
        The metric drawn in ``sweep.png``.
    run_function : callable
        ``(scenario dict, seed) -> metrics``, top-level and picklable.
    progress : bool, optional
        Show a progress bar; default: when standard error is a terminal.
    """
    out_dir = Path(out_dir)
    results = _prepare(out_dir, sweep, resume)
    done = results.finished
    todo: list[Run] = [r for r in sweep.runs if r.run_id not in done]
    outcome = SweepOutcome(out_dir, len(sweep.runs), len(done))
    started = time.time()
    t0 = time.perf_counter()
    bar = _progress(len(sweep.runs), len(done), progress)
    try:
        with sigterm_as_interrupt(), open_executor(jobs, dask, scheduler) as (executor, info):
            outcome.info = info.as_dict()
            try:
                _drive(sweep, todo, executor, info.workers, run_function, results, outcome, bar)
            except KeyboardInterrupt as exc:
                outcome.interrupted = "SIGTERM" if isinstance(exc, Stopped) else "SIGINT"
                stop_processes(executor)
    except KeyboardInterrupt as exc:  # while the executor was starting or stopping
        outcome.interrupted = outcome.interrupted or (
            "SIGTERM" if isinstance(exc, Stopped) else "SIGINT"
        )
    finally:
        bar.close()
    elapsed = time.perf_counter() - t0
    if outcome.interrupted is None:
        results.finish()
    _write_reports(sweep, results, outcome, plot, started, elapsed)
    return outcome


def _drive(
    sweep: Sweep,
    todo: list[Run],
    executor: Any,
    workers: int,
    run_function: RunFunction,
    results: ResultsFile,
    outcome: SweepOutcome,
    bar: Any,
) -> None:
    queue = iter(todo)
    pending: dict[Future, Run] = {}
    limit = max(1, workers) * IN_FLIGHT_PER_WORKER
    try:
        while True:
            for run in queue:
                pending[executor.submit(run_function, *sweep.task(run))] = run
                if len(pending) >= limit:
                    break
            if not pending:
                return
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=lambda f: pending[f].run_id):
                run = pending.pop(future)
                exc = future.exception()
                if exc is None:
                    row = run_row(sweep, run, future.result())
                else:  # recorded, as desmod does, and the sweep goes on
                    row = run_row(sweep, run, None, f"{type(exc).__name__}: {exc}")
                    outcome.errors += 1
                results.add(row)
                outcome.ran += 1
                bar.update(1)
    finally:
        for future in pending:
            future.cancel()


def _write_reports(
    sweep: Sweep,
    results: ResultsFile,
    outcome: SweepOutcome,
    plot: str,
    started: float,
    elapsed: float,
) -> None:
    metrics = results.columns[len(fixed_columns(sweep)) :]
    summary = summarise(sweep, results.rows, metrics)
    out = outcome.out_dir
    complete = outcome.interrupted is None and outcome.finished == outcome.total
    if complete:
        write_summary(out / "summary.csv", summary)
        outcome.knees = knees(sweep, summary)
        if f"{plot}_mean" in (summary[0] if summary else {}):
            fig = draw_sweep(sweep, summary, plot)
            tmp = out / ".sweep.png.tmp"
            fig.savefig(tmp, dpi=110, format="png")
            tmp.replace(out / "sweep.png")
    info = {
        "version": __version__,
        **outcome.info,
        "status": "complete" if complete else f"interrupted ({outcome.interrupted})",
        "runs_total": outcome.total,
        "runs_finished": outcome.finished,
        "runs_this_session": outcome.ran,
        "errors_this_session": outcome.errors,
        "errors_total": sum(r["status"] == "error" for r in results.rows),
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(started)),
        "wall_time_s": round(elapsed, 3),
        "plot_metric": plot,
        "knee": outcome.knees,
        "note": sweep.note,
        "sweep": sweep.settings(),
        "scenarios": list(sweep.documents),
    }
    tmp = out / ".run.json.tmp"
    write_json(tmp, info)
    tmp.replace(out / "run.json")
