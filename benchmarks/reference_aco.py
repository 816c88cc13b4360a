"""A straightforward per-ant-loop ACO, kept only as the benchmark's speed and sanity reference.

It implements the same algorithm as :func:`workshop_sim.planning.aco.colony`
(the same variants, heuristic, dead-ant rule, double step, simplification and
pheromone update) the way one would first write it: one ant after the other,
one step after the other, on the networkx graph with dictionaries.  It shares
the simplification and the rho schedules with the package (they are not what
is being compared) but caches nothing.  It draws its random numbers in a
different order, so it gives statistically equivalent, not identical, routes.
"""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np

from workshop_sim.core.grid import Cell
from workshop_sim.planning.aco import (
    GOAL_ETA,
    PAPER_PARAMETERS,
    PHEROMONE_RTOL,
    VARIANTS,
    _step_guards,
)
from workshop_sim.planning.base import PlanResult, Weight, weight_function
from workshop_sim.planning.rho import rho_schedule as make_schedule
from workshop_sim.planning.rho import rho_values
from workshop_sim.planning.simplify import simplify_cells


def reference_colony(
    graph: nx.Graph,
    start: Cell,
    goal: Cell,
    variant: str = "aco-improved",
    weight: Weight = "length",
    rng: np.random.Generator | None = None,
    rho_schedule: str | None = None,
    step_guard: str = "reinforced",
    **params: float,
) -> PlanResult:
    """The colony, one ant at a time (same parameters and defaults as the package's ``colony``)."""
    unknown = set(params) - set(PAPER_PARAMETERS)
    if unknown:
        raise TypeError(f"unknown parameters {sorted(unknown)}")
    p = {**PAPER_PARAMETERS, **params}
    ants, alpha, beta, q, tau0 = (p[k] for k in ("ants", "alpha", "beta", "q", "tau0"))
    var = VARIANTS[variant]
    guards = _step_guards(step_guard)
    rng = np.random.default_rng(0) if rng is None else rng
    wf = weight_function(graph, weight)
    rhos = rho_values(
        make_schedule(
            rho_schedule or var.schedule, rho=p["rho"], rho_max=p["rho_max"], rho_min=p["rho_min"]
        ),
        p["iterations"],
    )

    def key(a: Cell, b: Cell) -> tuple[Cell, Cell]:
        return (a, b) if a <= b else (b, a)

    def seg(a: Cell, b: Cell) -> float | None:
        data = graph.adj[a].get(b)
        return None if data is None else wf(a, b, data)

    def eta(cell: Cell) -> float:
        d = math.hypot(cell[0] - goal[0], cell[1] - goal[1])
        return GOAL_ETA if d == 0 else 1.0 / d

    def may_jump(cur: Cell, mid: Cell, far: Cell, visited: set[Cell]) -> bool:
        if far in visited or far not in graph.adj[mid] or seg(mid, far) is None:
            return False
        new, last = tau[key(mid, far)], tau[key(cur, mid)]
        if "reinforced" in guards:
            if not new > last * (1.0 + PHEROMONE_RTOL):
                return False
        elif not new >= last * (1.0 - PHEROMONE_RTOL):
            return False
        if "closer" in guards and not eta(far) > eta(mid):
            return False
        return (
            "lookahead" not in guards
            or far == goal
            or any(
                v not in visited and v != mid and seg(far, v) is not None for v in graph.adj[far]
            )
        )

    tau = {key(a, b): tau0 for a, b in graph.edges if seg(a, b) is not None}
    history: list[float] = []
    best_len, best_path = math.inf, None
    dead = 0
    for rho_t in rhos:
        found: list[tuple[float, list[Cell]]] = []
        for _ant in range(ants):
            path, visited, cur = [start], {start}, start
            while cur != goal:
                cands = [v for v in graph.adj[cur] if v not in visited and seg(cur, v) is not None]
                weights = [tau[key(cur, v)] ** alpha * eta(v) ** beta for v in cands]
                total = sum(weights)
                if total <= 0.0:
                    dead += 1
                    break
                u, acc, nxt = (1.0 - rng.random()) * total, 0.0, cands[-1]
                for v, w in zip(cands, weights, strict=True):
                    acc += w
                    if acc >= u:
                        nxt = v
                        break
                path.append(nxt)
                visited.add(nxt)
                if var.double_step and nxt != goal:
                    far = (2 * nxt[0] - cur[0], 2 * nxt[1] - cur[1])
                    if may_jump(cur, nxt, far, visited):
                        path.append(far)
                        visited.add(far)
                        nxt = far
                cur = nxt
            if cur != goal:
                continue
            if var.simplify:
                path = simplify_cells(path, seg)
            length = sum(seg(a, b) for a, b in itertools.pairwise(path))
            found.append((length, path))
            if length < best_len:
                best_len, best_path = length, path
        history.append(min((length for length, _ in found), default=math.inf))
        if not found:
            continue  # as in the package: no arrival, no pheromone update
        for k in tau:
            tau[k] *= 1.0 - rho_t
        for length, path in found:
            for a, b in itertools.pairwise(path):
                tau[key(a, b)] += q / length
    stats = {"dead_ants": dead}
    if best_path is None:
        return PlanResult([], math.inf, False, var.name, history, stats)
    return PlanResult(best_path, best_len, True, var.name, history, stats)
