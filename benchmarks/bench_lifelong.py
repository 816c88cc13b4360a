"""Lifelong benchmark: the published MAPD and League of Robot Runners instances, imported and run.

Instances (``../shared/benchmarks/lifelong/`` by default, ``--data``; formats and sources in
its README and in ``docs/lifelong.md``):

* MAPD small (Ma, Li, Kumar and Koenig, AAMAS 2017): ``kiva-<A>-500-5.map`` for A = 10 ... 50
  with ``kiva-<f>.task`` for f = 0.2, 0.5, 1, 2, 5, 10 (500 tasks each);
* MAPD large: ``kiva-<A>-1000-50.map`` for A = 100 ... 500 with ``kiva-1000-50.task``;
* LoRR: ``MR23-I-04`` (2023, 100 agents, 500 steps) and ``RANDOM-01`` (2024, 600 steps).

Each instance goes through the importers (:mod:`workshop_sim.io.mapd`,
:mod:`workshop_sim.io.lorr`) into a scenario, then runs under every ``--policies`` and
``--rules`` (``dispatch.rule``) in this process.  Reported per run: makespan (the last
delivery), mean service time (delivery - release, the lead time), tasks finished, CPU
seconds per simulated step (process time of the run divided by the makespan, or by the
horizon when tasks remain), whether the collision check of the trace is clean, and the
published figures with our lower bound beside them (the mean shortest pickup -> delivery
route, 18.15 on the small Kiva map).  LoRR's instances keep their turn rule only where the
policy models turning; otherwise they run with turns free and the row says so.

Run from the repository root::

    python benchmarks/bench_lifelong.py --set mapd-small --agents 10 --f 1
    python benchmarks/bench_lifelong.py --set mapd-small --policies reservation --rules matching
    python benchmarks/bench_lifelong.py --set mapd-small --rules matching --job-weights 0 0.5
    python benchmarks/bench_lifelong.py --set lorr --policies reservation
    python benchmarks/bench_lifelong.py --json out.json   # also keep the raw figures
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT.parent / "shared" / "benchmarks" / "lifelong"
POLICIES = ("reservation", "pibt", "none", "load-balancing")
RULES = ("task-order", "nearest-task", "matching")
SMALL_AGENTS = (10, 20, 30, 40, 50)
SMALL_F = ("0.2", "0.5", "1", "2", "5", "10")
LARGE_AGENTS = (100, 200, 300, 400, 500)

#: The authors' program output: (agents, f) -> {algorithm: (makespan, mean service time)}.
PUBLISHED_MAPD = {
    (10, "0.2"): {"TP": (2540, 40.0)},
    (10, "1"): {"TP": (1180, 334.3), "TP-swap": (1166, 325.8), "CENTRAL": (1141, 305.6)},
    (50, "5"): {"CENTRAL": ("276-295", "84-90")},
}
#: LoRR: instance -> (horizon, best known tasks, start-kit default entry or None).
PUBLISHED_LORR = {"MR23-I-04": (500, 1741, None), "RANDOM-01": (600, 696, 489)}


def mean_task_distance(scenario: Any) -> float:
    """The mean shortest pickup -> dropoff route: a lower bound of the mean service time."""
    from workshop_sim.planning.distances import GoalDistances

    dist = GoalDistances.on_grid(scenario.grid)
    legs = [
        dist.tour(tuple(t.pickup if t.pickup is not None else t.dropoff), [tuple(t.dropoff)])
        for t in scenario.tasks
    ]
    return sum(legs) / len(legs)


def tasks_alone(scenario: Any) -> int | None:
    """Tasks finished within the horizon were each AGV alone on the map: an upper bound of a
    run's, for tasks fixed to agents (None otherwise).  Each task takes its least drive plus
    turns (:meth:`~workshop_sim.planning.distances.GoalDistances.with_turns`) from the AGV's
    heading for its first task and from the best heading for the next ones."""
    from workshop_sim.planning.distances import GoalDistances
    from workshop_sim.planning.turns import turn_penalty

    if any(t.agv is None or t.pickup is not None or t.stops for t in scenario.tasks):
        return None
    dist = GoalDistances.on_grid(scenario.grid)
    horizon = scenario.simulation.until
    driven = range(0, 8, 2 if scenario.grid.connectivity == 4 else 1)
    done = 0
    for agv in scenario.agvs:
        penalty = turn_penalty(scenario.vehicle, agv.speed)
        here, clock, headings = tuple(agv.start), 0.0, [agv.start_heading]
        for task in (job for job in scenario.tasks if job.agv == agv.id):
            table, k = dist.with_turns(tuple(task.dropoff), penalty), 9 * dist.index[here]
            clock += min(table[k + h] for h in headings) / agv.speed
            if clock > horizon:
                break
            done += 1
            here, headings = tuple(task.dropoff), driven
    return done


def load(instance: Any, overrides: list[str]) -> Any:
    """The instance written as a scenario in a scratch folder, loaded with ``overrides``."""
    from workshop_sim.io.imported import import_targets, write_imported
    from workshop_sim.scenario.load import load_scenario

    with tempfile.TemporaryDirectory() as tmp:
        paths = import_targets(Path(tmp) / "instance.yaml")
        write_imported(instance, *paths)
        return load_scenario(paths[0], overrides)


def run_one(
    scenario: Any,
    policy: str,
    rule: str,
    job_weight: float = 0.0,
    end_game: bool = False,
    routes: bool = False,
) -> dict[str, Any]:
    """One run: the published metrics, CPU per simulated step and the collision check."""
    from dataclasses import replace

    from workshop_sim.analysis.check import check_trace
    from workshop_sim.run.simulation import simulate
    from workshop_sim.scenario.model import CoordinationSpec

    # Options set with --set stay for the policy they were set for.
    same = scenario.coordination.policy == policy
    options = scenario.coordination.options if same else {}
    scenario = replace(
        scenario,
        coordination=CoordinationSpec(policy, scenario.coordination.window, options),
        dispatch=replace(
            scenario.dispatch,
            rule=rule,
            job_weight=job_weight,
            end_game=end_game and rule == "matching",
            routes=routes and rule == "matching",
        ),
    )
    cpu = time.process_time()
    result = simulate(scenario)
    cpu = time.process_time() - cpu
    m = result.metrics
    steps = (
        m["makespan"] if m["tasks_completed"] == len(scenario.tasks) else scenario.simulation.until
    )
    starts = {a.id: a.start for a in scenario.agvs}
    violations = check_trace(result.moves, scenario.grid, starts)
    return {
        "policy": policy,
        "rule": rule,
        "job_weight": job_weight,
        "end_game": end_game and rule == "matching",
        "routes": routes and rule == "matching",
        "makespan": m["makespan"],
        "service_mean": m["lead_time_mean"],
        "finished": m["tasks_completed"],
        "tasks": len(scenario.tasks),
        "cpu_per_step": cpu / max(steps, 1.0),
        "cpu": cpu,
        "clean": not violations,
    }


def mapd_runs(args: argparse.Namespace, large: bool) -> list[dict[str, Any]]:
    from workshop_sim.io.mapd import read_mapd

    base = args.data / "mapd" / ("large" if large else "small")
    rows = []
    agents = args.agents or (LARGE_AGENTS if large else SMALL_AGENTS)
    fs = ("50",) if large else tuple(args.f or SMALL_F)
    for a in agents:
        for f in fs:
            map_path = base / (f"kiva-{a}-1000-50.map" if large else f"kiva-{a}-500-5.map")
            task_path = base / ("kiva-1000-50.task" if large else f"kiva-{f}.task")
            scenario = load(read_mapd(map_path, task_path), args.overrides)
            bound = mean_task_distance(scenario)
            for policy in args.policies:
                for rule, weight in _rules(args):
                    row = run_one(scenario, policy, rule, weight, args.end_game, args.routes)
                    row.update(
                        instance=f"kiva-{a} f={f}",
                        bound=bound,
                        published=PUBLISHED_MAPD.get((a, f), {}),
                    )
                    rows.append(row)
                    print(_line(row), flush=True)
    return rows


def lorr_runs(args: argparse.Namespace) -> list[dict[str, Any]]:
    from workshop_sim.io.lorr import read_lorr
    from workshop_sim.policies.registry import entry

    rows = []
    for name, (horizon, best, default_entry) in PUBLISHED_LORR.items():
        problem = args.data / "lorr" / name / f"{name}.json"
        # Enough tasks that no agent runs out: a task takes at least one step.
        try:
            instance = read_lorr(problem, until=horizon, max_tasks=args.lorr_tasks)
        except Exception as exc:  # a format this version cannot import yet
            print(f"{name}: not imported: {exc}", flush=True)
            continue
        for policy in args.policies:
            turning = "turning" in entry(policy).features
            free = [] if turning else ["vehicle.turn_time=0"]
            scenario = load(instance, [*args.overrides, *free])
            for rule, weight in _rules(args):
                if scenario.tasks[0].agv is not None and rule != RULES[0]:
                    continue  # round robin: every task is fixed to its agent
                row = run_one(scenario, policy, rule, weight, args.end_game, args.routes)
                row.update(
                    instance=name + ("" if turning else " (turns free)"),
                    bound=None,
                    published={
                        "best known": best,
                        "start-kit default": default_entry,
                        "alone at most": tasks_alone(scenario),
                    },
                )
                rows.append(row)
                print(_line(row), flush=True)
    return rows


def _rules(args: argparse.Namespace) -> list[tuple[str, float]]:
    """Every ``--rules`` with every ``--job-weights`` (``task-order`` has no weight)."""
    return [
        (rule, w) for rule in args.rules for w in args.job_weights if rule != RULES[0] or w == 0
    ] or [(RULES[0], 0.0)]


def _label(row: dict[str, Any]) -> str:
    """The row's rule, with its job weight when it has one."""
    w = row.get("job_weight", 0.0)
    return (
        row["rule"]
        + (f" w={w:g}" if w else "")
        + (" end" if row.get("end_game") else "")
        + (" routes" if row.get("routes") else "")
    )


