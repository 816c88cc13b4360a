"""Benchmark of the array search (``astar``) against ``networkx.astar_path`` on the same queries.

Map ``tests/data/warehouse-10-20-10-2-1.map`` (63 x 161, 8-connected).  Station-like
goals: ``--stations`` (default 20) fixed free cells of the largest region; each of the
``--queries`` (default 1,000) queries goes from a random free cell of that region to one of
them.  Query sets, each run by both searches side by side in this process:

* ``length`` -- geometric lengths, nothing blocked (a first plan under policy ``none``);
* ``held`` -- as above with ``--held`` (default 100) random cells blocked per query, as
  when an AGV re-plans around the cells other AGVs hold;
* ``rewritten`` -- before each query, ``REWRITTEN`` (400) random edges get
  ``balanced_length = length * exp(2u)``, ``u`` uniform in [0, 1), and the previous query's
  edges get their length back, plus the held cells.  The rewrite is announced with
  :func:`~workshop_sim.planning.grid_search.weights_changed` listing the 800 edges and the
  values written, as
  :class:`~workshop_sim.policies.load_balancing.balancing.BalancedWeights` announces its own;
* ``fleet`` -- the plans of a simulated fleet, replayed: ``fleet_scenario(--fleet, 5,
  seed)`` of ``benchmarks/bench_sim.py`` under ``load-balancing`` with A* is simulated once,
  recording every plan (start, goal, weight, held cells, the fast search's heuristic) and every
  announced rewrite of the balanced lengths, in order; the fast search replays each plan with
  the heuristic it was planned with.  Its goals are the jobs' random pickup and dropoff cells,
  not stations, and its weights are the balancer's.

The baseline is the ``astar-networkx`` planner (:func:`workshop_sim.planning.astar.astar`:
``nx.astar_path`` with the scaled octile heuristic, blocked cells hidden by a
``restricted_view``).  The fast search is the ``astar`` planner,
:class:`~workshop_sim.planning.grid_search.GridSearch`, with its default ``geometric``
heuristic (the fleet set: the heuristic each plan asked for); its CPU includes the
distance tables it builds and the announcements of rewrites (which serve only it);
writing the rewritten weights into the graph is common to both and not timed.  Announced
edges are named by their ids
(:func:`~workshop_sim.planning.graph_arrays.edge_order`, the balancer's segment codes), as
the balancer names them; the ids are taken from the recorded edges outside the timing (the
balancer has them for free).  ``--announce edges`` names them by their cells instead, as a
writer without the ids does.  Costs are
compared query by query.  Times are CPU (process) seconds, the least of ``--repeat`` rounds,
each round on a fresh index.

Run from the repository root::

    python benchmarks/bench_search.py
    python benchmarks/bench_search.py --queries 200 --repeat 1 --fleet 0
    python benchmarks/bench_search.py --announce edges
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import networkx as nx
import numpy as np

from workshop_sim.core.seeding import derive_rng
from workshop_sim.core.segment import segment_key
from workshop_sim.io.movingai import read_map
from workshop_sim.planning.astar import astar
from workshop_sim.planning.graph_arrays import edge_order
from workshop_sim.planning.grid_search import GridSearch, weights_changed

#: Edges the ``rewritten`` set lengthens per query.
REWRITTEN = 400

MAP = Path(__file__).parents[1] / "tests/data/warehouse-10-20-10-2-1.map"
ATTR = "balanced_length"


@dataclass(frozen=True)
class Query:
    """One plan: both searches answer it."""

    start: tuple
    goal: tuple
    weight: str
    blocked: frozenset
    #: The fast search's heuristic, as the planner service asked for it.
    heuristic: str = "geometric"


@dataclass(frozen=True)
class Rewrite:
    """Weights written before a query: ``values`` go to ``edges`` of attribute ``ATTR``,
    announced with the list (``listed``) or as a rewrite of any edge."""

    edges: tuple
    values: tuple
    listed: bool


def queries(graph: nx.Graph, count: int, stations: int, held: int, seed: int) -> list[tuple]:
    """``(start, goal, held cells)`` per query; the held cells exclude start and goal."""
    free = sorted(max(nx.connected_components(graph), key=len))
    rng = derive_rng(seed, "bench-search")
    goals = [free[k] for k in rng.choice(len(free), size=stations, replace=False)]
    out = []
    for _ in range(count):
        start = free[rng.integers(len(free))]
        goal = goals[rng.integers(stations)]
        cells = {free[k] for k in rng.choice(len(free), size=held, replace=False)}
        out.append((start, goal, frozenset(cells - {start, goal})))
    return out


def station_steps(graph: nx.Graph, qs: list[tuple], mode: str, seed: int) -> list:
    """The ``length``, ``held`` or ``rewritten`` set as a list of steps."""
    if mode == "length":
        return [Query(s, g, "length", frozenset()) for s, g, _ in qs]
    if mode == "held":
        return [Query(s, g, "length", held) for s, g, held in qs]
    edges = list(graph.edges())
    length = {e: graph.edges[e]["length"] for e in edges}
    steps: list = [Rewrite(tuple(edges), tuple(length[e] for e in edges), listed=False)]
    previous: list = []
    for k, (s, g, held) in enumerate(qs):
        rng = derive_rng(seed, "bench-search-weights", k)
        touched = [edges[i] for i in rng.choice(len(edges), size=REWRITTEN, replace=False)]
        factors = np.exp(2.0 * rng.random(REWRITTEN))
        values = [length[e] for e in previous]
        values += [length[e] * f for e, f in zip(touched, factors, strict=True)]
        steps.append(Rewrite(tuple(previous + touched), tuple(values), listed=True))
        steps.append(Query(s, g, ATTR, held))
        previous = touched
    return steps


def fleet_steps(agvs: int, seed: int) -> list:
    """Simulate ``fleet_scenario(agvs, 5, seed)`` under ``load-balancing`` and record its plans
    and announced rewrites, in order (see the module docstring)."""
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_sim import fleet_scenario

    import workshop_sim.policies.load_balancing.balancing as balancing
    from workshop_sim.policies.load_balancing.policy import LoadBalancingPolicy
    from workshop_sim.run.simulation import simulate
    from workshop_sim.scenario.model import CoordinationSpec
    from workshop_sim.sim import planner_service

    steps: list = []
    announce, plan = balancing.weights_changed, planner_service.PlannerService.plan

    def recording_announce(graph, attr, edges=None, values=None, ids=None):
        if ids is not None:  # the balancer names the edges by id
            order = edge_order(graph)
            edges = [order[i] for i in np.asarray(ids).tolist()]
        listed = edges is not None
        edges = list(graph.edges()) if edges is None else list(edges)
        written = tuple(graph.edges[e][attr] for e in edges)
        steps.append(Rewrite(tuple(edges), written, listed))
        return announce(graph, attr, edges if listed else None, values)

    def recording_plan(self, agv_id, start, goal, weight="length", blocked=(), *args, **kwargs):
        hidden = frozenset(c for c in blocked if c != start and c != goal and c in self.graph)
        heuristic = kwargs.get("heuristic", args[0] if args else "geometric")
        steps.append(Query(start, goal, weight, hidden, heuristic))
        return plan(self, agv_id, start, goal, weight, blocked, *args, **kwargs)

    scenario = fleet_scenario(agvs, jobs_per_agv=5, seed=seed)
    balanced = CoordinationSpec(policy=LoadBalancingPolicy.name)
    scenario = replace(scenario, coordination=balanced)
    balancing.weights_changed = recording_announce
    planner_service.PlannerService.plan = recording_plan
    try:
        simulate(scenario)
    finally:
        balancing.weights_changed = announce
        planner_service.PlannerService.plan = plan
    return steps


def run_set(graph: nx.Graph, mode: str, steps: list, repeat: int, announce: str = "edges") -> dict:
    """Replay ``steps`` ``repeat`` times, timing both searches on every query; rewrites are
    announced with their edges' cells or (``announce="ids"``) their ids."""
    code = {segment_key(u, v): k for k, (u, v) in enumerate(edge_order(graph))}
    ids = {
        id(step): np.array([code[segment_key(u, v)] for u, v in step.edges], dtype=np.intp)
        for step in steps
        if isinstance(step, Rewrite) and step.listed and announce == "ids"
    }
    best_nx = best_fast = float("inf")
    worst = 0.0
    failures = 0
    count = sum(isinstance(step, Query) for step in steps)
    for _ in range(repeat):
        for _u, _v, data in graph.edges(data=True):
            data[ATTR] = data["length"]
        # What the balancer records, so that the baseline does not scan every edge per plan.
        graph.graph.setdefault("min_weight_ratio", {})[ATTR] = 1.0
        # A fresh index per round, so its tables are built inside the timing.
        search = GridSearch(graph)
        cpu_nx = cpu_fast = 0.0
        for step in steps:
            if isinstance(step, Rewrite):
                for (u, v), x in zip(step.edges, step.values, strict=True):
                    graph.edges[u, v][ATTR] = x
                t0 = time.process_time()
                if step.listed and announce == "ids":
                    weights_changed(graph, ATTR, ids=ids[id(step)], values=step.values)
                elif step.listed:
                    weights_changed(graph, ATTR, step.edges, step.values)
                else:
                    weights_changed(graph, ATTR)
                cpu_fast += time.process_time() - t0
                continue
            t0 = time.process_time()
            view = nx.restricted_view(graph, step.blocked, []) if step.blocked else graph
            ref = astar(view, step.start, step.goal, weight=step.weight)
            t1 = time.process_time()
            got = search.astar(
                step.start,
                step.goal,
                weight=step.weight,
                blocked=step.blocked,
                heuristic=step.heuristic,
            )
            t2 = time.process_time()
            cpu_nx += t1 - t0
            cpu_fast += t2 - t1
            failures += ref.success != got.success
            if ref.success and got.success:
                worst = max(worst, abs(ref.length - got.length))
        best_nx = min(best_nx, cpu_nx)
        best_fast = min(best_fast, cpu_fast)
    return {
        "mode": mode,
        "queries": count,
        "nx_s": best_nx,
        "fast_s": best_fast,
        "ratio": best_nx / best_fast,
        "worst_diff": worst,
        "success_mismatches": failures,
    }


