"""Benchmark of the fast grid search against ``networkx.astar_path`` on the same queries.

Map ``tests/data/warehouse-10-20-10-2-1.map`` (63 x 161, 8-connected).  Station-like
goals: ``--stations`` (default 20) fixed free cells of the largest region; each of the
``--queries`` (default 1,000) queries goes from a random free cell of that region to one of
them.  Three query sets, each run by both searches side by side in this process:

* ``length`` -- geometric lengths, nothing blocked (a first plan under policy ``none``);
* ``held`` -- as above with ``--held`` (default 100) random cells blocked per query, as
  when an AGV re-plans around the cells other AGVs hold;
* ``rewritten`` -- before each query, ``REWRITTEN`` (400) random edges get
  ``balanced_length = length * exp(2u)``, ``u`` uniform in [0, 1), and the previous query's
  edges get their length back, announced with
  :func:`~workshop_sim.planning.grid_search.weights_changed` (as the load balancer's
  incremental rewrite does), plus the held cells.

The baseline is :func:`workshop_sim.planning.astar.astar`, the planner the simulator uses
today (``nx.astar_path`` with the scaled octile heuristic, blocked cells hidden by a
``restricted_view``).  The fast search is :class:`~workshop_sim.planning.grid_search.GridSearch`
with its default ``geometric`` heuristic; its CPU includes the distance tables it builds
(one Dijkstra per station) and, for ``rewritten``, re-reading the weights.  Costs are
compared query by query.  Times are CPU (process) seconds, the least of ``--repeat`` rounds.

Run from the repository root::

    python benchmarks/bench_search.py
    python benchmarks/bench_search.py --queries 200 --repeat 1
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import networkx as nx
import numpy as np

from workshop_sim.movingai import read_map
from workshop_sim.planning.astar import astar
from workshop_sim.planning.grid_search import GridSearch, weights_changed
from workshop_sim.seeding import derive_rng

#: Edges the ``rewritten`` set lengthens per query.
REWRITTEN = 400

MAP = Path(__file__).parents[1] / "tests/data/warehouse-10-20-10-2-1.map"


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


def rewrite(graph: nx.Graph, edges: list, seed: int, k: int, previous: list) -> tuple[list, list]:
    """Lengthen ``REWRITTEN`` random edges as the balancer would; returns them and the
    announcement (edges and the values written to them).

    The previous query's edges get their length back.  Writing the graph is common to both
    searches and not timed; announcing it (:func:`weights_changed`) serves only the fast
    search and is timed on its side, as :func:`~workshop_sim.balancing.apply_balanced_lengths`
    announces every rewrite with its edges and values.
    """
    rng = derive_rng(seed, "bench-search-weights", k)
    touched = [edges[i] for i in rng.choice(len(edges), size=REWRITTEN, replace=False)]
    factors = np.exp(2.0 * rng.random(REWRITTEN))
    written = []
    for u, v in previous:
        data = graph.edges[u, v]
        data["balanced_length"] = data["length"]
        written.append(data["balanced_length"])
    for (u, v), f in zip(touched, factors, strict=True):
        data = graph.edges[u, v]
        data["balanced_length"] = data["length"] * f
        written.append(data["balanced_length"])
    return touched, [previous + touched, written]


def run_set(graph: nx.Graph, qs: list[tuple], mode: str, seed: int, repeat: int) -> dict:
    weight = "length" if mode != "rewritten" else "balanced_length"
    edges = list(graph.edges())
    for _u, _v, data in graph.edges(data=True):
        data["balanced_length"] = data["length"]
    # What the load balancer records, so that the baseline does not scan every edge per plan.
    graph.graph.setdefault("min_weight_ratio", {})["balanced_length"] = 1.0
    best_nx = best_fast = float("inf")
    worst = 0.0
    failures = 0
    for _ in range(repeat):
        # A fresh index per round, so its tables are built inside the timing.
        search = GridSearch(graph)
        cpu_nx = cpu_fast = 0.0
        touched: list = []
        announced = None
        for k, (start, goal, held) in enumerate(qs):
            blocked = held if mode != "length" else frozenset()
            if mode == "rewritten":
                touched, announced = rewrite(graph, edges, seed, k, touched)
            t0 = time.process_time()
            view = nx.restricted_view(graph, blocked, []) if blocked else graph
            ref = astar(view, start, goal, weight=weight)
            t1 = time.process_time()
            if announced is not None:
                weights_changed(graph, "balanced_length", *announced)
            got = search.astar(start, goal, weight=weight, blocked=blocked)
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
        "queries": len(qs),
        "nx_s": best_nx,
        "fast_s": best_fast,
        "ratio": best_nx / best_fast,
        "worst_diff": worst,
        "success_mismatches": failures,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=1000)
    parser.add_argument("--stations", type=int, default=20)
    parser.add_argument("--held", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3, help="rounds; least CPU kept")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--modes", nargs="+", default=["length", "held", "rewritten"], help="query sets to run"
    )
    args = parser.parse_args()
    graph = read_map(MAP).to_graph()
    t0 = time.process_time()
    GridSearch(graph)
    build = time.process_time() - t0
    qs = queries(graph, args.queries, args.stations, args.held, args.seed)
    print(f"index build: {build * 1e3:.1f} ms CPU ({graph.number_of_nodes()} cells)")
    print(
        "| query set | queries | nx.astar_path CPU s | fast CPU s | CPU ratio | "
        "nx ms/query | fast ms/query | largest cost difference | success mismatches |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for mode in args.modes:
        r = run_set(graph, qs, mode, args.seed, args.repeat)
        n = r["queries"]
        print(
            f"| {mode} | {n} | {r['nx_s']:.3f} | {r['fast_s']:.3f} | {r['ratio']:.1f}× | "
            f"{1e3 * r['nx_s'] / n:.2f} | {1e3 * r['fast_s'] / n:.3f} | "
            f"{r['worst_diff']:.1e} | {r['success_mismatches']} |"
        )


if __name__ == "__main__":
    main()
