"""Benchmark of the ACO planner family on random 20x20 maps with 30% obstacles.

Reports, for each variant with the paper's parameters (50 ants, 140 iterations):

* the route length over the A* optimum (median, share of maps where the
  optimum was found, maps where no ant ever arrived);
* the time of one run (median wall-clock and CPU seconds);
* for the double-step variants, one row per ``--step-guards`` setting
  (``paper`` is the literal Algorithm 1, the default ``reinforced`` the product's);
* the speed-up over the per-ant-loop reference in ``reference_aco.py``, run
  side by side in this process on the same maps (median of per-map CPU-time
  ratios; CPU time because other processes may share the machine).

Start and goal are the paper's (x, y) = (3, 18) and (17, 3) (1-based, x = column),
i.e. cells (17, 2) and (2, 16), kept free; maps on which they are not connected
are skipped and replaced by the next seed.

Run from the repository root::

    python benchmarks/bench_aco.py --maps 20 --reference-maps 5
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from reference_aco import reference_colony

from workshop_sim.core.grid import random_grid
from workshop_sim.core.seeding import derive_rng
from workshop_sim.planning import plan
from workshop_sim.planning.aco import VARIANTS

START, GOAL = (17, 2), (2, 16)
TOL = 1e-9


def benchmark_maps(count: int, seed: int, size: int = 20, density: float = 0.3):
    """``count`` connected random maps as ``(map number, graph, optimal length)``."""
    maps, m = [], 0
    while len(maps) < count:
        grid = random_grid(
            size, size, density, derive_rng(seed, "bench-map", m), keep_free=[START, GOAL]
        )
        graph = grid.to_graph()
        optimum = plan(graph, START, GOAL, "astar")
        if optimum.success:
            maps.append((m, graph, optimum.length))
        m += 1
    return maps


def timed(fn, *args, **kwargs):
    wall, cpu = time.perf_counter(), time.process_time()
    result = fn(*args, **kwargs)
    return result, time.perf_counter() - wall, time.process_time() - cpu


def summarise(ratios: list[float]) -> dict[str, float]:
    finite = [r for r in ratios if r != float("inf")]
    return {
        "median_ratio": statistics.median(ratios),
        "optimal_share": sum(r <= 1 + TOL for r in ratios) / len(ratios),
        "no_route": len(ratios) - len(finite),
        "worst_finite_ratio": max(finite, default=float("inf")),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maps", type=int, default=20)
    parser.add_argument("--reference-maps", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--step-guards", default="reinforced,paper")
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    args = parser.parse_args(argv)
    variants = args.variants.split(",")
    maps = benchmark_maps(args.maps, args.seed)
    guards = args.step_guards.split(",")
    runs = [
        (name, guard)
        for name in variants
        for guard in (guards if VARIANTS[name].double_step else guards[:1])
    ]
    report: dict[str, dict] = {}
    for name, guard in runs:
        ratios, walls, cpus, speedups, ref_ratios = [], [], [], [], []
        for i, (m, graph, optimum) in enumerate(maps):
            # The same stream for every guard: the rows differ by the guard only.
            rng = derive_rng(args.seed, "bench-aco", m, name)
            r, wall, cpu = timed(plan, graph, START, GOAL, name, rng=rng, step_guard=guard)
            ratios.append(r.length / optimum)
            walls.append(wall)
            cpus.append(cpu)
            if i < args.reference_maps:
                rng = derive_rng(args.seed, "bench-aco", m, name)
                ref, _, ref_cpu = timed(
                    reference_colony, graph, START, GOAL, name, rng=rng, step_guard=guard
                )
                speedups.append(ref_cpu / cpu)
                ref_ratios.append(ref.length / optimum)
        label = f"{name} [{guard}]" if VARIANTS[name].double_step else name
        report[label] = {
            **summarise(ratios),
            "median_wall_s": statistics.median(walls),
            "median_cpu_s": statistics.median(cpus),
            "median_speedup_vs_reference": statistics.median(speedups) if speedups else None,
            "reference_median_ratio": statistics.median(ref_ratios) if ref_ratios else None,
        }
    print(f"{len(maps)} maps 20x20, 30% obstacles, start {START}, goal {GOAL}, seed {args.seed}")
    print(
        "| planner | median L/L* | optimum found | no route | worst L/L* "
        "| median wall s | median CPU s | speed-up vs per-ant loop |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, row in report.items():
        speed = row["median_speedup_vs_reference"]
        print(
            f"| {name} | {row['median_ratio']:.4f} | {row['optimal_share']:.0%} | "
            f"{row['no_route']} | {row['worst_finite_ratio']:.3f} | {row['median_wall_s']:.3f} | "
            f"{row['median_cpu_s']:.3f} | {'-' if speed is None else f'{speed:.1f}x'} |"
        )
    if args.json:
        args.json.write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
