"""Benchmark of batteries and chargers: the same fleet run without, then with, batteries.

The instance is :func:`bench_sim.fleet_scenario` (the warehouse map, random
pickup-and-dropoff jobs in waves). With batteries every AGV has 1 kWh, 0.001 kWh
per metre empty and 0.0015 loaded, 0.01 kW standing, starts at a random charge
between ``--initial`` LO and HI (default 0.5 and 1.0, seeded), and
``--chargers`` charger cells of ``--power`` kW (default 6) are spread over the
free cells the AGVs do not start on; ``--reserve`` sets the charging strategy's
reserve (default 0.05). The two runs of one seed are made back to back in one
process; the report gives each one's CPU time, jobs completed, conflict wait,
reservation misses, charges and how many AGVs charged, and any
``battery_empty``, and the CPU ratio with / without. With ``--check`` each run
is written to a scratch folder and ``check`` must find it clean (the writing
counts in both CPU figures).

Run from the repository root::

    python benchmarks/bench_battery.py                        # 50 AGVs x 5 jobs, none, seed 1
    python benchmarks/bench_battery.py --agvs 200 --jobs 5 --policy reservation --seeds 1 2 3 \\
        --initial 0.3 0.5 --power 20 --reserve 0.1 --check
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from bench_sim import fleet_scenario

from workshop_sim.analysis.check import check_results_dir
from workshop_sim.core.seeding import derive_rng
from workshop_sim.run.folder import run_scenario
from workshop_sim.run.simulation import simulate
from workshop_sim.scenario.model import CoordinationSpec, Scenario, Station
from workshop_sim.vehicle.battery import Battery, ChargeCurve


def with_batteries(
    scenario: Scenario,
    chargers: int,
    seed: int,
    initial: tuple[float, float] = (0.5, 1.0),
    power: float = 6.0,
    reserve: float | None = None,
) -> Scenario:
    """``scenario`` with the benchmark's batteries and ``chargers`` charger stations of
    ``power`` kW, each battery starting at a seeded charge drawn uniformly from
    ``initial``; ``reserve`` replaces the charging strategy's when given."""
    rng = derive_rng(seed, "bench-battery")
    starts = {tuple(a.start) for a in scenario.agvs}
    stops = {tuple(c) for t in scenario.tasks for c in t.visits}
    free = [c for c in sorted(scenario.grid.free_cells()) if c not in starts | stops]
    picks = rng.choice(len(free), size=chargers, replace=False)
    stations = tuple(
        Station(f"C{k + 1}", free[i], "charger", charging=ChargeCurve(power))
        for k, i in enumerate(sorted(picks))
    )
    agvs = tuple(
        dataclasses.replace(
            a,
            battery=Battery(
                1.0,
                round(float(rng.uniform(*initial)), 3),
                per_metre_empty=0.001,
                per_metre_loaded=0.0015,
                standing_kw=0.01,
            ),
        )
        for a in scenario.agvs
    )
    strategy = scenario.charging
    if reserve is not None:
        strategy = dataclasses.replace(strategy, reserve=reserve)
    return dataclasses.replace(scenario, agvs=agvs, stations=stations, charging=strategy)


def measure(scenario: Scenario, check: bool = False) -> dict[str, float]:
    """One run's figures; with ``check``, written to a scratch folder that ``check`` reads."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.process_time()
        if check:
            result = run_scenario(scenario, Path(tmp) / "run", plots=False)
        else:
            result = simulate(scenario)
        cpu = time.process_time() - t0
        problems = len(check_results_dir(Path(tmp) / "run")) if check else -1
    m = result.metrics
    kinds = [e.event for e in result.events]
    return {
        "cpu": cpu,
        "done": m["tasks_completed"],
        "jobs": len(scenario.tasks),
        "wait": m["conflict_wait_time"],
        "misses": kinds.count("reservation_miss"),
        "problems": problems,
        "charges": kinds.count("charge_start"),
        "charged": len({e.agv for e in result.events if e.event == "charge_start"}),
        "empty": kinds.count("battery_empty"),
        "end": m["end_time"],
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agvs", type=int, default=50)
    parser.add_argument("--jobs", type=int, default=5, help="jobs per AGV")
    parser.add_argument("--chargers", type=int, default=10)
    parser.add_argument("--policy", default="none")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument(
        "--initial",
        type=float,
        nargs=2,
        default=(0.5, 1.0),
        metavar=("LO", "HI"),
        help="range of the seeded initial charge",
    )
    parser.add_argument("--power", type=float, default=6.0, help="kW of each charger")
    parser.add_argument("--reserve", type=float, help="the strategy's reserve (default 0.05)")
    parser.add_argument("--check", action="store_true", help="check each run's folder")
    parser.add_argument("--until", type=float, help="the time cap (default: the scenario's)")
    parser.add_argument(
        "--connectivity", type=int, choices=(4, 8), help="the map's (default: 4 under pibt, else 8)"
    )
    args = parser.parse_args(argv)
    print(
        "seed  run        CPU s   jobs        conflict wait  misses  charges  AGVs charged  "
        "empty  end T     check"
    )
    ratios = []
    connectivity = args.connectivity or (4 if args.policy == "pibt" else 8)
    for seed in args.seeds:
        base = dataclasses.replace(
            fleet_scenario(args.agvs, args.jobs, seed, connectivity=connectivity),
            coordination=CoordinationSpec(args.policy),
        )
        if args.until is not None:
            base = dataclasses.replace(
                base, simulation=dataclasses.replace(base.simulation, until=args.until)
            )
        batteries = with_batteries(
            base, args.chargers, seed, tuple(args.initial), args.power, args.reserve
        )
        rows = {
            "without": measure(base, args.check),
            "with": measure(batteries, args.check),
        }
        for name, r in rows.items():
            verdict = {-1: "-", 0: "clean"}.get(int(r["problems"]), f"{r['problems']} problems")
            print(
                f"{seed:<5} {name:<9} {r['cpu']:7.1f}   {r['done']:>4}/{r['jobs']:<4}  "
                f"{r['wait']:13.1f}  {r['misses']:6d}  {r['charges']:7d}  "
                f"{r['charged']:>5}/{args.agvs:<6}  {r['empty']:5d}  {r['end']:<8.0f}  {verdict}",
                flush=True,
            )
        ratios.append(rows["with"]["cpu"] / rows["without"]["cpu"])
        print(f"      CPU ratio with / without: {ratios[-1]:.2f}")
    if len(ratios) > 1:
        print(f"median CPU ratio: {sorted(ratios)[len(ratios) // 2]:.2f}")


if __name__ == "__main__":
    main()