def describe_fleet(steps: list) -> str:
    """Goals, held cells and announced edges of the ``fleet`` set, for the reader."""
    plans = [s for s in steps if isinstance(s, Query)]
    listed = [len(s.edges) for s in steps if isinstance(s, Rewrite) and s.listed]
    goals = len({s.goal for s in plans})
    held = np.median([len(s.blocked) for s in plans if s.blocked]) if plans else 0
    edges = np.median(listed) if listed else 0
    return (
        f"fleet set: {len(plans)} plans to {goals} distinct goals, "
        f"{sum(bool(s.blocked) for s in plans)} with held cells (median {held:.0f}), "
        f"{len(listed)} announced rewrites (median {edges:.0f} edges)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=1000)
    parser.add_argument("--stations", type=int, default=20)
    parser.add_argument("--held", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3, help="rounds; least CPU kept")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--fleet", type=int, default=50, help="AGVs of the fleet set (0: none)")
    parser.add_argument(
        "--announce",
        choices=["edges", "ids"],
        default="ids",
        help="name announced edges by their ids (as the balancer does) or by their cells",
    )
    parser.add_argument(
        "--modes",
        nargs="+",
        default=["length", "held", "rewritten", "fleet"],
        help="query sets to run",
    )
    args = parser.parse_args()
    graph = read_map(MAP).to_graph()
    t0 = time.process_time()
    GridSearch(graph)
    build = time.process_time() - t0
    qs = queries(graph, args.queries, args.stations, args.held, args.seed)
    sets = {}
    for mode in args.modes:
        if mode == "fleet":
            if args.fleet:
                sets[mode] = fleet_steps(args.fleet, args.seed)
        else:
            sets[mode] = station_steps(graph, qs, mode, args.seed)
    print(f"index build: {build * 1e3:.1f} ms CPU ({graph.number_of_nodes()} cells)")
    if "fleet" in sets:
        print(describe_fleet(sets["fleet"]))
    print(
        "| query set | queries | nx.astar_path CPU s | fast CPU s | CPU ratio | "
        "nx ms/query | fast ms/query | largest cost difference | success mismatches |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for mode, steps in sets.items():
        r = run_set(graph, mode, steps, args.repeat, args.announce)
        n = r["queries"]
        print(
            f"| {mode} | {n} | {r['nx_s']:.3f} | {r['fast_s']:.3f} | {r['ratio']:.1f}× | "
            f"{1e3 * r['nx_s'] / n:.2f} | {1e3 * r['fast_s'] / n:.3f} | "
            f"{r['worst_diff']:.1e} | {r['success_mismatches']} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
