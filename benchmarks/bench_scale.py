"""Scale benchmark: fleets of 25-1,000 AGVs on the warehouse map, several seeds, per policy.

Each run is ``benchmarks/bench_sim.py``'s ``fleet_scenario(agvs, jobs_per_agv, seed)``
(``tests/data/warehouse-10-20-10-2-1.map``, A*, random starts, pickup-and-dropoff jobs in
waves of one per AGV every 20 T) under one coordination policy.  Every run is its own
child process with a CPU-time limit (``--cpu-cap`` seconds, ``RLIMIT_CPU``), a memory
limit and a wall-clock limit, so the benchmark always terminates; a run that hits a limit
is reported as such, with the limit, never left out.

Reported per run, in the table: jobs completed, makespan, conflict wait and planned wait (T;
summed over AGVs), deadlocks detected and unresolved, whether the trace passes ``check`` (collisions
and the vehicle model; reservation misses, if any, are added there), simulated
moves, CPU seconds of the simulation (``run_info["cpu_time_s"]``, the child's own process
time, so other load on the machine does not inflate it) and CPU per simulated move.  Each
child first simulates a tiny workshop under the same policy, so that what a process pays
once (imports, loading the compiled loops) is not counted: it would make small fleets look
dearer per move, and the growth smaller than it is.  Then,
per run, the metres driven and the deadlocks by kind, and per policy, jobs per AGV and seed,
the growth of CPU per move from the smallest to the largest fleet.

Run from the repository root::

    python benchmarks/bench_scale.py                       # the whole matrix (docs/performance.md)
    python benchmarks/bench_scale.py --fleets 100 200 --jobs 5 --policies none load-balancing
    python benchmarks/bench_scale.py --fleets 25 --seeds 1 --cpu-cap 30
    python benchmarks/bench_scale.py --fleets 200 --jobs 5 --policies reservation --vehicle
    python benchmarks/bench_scale.py --fleets 200 --jobs 5 --policies reservation --vehicle paired
    python benchmarks/bench_scale.py --large --jobs 5 --policies reservation --cpu-cap 300

``--large`` runs the large fleets, :data:`LARGE_FLEETS` (400, 800 and 1,000 AGVs on the
map's 5,700 or so free cells: up to 18 % of them occupied), instead of ``--fleets``.

With ``--vehicle`` every AGV takes 1 T per 90 degrees of turning and every job 2 T to
load at its pickup and 2 T to unload at its dropoff (:data:`VEHICLE`, :data:`HANDLING`);
such runs are listed as ``POLICY (vehicle)``.  ``--vehicle paired`` runs each configuration
without and then with it, back to back (so that the load of a shared machine weighs on both
alike), and ends with the CPU ratio of each pair and their median.

With ``--one-way`` every instance is the same one on the warehouse's one-way layout
(``bench_sim.one_way_aisles``: aisles east and west in turn, cross-aisles south and north in
turn, the open sides two-way); such runs are listed as ``POLICY (one-way)``::

    python benchmarks/bench_scale.py --fleets 200 --jobs 5 --policies none --one-way

With ``--connectivity 4`` every instance is the same one on the warehouse without diagonal
moves (the map ``pibt`` needs); such runs are listed as ``POLICY (4-connected)``::

    python benchmarks/bench_scale.py --fleets 1000 --jobs 5 --policies pibt --connectivity 4

Policies are names for ``coordination.policy``; ``NAME+WEIGHTS`` (for example
``reservation+load-balancing``) also sets the policy's ``weights`` option; by default every
registered policy that serves the workshop.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))

#: Bytes of address space a child may use (a runaway run fails instead of swapping).
MEMORY_CAP = 3 * 2**30

#: ``--vehicle``: the turn time (T per 90 degrees) and the handling time (T) at every stop.
VEHICLE = {"turn_time": 1.0}
HANDLING = 2.0

FLEETS = (25, 50, 100, 200)
LARGE_FLEETS = (400, 800, 1000)
JOBS = (5, 10)
SEEDS = (1, 2, 3)


def default_policies() -> list[str]:
    """Every registered policy that can serve the benchmark's workshop, and each policy with a
    ``weights`` option once more on the balanced lengths (``NAME+load-balancing``)."""
    from bench_sim import fleet_scenario

    from workshop_sim.policies.registry import POLICIES

    probe = fleet_scenario(2, jobs_per_agv=1, seed=1)
    served = [e for e in POLICIES.values() if not e.problems(probe)]
    weighted = [f"{e.name}+load-balancing" for e in served if "weights" in e.option_names]
    return [e.name for e in served] + weighted


def _warm_up(coordination, connectivity: int = 8) -> None:
    """Simulate a tiny workshop under ``coordination`` on a map of ``connectivity``: the imports
    and the loading of the compiled loops (numba) happen once per process, and are no part of
    CPU per move."""
    from workshop_sim.core.grid import GridMap
    from workshop_sim.run.simulation import simulate
    from workshop_sim.scenario.model import AgvSpec, Scenario, TaskSpec

    grid = GridMap.from_text("\n".join(["......"] * 4), connectivity=connectivity)
    agvs = (AgvSpec("W1", (0, 0)), AgvSpec("W2", (3, 5)))
    tasks = (TaskSpec("J1", pickup=(0, 5), dropoff=(3, 0)), TaskSpec("J2", dropoff=(0, 2)))
    simulate(Scenario("warm-up", grid, agvs, tasks, coordination=coordination))


def with_vehicle(scenario):
    """``scenario`` with the ``--vehicle`` model: :data:`VEHICLE` and :data:`HANDLING`."""
    from workshop_sim.vehicle.durations import Duration
    from workshop_sim.vehicle.model import VehicleModel

    handling = Duration.constant(HANDLING)
    tasks = tuple(
        replace(t, pickup_handling=handling, dropoff_handling=handling) for t in scenario.tasks
    )
    return replace(scenario, vehicle=VehicleModel(**VEHICLE), tasks=tasks)


def run_one(
    policy: str,
    agvs: int,
    jobs: int,
    seed: int,
    vehicle: bool = False,
    one_way: bool = False,
    connectivity: int = 8,
) -> dict:
    """Simulate one instance in this process (after :func:`_warm_up`) and return its figures."""
    from bench_sim import fleet_scenario

    from workshop_sim.analysis.check import check_trace
    from workshop_sim.analysis.vehicle_check import vehicle_problems
    from workshop_sim.run.simulation import simulate
    from workshop_sim.scenario.model import CoordinationSpec

    scenario = fleet_scenario(
        agvs, jobs_per_agv=jobs, seed=seed, one_way=one_way, connectivity=connectivity
    )
    if vehicle:
        scenario = with_vehicle(scenario)
    name, _, weights = policy.partition("+")
    coordination = CoordinationSpec(name, options={"weights": weights} if weights else {})
    scenario = replace(scenario, coordination=coordination)
    _warm_up(coordination, connectivity)
    result = simulate(scenario)
    m, info = result.metrics, result.run_info
    starts = {a.id: a.start for a in scenario.agvs}
    # check_trace's move rule is the grid's, lanes included.
    problems = check_trace(result.moves, scenario.grid, starts)
    end = max([mv.t_arrive for mv in result.moves] + [e.t for e in result.events], default=0.0)
    problems += vehicle_problems(result.moves, result.events, scenario, end)
    moves = len(result.moves)
    return {
        "completed": m["tasks_completed"],
        "total": m["tasks_total"],
        "makespan": m["makespan"],
        "conflict_wait": m.get("conflict_wait_time", m.get("total_wait_time")),
        "planned_wait": m.get("planned_wait_time", 0.0),
        "deadlocks": m["deadlocks"],
        "unresolved": m.get("deadlocks_unresolved", info.get("deadlocks_unresolved")),
        "check": "clean" if not problems else f"{len(problems)} violations",
        "moves": moves,
        "cpu_s": info["cpu_time_s"],
        "cpu_per_move_ms": 1e3 * info["cpu_time_s"] / moves if moves else None,
        "plans": info["planner"]["plans"],
        "misses": sum(e.event == "reservation_miss" for e in result.events),
        "kinds": {k: n for k, n in m["deadlocks_by_kind"].items() if n},
        "distance": m["total_distance"],
    }


def run_capped(
    policy: str,
    agvs: int,
    jobs: int,
    seed: int,
    cpu_cap: float,
    code: Path | None = None,
    vehicle: bool = False,
    one_way: bool = False,
    connectivity: int = 8,
) -> dict:
    """:func:`run_one` in a child process under CPU, memory and wall-clock limits.

    ``code``: the root of another checkout whose benchmark and package the child
    runs instead of this one's (a baseline measured side by side); ``vehicle``:
    with the ``--vehicle`` model; ``one_way``: on the one-way layout; ``connectivity``: 4 for
    the map without diagonal moves.
    """

    def limits() -> None:
        cap = int(cpu_cap)
        resource.setrlimit(resource.RLIMIT_CPU, (cap, cap + 5))
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))

    script, env = __file__, None
    if code is not None:
        script = str(code / "benchmarks" / "bench_scale.py")
        env = {**os.environ, "PYTHONPATH": str(code)}
    cmd = [sys.executable, script, "--child", policy, str(agvs), str(jobs), str(seed)]
    if vehicle:
        cmd.append("--vehicle")
    if one_way:
        cmd.append("--one-way")
    if connectivity != 8:
        cmd += ["--connectivity", str(connectivity)]
    label = f"{policy} (vehicle)" if vehicle else policy
    label = f"{label} (one-way)" if one_way else label
    label = f"{label} ({connectivity}-connected)" if connectivity != 8 else label
    base = {"policy": label, "agvs": agvs, "jobs": jobs, "seed": seed}
    try:
        # The machine is shared, so wall time may be several times the CPU time.
        done = subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            preexec_fn=limits,
            timeout=8 * cpu_cap + 60,
            env=env,
        )
    except subprocess.TimeoutExpired:
        return {**base, "status": f"wall limit {8 * cpu_cap + 60:.0f} s"}
    if done.returncode == 0:
        try:
            return {**base, "status": "ok", **json.loads(done.stdout.splitlines()[-1])}
        except (IndexError, ValueError):
            pass
    if done.returncode in (-24, 152, -9):  # SIGXCPU, or SIGKILL at the hard limit
        return {**base, "status": f"CPU cap {cpu_cap:.0f} s"}
    last = (done.stderr.strip().splitlines() or ["?"])[-1]
    return {**base, "status": f"error: {last[:120]}"}


def _fmt(x: object, spec: str = "") -> str:
    if x is None:
        return "–"
    return format(x, spec) if spec else str(x)


HEADER = (
    "| policy | AGVs | jobs/AGV | seed | status | jobs done | makespan T | conflict wait T | "
    "planned wait T | deadlocks | unresolved | check | moves | CPU s | CPU ms/move |\n"
    "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|"
)


def row(r: dict) -> str:
    done = f"{r['completed']}/{r['total']}" if "completed" in r else "–"
    misses = f"; {r['misses']} misses" if r.get("misses") else ""
    return (
        f"| {r['policy']} | {r['agvs']} | {r['jobs']} | {r['seed']} | {r['status']} | {done} | "
        f"{_fmt(r.get('makespan'), '.1f')} | {_fmt(r.get('conflict_wait'), '.1f')} | "
        f"{_fmt(r.get('planned_wait'), '.1f')} | {_fmt(r.get('deadlocks'))} | "
        f"{_fmt(r.get('unresolved'))} | {_fmt(r.get('check'))}{misses} | {_fmt(r.get('moves'))} | "
        f"{_fmt(r.get('cpu_s'), '.2f')} | {_fmt(r.get('cpu_per_move_ms'), '.4f')} |"
    )


def growth(results: list[dict]) -> list[str]:
    """CPU per move at the largest fleet over the smallest, per policy, jobs and seed."""
    lines = [
        "| policy | jobs/AGV | seed | fleets | CPU ms/move small | CPU ms/move large | growth |",
        "|---|---:|---:|---|---:|---:|---:|",
    ]
    keys = sorted({(r["policy"], r["jobs"], r["seed"]) for r in results})
    for policy, jobs, seed in keys:
        runs = sorted(
            (r for r in results if (r["policy"], r["jobs"], r["seed"]) == (policy, jobs, seed)),
            key=lambda r: r["agvs"],
        )
        if len(runs) < 2:
            continue
        small, large = runs[0], runs[-1]
        fleets = f"{small['agvs']}→{large['agvs']}"
        a, b = small.get("cpu_per_move_ms"), large.get("cpu_per_move_ms")
        if small["status"] != "ok" or large["status"] != "ok" or not a or not b:
            lines.append(
                f"| {policy} | {jobs} | {seed} | {fleets} | {_fmt(a, '.4f')} | – | "
                f"not measured ({large['status']}) |"
            )
            continue
        lines.append(
            f"| {policy} | {jobs} | {seed} | {fleets} | {a:.4f} | {b:.4f} | {b / a:.2f}× |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fleets", type=int, nargs="+", default=list(FLEETS))
    parser.add_argument("--jobs", type=int, nargs="+", default=list(JOBS))
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    parser.add_argument("--policies", nargs="+", default=None)
    parser.add_argument(
        "--large", action="store_true", help=f"the fleets {' '.join(map(str, LARGE_FLEETS))}"
    )
    parser.add_argument(
        "--cpu-cap", type=float, default=120.0, help="CPU seconds per run (default 120)"
    )
    parser.add_argument(
        "--vehicle",
        nargs="?",
        const="on",
        choices=["on", "paired"],
        help=f"turn time {VEHICLE['turn_time']:g} T per 90 degrees and {HANDLING:g} T of "
        "handling at every pickup and dropoff; 'paired': each run without, then with it",
    )
    parser.add_argument(
        "--one-way", action="store_true", help="the warehouse's one-way layout (see above)"
    )
    parser.add_argument(
        "--connectivity",
        type=int,
        choices=[4, 8],
        default=8,
        help="4: the warehouse without diagonal moves (see above)",
    )
    parser.add_argument(
        "--child", nargs=4, metavar=("POLICY", "AGVS", "JOBS", "SEED"), help=argparse.SUPPRESS
    )
    args = parser.parse_args()
    if args.child:
        policy, agvs, jobs, seed = args.child
        vehicle, one_way = bool(args.vehicle), args.one_way
        figures = run_one(
            policy, int(agvs), int(jobs), int(seed), vehicle, one_way, args.connectivity
        )
        print(json.dumps(figures))
        return
    if args.large:
        args.fleets = list(LARGE_FLEETS)
    print(HEADER, flush=True)
    results = []
    modes = {None: (False,), "on": (True,), "paired": (False, True)}[args.vehicle]
    ratios = []
    for policy in args.policies or default_policies():
        for jobs in args.jobs:
            for agvs in args.fleets:
                for seed in args.seeds:
                    pair = []
                    for vehicle in modes:
                        r = run_capped(
                            policy,
                            agvs,
                            jobs,
                            seed,
                            args.cpu_cap,
                            vehicle=vehicle,
                            one_way=args.one_way,
                            connectivity=args.connectivity,
                        )
                        pair.append(r)
                        print(row(r), flush=True)
                    results.extend(pair)
                    if len(pair) == 2 and all(r.get("cpu_s") for r in pair):
                        ratios.append(pair[1]["cpu_s"] / pair[0]["cpu_s"])
    print()
    for r in results:
        kinds = ", ".join(f"{n} {k}" for k, n in sorted(r.get("kinds", {}).items()))
        distance = f"{r['distance']:.1f} m driven" if "distance" in r else r["status"]
        print(
            f"{r['policy']} {r['agvs']} x {r['jobs']} seed {r['seed']}: {distance}; "
            f"deadlocks {kinds or '-'}"
        )
    print()
    if args.vehicle == "paired":
        print(f"CPU with / without the vehicle model: {', '.join(f'{x:.2f}' for x in ratios)}")
        if ratios:
            print(f"median {statistics.median(ratios):.2f}")
        return
    print("\n".join(growth(results)))


if __name__ == "__main__":
    main()
