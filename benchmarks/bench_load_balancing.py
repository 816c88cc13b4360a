"""Cost and effect of the ``load-balancing`` policy against ``none``, side by side.

Same fleets as ``bench_sim.py`` (its :func:`fleet_scenario`: the warehouse map,
A*, 10 jobs per AGV, seeded).  For each fleet size both policies run in the same
process on the same scenario; reported are the CPU times (process time, which a
busy machine does not inflate) and their ratio (load-balancing / none), the
plans made and the planner's CPU per plan, the mean extra cost per plan of the
policy (CPU time difference over plans), and the outcome of each policy.

Run from the repository root::

    python benchmarks/bench_load_balancing.py              # 10 25 50
    python benchmarks/bench_load_balancing.py --fleets 10
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from bench_sim import fleet_scenario

from workshop_sim.policies.registry import DEFAULT_COMPARISON
from workshop_sim.run.simulation import simulate
from workshop_sim.scenario.model import CoordinationSpec

OUTCOME = ("makespan", "total_wait_time", "conflicts", "deadlocks", "total_distance")


def run(agvs: int) -> dict[str, dict]:
    base = fleet_scenario(agvs)
    out = {}
    for policy in DEFAULT_COMPARISON:
        scenario = dataclasses.replace(base, coordination=CoordinationSpec(policy=policy))
        t0 = time.process_time()
        result = simulate(scenario)
        wall = time.process_time() - t0
        out[policy] = {
            "wall": wall,
            "plans": result.run_info["planner"]["plans"],
            "plan_ms": 1000
            * result.run_info["planner"]["cpu_time_s"]
            / max(1, result.run_info["planner"]["plans"]),
            **{k: result.metrics[k] for k in OUTCOME},
            "done": f"{result.metrics['tasks_completed']}/{result.metrics['tasks_total']}",
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fleets", type=int, nargs="+", default=[10, 25, 50])
    args = parser.parse_args()
    print(
        "| AGVs | policy | CPU (s) | ratio | plans | planner ms/plan | extra ms/plan | "
        "makespan | wait | conflicts | deadlocks | distance | done |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for agvs in args.fleets:
        res = run(agvs)
        baseline = DEFAULT_COMPARISON[0]
        none = res[baseline]
        for policy, r in res.items():
            ratio = r["wall"] / none["wall"]
            extra = (r["wall"] - none["wall"]) / r["plans"] * 1000 if policy != baseline else 0.0
            print(
                f"| {agvs} | {policy} | {r['wall']:.2f} | {ratio:.2f} | {r['plans']} | "
                f"{r['plan_ms']:.1f} | {extra:.1f} | {r['makespan']:.1f} | "
                f"{r['total_wait_time']:.1f} | {r['conflicts']} | {r['deadlocks']} | "
                f"{r['total_distance']:.0f} | {r['done']} |"
            )


if __name__ == "__main__":
    main()
