"""A 10x10 layout consistent with the paper's worked example (Section VI, Fig. 9, Tables 3–5).

The paper does not print the obstacles of Fig. 9, so :func:`search_layout` looks
for them: a seeded random search over 10x10 layouts that keeps the first one with
the best agreement with the paper.  A layout is *consistent* (:func:`layout_report`)
when, with corner cutting on,

* AGV#1's only shortest route A43 -> A48 is the straight row A43-...-A48;
* AGV#2's shortest routes A64 -> A69 are exactly Table 3's
  A64-A54-A45-A46-A57-A68-A69 and Table 5's A64-A74-A85-A86-A77-A68-A69,
  both 3 + 3 sqrt 2 = 7.24 m, and no other route ties with them;
* A* picks Table 3's route on ``length`` and Table 5's on the balanced lengths of
  Table 4, so the example is deterministic without relying on ACO's luck;
* the preset range of segment A43-A44 has ``M_1 = 8`` segments.

Among consistent layouts the search prefers the one whose preset range of
A43-A44 shares most segments with the paper's list (A33-A43, A52-A43, A53-A43,
A54-A43, A43-A44, A44-A53, A44-A54, A44-A45).  That list cannot be matched
exactly: with corner cutting on, A33 free (for A33-A43) makes A33-A44 passable
too.

Two routes of equal length tie, so the unbalanced plan needs a tie-break.  A*
in networkx breaks ties by the order nodes enter its queue, which is fixed by the
graph's construction order, so it is deterministic; :func:`canonical_shortest_route`
states a rule that does not depend on it -- the lexicographically smallest cell
sequence among the shortest routes -- and picks the same route (up first: A54
is row 4 and A74 row 6).

Run ``python -m workshop_sim.experiments.paper_layout`` to repeat the search.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

import networkx as nx

from workshop_sim.core.grid import Cell, GridMap
from workshop_sim.core.seeding import derive_rng
from workshop_sim.planning.astar import astar
from workshop_sim.planning.base import Weight, weight_function
from workshop_sim.policies.load_balancing.balancing import (
    Schedule,
    apply_balanced_lengths,
    balanced_lengths,
    preset_range,
)

SIZE = 10


def cell_of(label: str) -> Cell:
    """The 0-based cell of a paper label ``A{row}{col}`` (1-based).

    Examples
    --------
    >>> cell_of("A43")
    (3, 2)
    """
    if len(label) != 3 or label[0] != "A" or not label[1:].isdigit() or "0" in label[1:]:
        raise ValueError(f"expected a label A<row><col> with digits 1-9, got {label!r}")
    return (int(label[1]) - 1, int(label[2]) - 1)


def label(cell: Sequence[int]) -> str:
    """The paper label of a 0-based cell in rows and columns 0-8.

    Examples
    --------
    >>> label((3, 2))
    'A43'
    """
    r, c = cell
    if not (0 <= r <= 8 and 0 <= c <= 8):
        raise ValueError(f"cell {tuple(cell)} has no one-digit paper label")
    return f"A{r + 1}{c + 1}"


def cells(labels: str) -> list[Cell]:
    """Cells of a dash-separated label route such as ``"A43-A44"``.

    Examples
    --------
    >>> cells("A43-A44")
    [(3, 2), (3, 3)]
    """
    return [cell_of(x) for x in labels.split("-")]


AGV1_ROUTE = cells("A43-A44-A45-A46-A47-A48")
TABLE3_ROUTE = cells("A64-A54-A45-A46-A57-A68-A69")
TABLE5_ROUTE = cells("A64-A74-A85-A86-A77-A68-A69")
PAPER_PRESET_A43_A44 = (
    "A33-A43",
    "A52-A43",
    "A53-A43",
    "A54-A43",
    "A43-A44",
    "A44-A53",
    "A44-A54",
    "A44-A45",
)
#: Cells enclosed by Table 3's and Table 5's routes; a free one opens a shorter or tying route.
CORE = tuple(cells("A55-A56-A65-A66-A67-A75-A76"))
ROUTE_CELLS = tuple(dict.fromkeys(AGV1_ROUTE + TABLE3_ROUTE + TABLE5_ROUTE))


def agv1_schedule(grid: GridMap) -> Schedule:
    """AGV#1 on its straight route at 1 m/T, the schedule the balancer sees (Table 3)."""
    return Schedule.driven(grid, AGV1_ROUTE)


def shortest_routes(
    graph: nx.Graph, start: Cell, goal: Cell, weight: Weight = "length", tol: float = 1e-9
) -> list[list[Cell]]:
    """Every shortest route from ``start`` to ``goal``, lexicographically sorted.

    Lengths within ``tol`` count as equal, so routes that differ only in the
    order of their diagonal and orthogonal steps tie despite float rounding.

    Examples
    --------
    >>> import numpy as np
    >>> g = GridMap(np.zeros((2, 2), dtype=bool)).to_graph()
    >>> shortest_routes(g, (0, 0), (0, 1))
    [[(0, 0), (0, 1)]]
    """
    wf = weight_function(graph, weight)
    to_goal = nx.single_source_dijkstra_path_length(graph, goal, weight=weight)
    if start not in to_goal:
        return []
    best = to_goal[start]
    routes: list[list[Cell]] = []

    def extend(path: list[Cell], used: float) -> None:
        u = path[-1]
        if u == goal:
            routes.append(list(path))
            return
        for v in sorted(graph[u]):
            w = wf(u, v, graph.edges[u, v])
            if v in to_goal and used + w + to_goal[v] <= best + tol and v not in path:
                path.append(v)
                extend(path, used + w)
                path.pop()

    extend([start], 0.0)
    return routes


