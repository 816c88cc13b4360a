"""Speed-up of ``workshop-sim sweep`` from 1 to 2 workers on the same 40-run sweep.

Runs ``benchmarks/sizing_40.sweep.yaml`` (the sizing workshop, 2 policies x 4
fleet sizes x 5 replications) alternately with 1 and 2 workers, ``--rounds``
times each, in this process, and reports the wall-clock time of each sweep,
the ratio of the medians, the machine's cores and its load average before
and after (other processes share the machine: read the ratio with the load).
It also checks that both give the same ``results.csv``, and measures the CPU
time the workers spend in the run function with 1 and 2 workers (a process
pool mapping a timed wrapper): equal sums mean the runs parallelise without
overhead, whatever share of the cores the machine gives this process.

On a machine shared with other users the kernel's autogroup scheduling
(``/proc/sys/kernel/sched_autogroup_enabled``) gives each terminal and its children an equal
share of the cores, however many processes it runs: while the cores are
saturated by others, a second worker cannot make a sweep faster.

Run from the repository root::

    python benchmarks/bench_sweep.py --rounds 3 [--dask]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from workshop_sim.sweep.design import load_sweep
from workshop_sim.sweep.engine import run_sweep
from workshop_sim.sweep.worker import run_scenario_dict

SWEEP = Path(__file__).parent / "sizing_40.sweep.yaml"


def timed(sweep, out: Path, jobs: int, dask: bool) -> float:
    t0 = time.perf_counter()
    run_sweep(sweep, out, jobs=jobs, dask=dask, progress=False)
    return time.perf_counter() - t0


def timed_run(scenario: dict, seed: int) -> tuple[float, float]:
    """Wall and CPU seconds of one run, measured in the worker."""
    cpu, wall = time.process_time(), time.perf_counter()
    run_scenario_dict(scenario, seed)
    return time.perf_counter() - wall, time.process_time() - cpu


def worker_cpu(sweep, jobs: int) -> dict[str, float]:
    """Sweep wall time and the workers' summed wall and CPU time in the run function."""
    context = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(jobs, mp_context=context) as pool:
        t0 = time.perf_counter()
        times = list(pool.map(timed_run, *zip(*(sweep.task(r) for r in sweep.runs), strict=True)))
        wall = time.perf_counter() - t0
    return {
        "wall_s": round(wall, 2),
        "worker_wall_sum_s": round(sum(t[0] for t in times), 2),
        "worker_cpu_sum_s": round(sum(t[1] for t in times), 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--dask", action="store_true", help="LocalCluster instead of processes")
    args = parser.parse_args()
    sweep = load_sweep(SWEEP)
    times: dict[int, list[float]] = {1: [], 2: []}
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for jobs in (1, 2):
                out = Path(tmp) / f"j{jobs}-{r}"
                times[jobs].append(timed(sweep, out, jobs, args.dask))
        same = (Path(tmp) / "j1-0" / "results.csv").read_bytes() == (
            Path(tmp) / "j2-0" / "results.csv"
        ).read_bytes()
    cpu = {f"{jobs}_workers": worker_cpu(sweep, jobs) for jobs in (1, 2)}
    load_after = os.getloadavg()
    m1, m2 = statistics.median(times[1]), statistics.median(times[2])
    print(
        json.dumps(
            {
                "runs": len(sweep.runs),
                "executor": "dask.distributed" if args.dask else "processes",
                "cores": os.cpu_count(),
                "load_average_before": [round(x, 2) for x in load_before],
                "load_average_after": [round(x, 2) for x in load_after],
                "wall_s_1_worker": [round(t, 2) for t in times[1]],
                "wall_s_2_workers": [round(t, 2) for t in times[2]],
                "speed_up_median": round(m1 / m2, 3),
                "identical_results": same,
                "run_function_time": cpu,
                "sched_autogroup": _autogroup(),
            },
            indent=2,
        )
    )


def _autogroup() -> str:
    try:
        return Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip()
    except OSError:
        return "unknown"


if __name__ == "__main__":
    main()
