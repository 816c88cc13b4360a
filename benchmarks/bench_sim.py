"""Benchmark of the SimPy workshop: 10, 25, 50 and 100 AGVs with 10 jobs each.

Map ``tests/data/warehouse-10-20-10-2-1.map`` (63 x 161, 8-connected), planner
A*, seeded.  AGVs start on distinct random free cells of the largest connected
region; each job has a random pickup and dropoff there, and the jobs arrive in
waves of one job per AGV every 20 T, with priorities 0-2 and no fixed AGV.

For every fleet size it reports the wall and CPU time, the SimPy events
processed and their rate per CPU second, the plans made and the planner's share
of the CPU time, and the outcome (tasks completed, conflicts, deadlocks).
Growth is reported as ratios against the 10-AGV run made side by side in the
same process: the ratio of CPU times (CPU, because other processes may share the
machine), the ratio of events, and the CPU per event relative to the baseline
(1.0 means the cost grows linearly in events).  That last ratio is split into
its causes: plans per event (congestion makes AGVs re-plan more often), planner
CPU per plan, and the CPU per event of everything but the planner.

Run from the repository root::

    python benchmarks/bench_sim.py            # 10 25 50 100
    python benchmarks/bench_sim.py --fleets 10 25 --repeat 1

``--stress RUNS`` runs RUNS random small workshops (6x6 to 8x8, 15-25 %
obstacles, 3-6 AGVs, random jobs) per family instead and reports how many
complete all their jobs within 400 T and how many traces fail the collision
check::

    python benchmarks/bench_sim.py --stress 1000

Small fleets (up to 25 AGVs) are run ``--repeat`` times (default 3) and the run
with the least CPU time is kept, because a one-second baseline is easily
disturbed by other processes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import networkx as nx

from workshop_sim.analysis.check import check_trace
from workshop_sim.core.grid import Cell, GridMap, random_grid
from workshop_sim.core.seeding import derive_rng
from workshop_sim.io.movingai import read_map
from workshop_sim.run.simulation import simulate
from workshop_sim.scenario.model import AgvSpec, Scenario, SimulationSpec, TaskSpec

MAP = Path(__file__).parents[1] / "tests/data/warehouse-10-20-10-2-1.map"


def one_way_aisles(grid: GridMap) -> GridMap:
    """``grid`` (the warehouse map) with one-way aisles between its shelves.

    The shelf region is the columns with an obstacle inside the border.  Its
    aisles (rows free across the whole region) run east and west in turn, from
    the top; its cross-aisles (the one-cell gaps between shelves, the columns
    free over every shelf row) run south and north in turn, from the left.  The
    open areas on either side stay two-way, so every cell still reaches every
    other (the aisles of each direction join them).

    Examples
    --------
    >>> g = one_way_aisles(GridMap.from_text("......\\n.#.#..\\n......\\n.#.#..\\n......"))
    >>> g.to_text().splitlines()
    ['.>>>..', '.@v@..', '.<<<..', '.@v@..', '.>>>..']
    """
    rows, cols = grid.shape
    inner = [(r, c) for r in range(1, rows - 1) for c in range(1, cols - 1)]
    shelf_cols = sorted({c for r, c in inner if not grid.is_free((r, c))})
    lo, hi = shelf_cols[0], shelf_cols[-1]
    span = range(lo, hi + 1)
    aisles = [r for r in range(rows) if all(grid.is_free((r, c)) for c in span)]
    shelf_rows = [r for r in range(aisles[0], aisles[-1]) if r not in aisles]
    gaps = [c for c in span if all(grid.is_free((r, c)) for r in shelf_rows)]
    directions: dict[Cell, list[tuple[int, int]]] = {}
    for k, r in enumerate(aisles):
        for c in span:
            directions[(r, c)] = [(0, 1) if k % 2 == 0 else (0, -1)]
    for k, c in enumerate(gaps):
        for r in shelf_rows:
            directions[(r, c)] = [(1, 0) if k % 2 == 0 else (-1, 0)]
    return grid.with_directions(directions)


def fleet_scenario(
    agvs: int,
    jobs_per_agv: int = 10,
    seed: int = 1,
    one_way: bool = False,
    connectivity: int = 8,
) -> Scenario:
    """``agvs`` AGVs and ``jobs_per_agv * agvs`` pickup-and-dropoff jobs on the warehouse map;
    with ``one_way``, the same instance on its one-way layout (:func:`one_way_aisles`); with
    ``connectivity=4``, on the map without diagonal moves (the free cells drawn from are the
    largest region of that map, which on the warehouse is the same 5,699 cells)."""
    grid = read_map(MAP, connectivity=connectivity)
    free = sorted(max(nx.connected_components(grid.to_graph()), key=len))
    if one_way:
        grid = one_way_aisles(grid)
    rng = derive_rng(seed, "bench-sim", agvs)
    starts = rng.choice(len(free), size=agvs, replace=False)
    fleet = tuple(AgvSpec(f"AGV{i + 1}", free[k]) for i, k in enumerate(starts))
    jobs = agvs * jobs_per_agv
    stops = rng.choice(len(free), size=(jobs, 2))
    tasks = tuple(
        TaskSpec(
            f"J{j + 1}",
            pickup=free[stops[j, 0]],
            dropoff=free[stops[j, 1]],
            priority=int(rng.integers(0, 3)),
            release=20.0 * (j // agvs),
        )
        for j in range(jobs)
    )
    return Scenario(
        f"bench-{agvs}",
        grid,
        fleet,
        tasks,
        seed=seed,
        simulation=SimulationSpec(until=1e6, replan_after=3.0),
    )


#: Stress families: (rows, cols, obstacle density, AGVs, jobs, connectivity).
STRESS = (
    (6, 6, 0.15, 3, 4, 8),
    (6, 6, 0.20, 4, 6, 8),
    (8, 8, 0.20, 6, 10, 8),
    (6, 6, 0.25, 5, 8, 4),
)


def random_workshop(
    seed: int, rows: int, cols: int, density: float, agvs: int, jobs: int, connectivity: int
) -> Scenario | None:
    """A random small workshop (None when its largest free region is too small)."""
    rng = derive_rng(seed, "stress", rows, cols, agvs)
    grid = random_grid(rows, cols, density, rng, connectivity=connectivity)
    free = sorted(max(nx.connected_components(grid.to_graph()), key=len))
    if len(free) < agvs + 3:
        return None
    starts = rng.choice(len(free), size=agvs, replace=False)
    tasks = []
    for j in range(jobs):
        pickup = free[rng.integers(len(free))] if rng.random() < 0.5 else None
        tasks.append(
            TaskSpec(
                f"J{j}",
                dropoff=free[rng.integers(len(free))],
                pickup=pickup,
                priority=int(rng.integers(3)),
                release=float(rng.integers(0, 6)),
            )
        )
    return Scenario(
        "stress",
        grid,
        tuple(AgvSpec(f"A{i}", free[k]) for i, k in enumerate(starts)),
        tuple(tasks),
        seed=seed,
        simulation=SimulationSpec(until=400.0),
    )


def stress(runs: int) -> None:
    """Completion and collision rates of random small workshops, per family."""
    print("| map | obstacles | AGVs | jobs | connectivity | runs | all jobs done | collisions |")
    print("|---|---|---|---|---|---|---|---|")
    for family in STRESS:
        done = collisions = total = 0
        for seed in range(runs):
            scenario = random_workshop(seed, *family)
            if scenario is None:
                continue
            result = simulate(scenario)
            starts = {a.id: a.start for a in scenario.agvs}
            total += 1
            done += not result.metrics["unfinished_tasks"]
            collisions += bool(check_trace(result.moves, scenario.grid, starts))
        rows, cols, density, agvs, jobs, connectivity = family
        print(
            f"| {rows}x{cols} | {density:.0%} | {agvs} | {jobs} | {connectivity} | {total} | "
            f"{done / total:.2%} | {collisions} |"
        )


def measure(agvs: int, repeat: int = 1) -> dict:
    """One fleet size; with ``repeat`` > 1 the run with the least CPU time is kept."""
    scenario = fleet_scenario(agvs)
    result = min(
        (simulate(scenario) for _ in range(repeat)), key=lambda r: r.run_info["cpu_time_s"]
    )
    info, m = result.run_info, result.metrics
    return {
        "agvs": agvs,
        "wall_s": info["wall_time_s"],
        "cpu_s": info["cpu_time_s"],
        "events": info["simpy_events"],
        "events_per_s": info["simpy_events_per_cpu_s"],
        "plans": info["planner"]["plans"],
        "planner_s": info["planner"]["cpu_time_s"],
        "planner_share": info["planner"]["cpu_time_s"] / info["cpu_time_s"],
        "completed": f"{m['tasks_completed']}/{m['tasks_total']}",
        "makespan": m["makespan"],
        "conflicts": m["conflicts"],
        "deadlocks": m["deadlocks"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fleets", type=int, nargs="+", default=[10, 25, 50, 100])
    parser.add_argument(
        "--repeat", type=int, default=3, help="runs per fleet size up to 25 AGVs (least CPU kept)"
    )
    parser.add_argument(
        "--stress",
        type=int,
        default=0,
        metavar="RUNS",
        help="instead: RUNS random small workshops per stress family",
    )
    args = parser.parse_args()
    if args.stress:
        stress(args.stress)
        return
    rows = [measure(n, args.repeat if n <= 25 else 1) for n in args.fleets]
    base = rows[0]
    print(
        "| AGVs | jobs | wall (s) | CPU (s) | SimPy events | events per CPU s | plans | "
        "planner share of CPU | completed | makespan (T) | conflicts | deadlocks | "
        "CPU ratio | event ratio | CPU per event ratio | plans per event ratio | "
        "planner CPU per plan ratio | other CPU per event ratio |"
    )
    print("|" + "---|" * 18)

    def per(r: dict, a: str, b: str) -> float:
        return r[a] / r[b]

    for r in rows:
        r["other_s"] = r["cpu_s"] - r["planner_s"]
        cpu_ratio = r["cpu_s"] / base["cpu_s"]
        event_ratio = r["events"] / base["events"]
        print(
            f"| {r['agvs']} | {10 * r['agvs']} | {r['wall_s']:.2f} | {r['cpu_s']:.2f} | "
            f"{r['events']} | {r['events_per_s']:.0f} | {r['plans']} | "
            f"{r['planner_share']:.0%} | {r['completed']} | {r['makespan']:.1f} | "
            f"{r['conflicts']} | {r['deadlocks']} | {cpu_ratio:.2f} | {event_ratio:.2f} | "
            f"{cpu_ratio / event_ratio:.2f} | "
            f"{per(r, 'plans', 'events') / per(base, 'plans', 'events'):.2f} | "
            f"{per(r, 'planner_s', 'plans') / per(base, 'planner_s', 'plans'):.2f} | "
            f"{per(r, 'other_s', 'events') / per(base, 'other_s', 'events'):.2f} |"
        )


if __name__ == "__main__":
    main()