def _line(row: dict[str, Any]) -> str:
    service = "-" if row["service_mean"] is None else f"{row['service_mean']:.1f}"
    bound = "" if row["bound"] is None else f" (bound {row['bound']:.2f})"
    pub = ", ".join(f"{k} {v}" for k, v in row["published"].items() if v is not None)
    return (
        f"| {row['instance']} | {row['policy']} | {_label(row)} | {row['makespan']:g} | "
        f"{service}{bound} | {row['finished']}/{row['tasks']} | {row['cpu_per_step'] * 1000:.1f} | "
        f"{'clean' if row['clean'] else 'VIOLATIONS'} | {pub or '-'} |"
    )


def matrix(rows: list[dict[str, Any]], policy: str, rule: str) -> str:
    """The small MAPD rows of one policy and rule (with its job weight, as :func:`_label`
    spells it) as an agents x f table of ``makespan / mean service time``, in Markdown."""
    cell = {
        tuple(r["instance"].removeprefix("kiva-").split(" f=")): r
        for r in rows
        if r["policy"] == policy and _label(r) == rule and " f=" in r["instance"]
    }
    lines = [
        f"| {policy}, {rule} | " + " | ".join(f"f = {f}" for f in SMALL_F) + " |",
        "|---" * (len(SMALL_F) + 1) + "|",
    ]
    for a in SMALL_AGENTS:
        out = []
        for f in SMALL_F:
            r = cell.get((str(a), f))
            out.append("-" if r is None else f"{r['makespan']:g} / {r['service_mean']:.1f}")
        lines.append(f"| {a} agents | " + " | ".join(out) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", type=Path, default=DATA, help="the lifelong instances folder")
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        choices=("mapd-small", "mapd-large", "lorr"),
        help="instance sets to run (repeatable; default: all)",
    )
    p.add_argument("--agents", type=int, nargs="*", help="MAPD team sizes (default: all)")
    p.add_argument("--f", nargs="*", choices=SMALL_F, help="small MAPD task frequencies")
    p.add_argument("--policies", nargs="*", default=list(POLICIES))
    p.add_argument("--rules", nargs="*", default=list(RULES), choices=RULES)
    p.add_argument(
        "--job-weights",
        type=float,
        nargs="*",
        default=[0.0],
        help="dispatch.job_weight values for the nearest-task and matching rules",
    )
    p.add_argument(
        "--override",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a scenario override for every instance, as `workshop-sim run --set` does "
        "(repeatable; policy options need coordination.policy set to that policy)",
    )
    p.add_argument(
        "--end-game", action="store_true", help="dispatch.end_game for the matching rule"
    )
    p.add_argument("--routes", action="store_true", help="dispatch.routes for the matching rule")
    p.add_argument("--lorr-tasks", type=int, default=5000, help="LoRR tasks imported")
    p.add_argument("--json", type=Path, help="also write every row here")
    p.add_argument(
        "--matrix",
        type=Path,
        nargs="+",
        metavar="JSON",
        help="print the agents x f tables of earlier --json files instead of running",
    )
    args = p.parse_args(argv)
    if args.matrix:
        rows = [r for path in args.matrix for r in json.loads(path.read_text())]
        for policy, rule in dict.fromkeys((r["policy"], _label(r)) for r in rows):
            print(matrix(rows, policy, rule), end="\n\n")
        return 0
    sets = args.sets or ["mapd-small", "mapd-large", "lorr"]
    print(
        "| instance | policy | dispatch | makespan | mean service time | finished | "
        "CPU ms/step | trace | published |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    rows: list[dict[str, Any]] = []
    if "mapd-small" in sets:
        rows += mapd_runs(args, large=False)
    if "mapd-large" in sets:
        rows += mapd_runs(args, large=True)
    if "lorr" in sets:
        rows += lorr_runs(args)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0 if all(r["clean"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