def canonical_shortest_route(
    graph: nx.Graph, start: Cell, goal: Cell, weight: Weight = "length", tol: float = 1e-9
) -> list[Cell]:
    """The lexicographically smallest of the shortest routes: a tie-break independent of A*.

    Examples
    --------
    >>> import numpy as np
    >>> g = GridMap(np.zeros((3, 3), dtype=bool)).to_graph()
    >>> canonical_shortest_route(g, (1, 0), (1, 2))
    [(1, 0), (1, 1), (1, 2)]
    """
    routes = shortest_routes(graph, start, goal, weight, tol)
    return routes[0] if routes else []


def layout_report(grid: GridMap) -> dict:
    """How well ``grid`` agrees with the paper's example; ``consistent`` says whether it does.

    Returns a dict with ``consistent`` (bool), ``problems`` (list of str),
    ``M1`` (size of A43-A44's preset range), ``preset_A43_A44`` (its segments as
    labels) and ``paper_overlap`` (how many of them the paper lists).
    """
    problems: list[str] = []
    free = all(grid.is_free(c) for c in ROUTE_CELLS)
    if not free:
        return {"consistent": False, "problems": ["a route cell is blocked"]}
    g = grid.to_graph()
    if shortest_routes(g, AGV1_ROUTE[0], AGV1_ROUTE[-1]) != [AGV1_ROUTE]:
        problems.append("AGV#1's straight route is not its only shortest route")
    start, goal = TABLE3_ROUTE[0], TABLE3_ROUTE[-1]
    routes = shortest_routes(g, start, goal)
    if routes != sorted([TABLE3_ROUTE, TABLE5_ROUTE]):
        problems.append(f"AGV#2 has {len(routes)} shortest routes, not exactly Tables 3 and 5")
    if astar(g, start, goal).path != TABLE3_ROUTE:
        problems.append("A* does not pick Table 3's route")
    apply_balanced_lengths(g, balanced_lengths(g, {"AGV1": agv1_schedule(grid)}))
    if shortest_routes(g, start, goal, "balanced_length") != [TABLE5_ROUTE]:
        problems.append("Table 5's route is not the only shortest on the balanced lengths")
    if astar(g, start, goal, weight="balanced_length").path != TABLE5_ROUTE:
        problems.append("A* does not pick Table 5's route on the balanced lengths")
    a, b = AGV1_ROUTE[0], AGV1_ROUTE[1]
    preset = sorted(f"{label(u)}-{label(v)}" for u, v in preset_range(g, a, b))
    paper = {"-".join(sorted(s.split("-"))) for s in PAPER_PRESET_A43_A44}
    if len(preset) != 8:
        problems.append(f"M_1 = {len(preset)}, not 8")
    return {
        "consistent": not problems,
        "problems": problems,
        "M1": len(preset),
        "preset_A43_A44": preset,
        "paper_overlap": len(paper & set(preset)),
    }


def search_layout(
    seed: int = 2024, tries: int = 3000, density: float = 0.3
) -> tuple[GridMap | None, dict]:
    """Seeded random search for a consistent layout (see the module docstring).

    The seven :data:`CORE` cells enclosed by the two routes are obstacles and
    the route cells are free; every other cell is blocked with probability
    ``density``.  Layout ``k`` uses ``derive_rng(seed, "paper-layout", k)``, so a
    result is reproducible by its seed and index alone.

    Returns
    -------
    (GridMap or None, dict)
        The consistent layout with the largest ``paper_overlap`` (the first on
        ties) and its :func:`layout_report` plus ``index`` and ``found`` (how many
        consistent layouts were seen).
    """
    best: tuple[GridMap | None, dict] = (None, {"found": 0})
    found = 0
    for k in range(tries):
        rng = derive_rng(seed, "paper-layout", k)
        blocked = rng.random((SIZE, SIZE)) < density
        for r, c in CORE:
            blocked[r, c] = True
        for r, c in ROUTE_CELLS:
            blocked[r, c] = False
        grid = GridMap(blocked, corner_cutting=True)
        report = layout_report(grid)
        if not report["consistent"]:
            continue
        found += 1
        if best[0] is None or report["paper_overlap"] > best[1]["paper_overlap"]:
            best = (grid, {**report, "index": k})
    best[1]["found"] = found
    return best


def main(argv: Sequence[str] | None = None) -> int:
    """Print the layout found, as a scenario ``map.grid`` block, and its report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--tries", type=int, default=3000)
    parser.add_argument("--density", type=float, default=0.3)
    args = parser.parse_args(argv)
    grid, report = search_layout(args.seed, args.tries, args.density)
    print({k: v for k, v in report.items()})
    if grid is None:
        return 1
    print(grid.to_text().replace("@", "#"))
    return 0 if math.isfinite(report.get("index", math.inf)) else 1


if __name__ == "__main__":
    raise SystemExit(main())
