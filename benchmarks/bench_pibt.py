"""PIBT as a lifelong policy at scale, beside ``reservation``, on the 4-connected warehouse.

Each run is ``bench_scale.py``'s: ``bench_sim.fleet_scenario(agvs, jobs, seed,
connectivity=4)`` (``tests/data/warehouse-10-20-10-2-1.map`` without diagonal moves, random
starts, pickup-and-dropoff jobs in waves of one per AGV every 20 T) under one policy, in a
child process with a CPU cap (``--cpu-cap`` seconds), a memory cap and a wall-clock limit, its
trace checked.  The policies by default: ``pibt+highways`` (``coordination.pibt.weights:
highways``), ``pibt`` (shortest routes) and ``reservation``.

Printed: ``bench_scale.py``'s table, then per policy and fleet the median over the seeds of
the jobs done, the makespan, the throughput (jobs done per 1,000 T of makespan) and the CPU
seconds of the simulation (the child's own process time, so the load of a shared machine
does not inflate it), with how many runs hit a cap.

Run from the repository root::

    python benchmarks/bench_pibt.py                                   # 200 400 1000, seeds 1-3
    python benchmarks/bench_pibt.py --fleets 1000 --policies pibt+highways
    python benchmarks/bench_pibt.py --fleets 200 --seeds 1 --policies reservation --cpu-cap 300
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from bench_scale import HEADER, row, run_capped

FLEETS = (200, 400, 1000)
SEEDS = (1, 2, 3)
POLICIES = ("pibt+highways", "pibt", "reservation")


def throughput(r: dict) -> float | None:
    """Jobs done per 1,000 T of makespan (None for a run that hit a cap).

    Examples
    --------
    >>> throughput({"status": "ok", "completed": 5000, "makespan": 1600.0})
    3125.0
    >>> throughput({"status": "CPU cap 120 s"}) is None
    True
    """
    if r.get("status") != "ok" or not r.get("makespan"):
        return None
    return 1000.0 * r["completed"] / r["makespan"]


def _median(values: list[float | None], spec: str) -> str:
    known = [v for v in values if v is not None]
    return format(statistics.median(known), spec) if known else "–"


def summary(results: list[dict]) -> list[str]:
    """The median over the seeds per policy and fleet, as a table's lines."""
    lines = [
        "| policy | AGVs | runs | capped | jobs done | makespan T | jobs per 1000 T | CPU s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    keys = sorted({(r["policy"], r["agvs"]) for r in results}, key=lambda k: (k[0], k[1]))
    for policy, agvs in keys:
        runs = [r for r in results if (r["policy"], r["agvs"]) == (policy, agvs)]
        ok = [r for r in runs if r["status"] == "ok"]
        done = (
            f"{statistics.median_low([r['completed'] for r in ok])}/{ok[0]['total']}" if ok else "–"
        )
        lines.append(
            f"| {policy} | {agvs} | {len(runs)} | {len(runs) - len(ok)} | "
            f"{done} | "
            f"{_median([r.get('makespan') for r in ok], '.1f')} | "
            f"{_median([throughput(r) for r in runs], '.1f')} | "
            f"{_median([r.get('cpu_s') for r in ok], '.1f')} |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fleets", type=int, nargs="+", default=list(FLEETS))
    parser.add_argument("--jobs", type=int, default=5)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    parser.add_argument("--policies", nargs="+", default=list(POLICIES))
    parser.add_argument(
        "--cpu-cap", type=float, default=300.0, help="CPU seconds per run (default 300)"
    )
    args = parser.parse_args()
    print(HEADER, flush=True)
    results = []
    for agvs in args.fleets:
        for policy in args.policies:
            for seed in args.seeds:
                r = run_capped(policy, agvs, args.jobs, seed, args.cpu_cap, connectivity=4)
                results.append(r)
                print(row(r), flush=True)
    print()
    print("\n".join(summary(results)))


if __name__ == "__main__":
    main()
