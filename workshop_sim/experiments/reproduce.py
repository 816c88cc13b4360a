"""Reproducing the paper's Tables 1 and 2 (Sections IV–V) with paired statistics.

The protocol is the paper's: 20 x 20 maps with 30 % random obstacles, start and
goal from the paper's MATLAB coordinates, 50 ants, 140 iterations, alpha 1,
beta 7, rho 0.4.  Where the paper ran each variant once per map, every map is
run here with several seeds, and the variants of one (map, seed) pair share the
same ant stream (common random numbers), so their comparison is paired.

Coordinates: the paper gives the start as ``(3, 18)`` and the goal as
``(17, 3)`` in 1-based MATLAB ``(x, y)`` with ``x`` = column and ``y`` = row.
The 0-based ``(row, col)`` cells are therefore ``(y - 1, x - 1)``: start
``(17, 2)`` and goal ``(2, 16)`` (see :func:`paper_cell`).

Randomness: map ``i`` is drawn from the stream ``derive_rng(root, "reproduce",
"map", i)`` (redrawn from the same stream while the goal is unreachable) and
the ants of map ``i``, seed ``s`` from ``derive_rng(root, "reproduce", "ants",
i, s)``.  A result therefore depends only on the root seed and its (map,
seed) indices: the same for any number of worker processes, and the first
maps are the same whatever ``maps`` is.

The pieces live in small modules, all re-exported here:
:mod:`~workshop_sim.experiments.protocol` (maps' constants, variants, table
specs), :mod:`~workshop_sim.experiments.runs` (planner runs and the parallel
sweep), :mod:`~workshop_sim.experiments.comparisons` (paired statistics and
verdicts), :mod:`~workshop_sim.experiments.tables` (rows, columns, CSV and
JSON) and :mod:`~workshop_sim.experiments.report` (Markdown, figures, the
output folder).  This module draws the maps and runs the whole reproduction.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from workshop_sim.core.grid import Cell, random_grid
from workshop_sim.core.seeding import derive_rng
from workshop_sim.experiments.comparisons import (
    compare_variants,
    paper_statistics,
    target_met,
    verdict,
)
from workshop_sim.experiments.protocol import (
    GOAL,
    MAP_COLS,
    MAP_ROWS,
    MAX_REDRAWS,
    OBSTACLE_DENSITY,
    PAPER_GOAL_XY,
    PAPER_PARAMS,
    PAPER_START_XY,
    START,
    TABLE1,
    TABLE2,
    TABLES,
    Comparison,
    ProtocolMap,
    TableSpec,
    Variant,
    paper_cell,
)
from workshop_sim.experiments.report import (
    mean_best_so_far_ratio,
    render_markdown,
    table_figures,
    write_table_outputs,
)
from workshop_sim.experiments.runs import Run, run_protocol, run_variant
from workshop_sim.experiments.stats import reduction
from workshop_sim.experiments.tables import (
    RUN_COLUMNS,
    TableResult,
    table_columns,
    table_rows,
    timing_columns,
    write_csv,
)
from workshop_sim.planning.astar import astar

__all__ = [
    "FINGERPRINT_MODULES",
    "GOAL",
    "MAP_COLS",
    "MAP_ROWS",
    "MAX_REDRAWS",
    "OBSTACLE_DENSITY",
    "PAPER_GOAL_XY",
    "PAPER_PARAMS",
    "PAPER_START_XY",
    "RUN_COLUMNS",
    "START",
    "TABLE1",
    "TABLE2",
    "TABLES",
    "Comparison",
    "ProtocolMap",
    "Run",
    "TableResult",
    "TableSpec",
    "Variant",
    "code_fingerprint",
    "compare_variants",
    "draw_map",
    "draw_maps",
    "mean_best_so_far_ratio",
    "paper_cell",
    "paper_statistics",
    "random_grid",
    "reduction",
    "render_markdown",
    "reproduce_table",
    "run_protocol",
    "run_variant",
    "table_columns",
    "table_figures",
    "table_rows",
    "target_met",
    "timing_columns",
    "verdict",
    "write_csv",
    "write_table_outputs",
]


# The maps are drawn here, not in protocol.py, because callers (and tests) replace
# ``reproduce.random_grid`` to force redraws.
def draw_map(
    index: int,
    root_seed: int,
    corner_cutting: bool = False,
    start: Cell = START,
    goal: Cell = GOAL,
) -> ProtocolMap:
    """Map ``index`` (1-based) of the protocol: redrawn until ``goal`` is reachable from ``start``.

    Examples
    --------
    >>> m = draw_map(1, root_seed=0)
    >>> m.grid.shape, m.grid.is_free(START), m.grid.is_free(GOAL), m.optimum_length > 0
    ((20, 20), True, True, True)
    """
    rng = derive_rng(root_seed, "reproduce", "map", index)
    for redraws in range(MAX_REDRAWS + 1):
        grid = random_grid(
            MAP_ROWS,
            MAP_COLS,
            OBSTACLE_DENSITY,
            rng,
            keep_free=(start, goal),
            corner_cutting=corner_cutting,
        )
        best = astar(grid.to_graph(), start, goal)
        if best.success:
            return ProtocolMap(index, grid, redraws, best.length, best.path)
    raise RuntimeError(f"map {index}: no reachable goal after {MAX_REDRAWS} redraws")


def draw_maps(n: int, root_seed: int, corner_cutting: bool = False) -> list[ProtocolMap]:
    """Maps ``1 .. n`` of the protocol (see :func:`draw_map`).

    Examples
    --------
    >>> [m.index for m in draw_maps(3, root_seed=0)]
    [1, 2, 3]
    """
    return [draw_map(i, root_seed, corner_cutting) for i in range(1, n + 1)]


def reproduce_table(
    table: str,
    maps: int = 15,
    seeds: int = 10,
    root_seed: int = 0,
    out_dir: str | Path | None = None,
    corner_cutting: bool = False,
    jobs: int = 1,
    iterations: int = 140,
    ablation: bool = False,
    progress: bool | None = None,
    ants: int = 50,
) -> TableResult:
    """Reproduce the paper's Table 1 or Table 2 and, if ``out_dir`` is given, write its files.

    Parameters
    ----------
    table : {"table1", "table2"}
        Table 1 compares CACO, CACOS and CACOIS; Table 2 MNCTACO and MNCTACOIPVC.
    maps, seeds : int
        Number of random maps (the paper: 15) and of seeds per map and variant.
    root_seed : int
        Root of every random stream; another value gives other maps.
    out_dir : path, optional
        Folder to write (atomically): ``TABLE.csv``, ``TABLE.md``, ``TABLE.json``,
        ``TABLE_runs.csv``, the maps as ``maps/mapNN.map`` and the figures.
    corner_cutting : bool
        Let diagonal moves pass blocked corners (the classic MATLAB code's rule).
    jobs : int
        Worker processes; the results do not depend on it.
    iterations, ants : int
        Colony size and length (the paper: 140 and 50).
    ablation : bool
        Also run the table's ablation: Table 1, CACOIS under each double-step
        guard of the colony (``paper``, ``reinforced``, ``lookahead``,
        ``closer``); Table 2, the adaptive colony under the constant, falling,
        literal and rising rho schedules.
    progress : bool or None
        tqdm progress bar; ``None`` shows it only when stderr is a terminal.

    Returns
    -------
    TableResult

    Examples
    --------
    >>> res = reproduce_table("table2", maps=1, seeds=1, iterations=3, ants=5)
    >>> [row["No."] for row in res.rows]
    [1, 'Average value']
    >>> res.total_redraws >= 0 and not res.errors
    True
    """
    if table not in TABLES:
        raise ValueError(f"unknown table {table!r}; choose from {', '.join(TABLES)}")
    if maps < 1 or seeds < 1 or iterations < 1 or ants < 1 or jobs < 1:
        raise ValueError("maps, seeds, iterations, ants and jobs must all be at least 1")
    spec = TABLES[table]
    t0 = time.perf_counter()
    protocol_maps = draw_maps(maps, root_seed, corner_cutting)
    variants = spec.variants + (spec.ablation if ablation else ())
    runs = run_protocol(
        protocol_maps,
        variants,
        seeds,
        root_seed,
        corner_cutting=corner_cutting,
        jobs=jobs,
        ants=ants,
        iterations=iterations,
        progress=progress,
        desc=table,
    )
    columns = table_columns(spec.variants, spec.comparisons)
    rows = table_rows(runs, protocol_maps, spec.variants, spec.comparisons)
    statistics: dict[str, Any] = _statistics(runs, spec.all_comparisons, root_seed, "column")
    result = TableResult(
        spec=spec,
        config=_config(spec, maps, seeds, root_seed, corner_cutting, iterations, ants, ablation),
        maps=protocol_maps,
        runs=runs,
        columns=columns,
        rows=rows,
        statistics=statistics,
        jobs=jobs,
    )
    if ablation:
        abl_comparisons = tuple(
            Comparison(f"RP_{v.column}", spec.ablation_baseline, v.column)
            for v in spec.ablation
            if v.column != spec.ablation_baseline
        )
        result.ablation_columns = table_columns(spec.ablation, abl_comparisons)
        result.ablation_rows = table_rows(runs, protocol_maps, spec.ablation, abl_comparisons)
        statistics["ablation"] = _statistics(
            runs, abl_comparisons, root_seed, "improved", "ablation"
        )
    result.elapsed_s = time.perf_counter() - t0
    if out_dir is not None:
        write_table_outputs(result, out_dir)
    return result


def _statistics(
    runs: Sequence[Run], comparisons: Iterable[Comparison], root_seed: int, key: str, *stream: str
) -> dict[str, Any]:
    """Paired statistics per comparison, keyed by its ``key`` attribute.

    Each comparison's bootstrap draws from its own stream, named after that key, so adding
    a comparison leaves the others' intervals unchanged.
    """
    return {
        getattr(c, key): compare_variants(
            runs,
            c.baseline,
            c.improved,
            derive_rng(root_seed, "reproduce", "bootstrap", *stream, getattr(c, key)),
        )
        for c in comparisons
    }


#: Modules whose source decides the numbers (and files) of a reproduction.
FINGERPRINT_MODULES = (
    "workshop_sim.core.grid",
    "workshop_sim.core.seeding",
    "workshop_sim.planning.base",
    "workshop_sim.planning.astar",
    "workshop_sim.planning.aco",
    "workshop_sim.planning.simplify",
    "workshop_sim.planning.rho",
    "workshop_sim.experiments.protocol",
    "workshop_sim.experiments.runs",
    "workshop_sim.experiments.comparisons",
    "workshop_sim.experiments.tables",
    "workshop_sim.experiments.report",
    "workshop_sim.experiments.reproduce",
    "workshop_sim.experiments.stats",
)


def code_fingerprint(modules: Sequence[str] = FINGERPRINT_MODULES) -> str:
    """A short SHA-256 of the source of ``modules``: which code produced a set of numbers.

    Two reproductions with the same arguments and the same fingerprint give the
    same numbers; a different fingerprint explains why they may not.

    Examples
    --------
    >>> len(code_fingerprint()), code_fingerprint() == code_fingerprint()
    (16, True)
    """
    import hashlib
    import importlib
    import inspect

    digest = hashlib.sha256()
    for name in modules:
        digest.update(name.encode())
        digest.update(inspect.getsource(importlib.import_module(name)).encode())
    return digest.hexdigest()[:16]


def _config(spec, maps, seeds, root_seed, corner_cutting, iterations, ants, ablation):
    variants = spec.variants + (spec.ablation if ablation else ())
    return {
        "table": spec.name,
        "maps": maps,
        "seeds": seeds,
        "root_seed": root_seed,
        "corner_cutting": corner_cutting,
        "connectivity": 8,
        "map_size": [MAP_ROWS, MAP_COLS],
        "obstacle_density": OBSTACLE_DENSITY,
        "start": list(START),
        "goal": list(GOAL),
        "paper_start_xy": list(PAPER_START_XY),
        "paper_goal_xy": list(PAPER_GOAL_XY),
        "ants": ants,
        "iterations": iterations,
        "params": PAPER_PARAMS,
        "ablation": ablation,
        "code_fingerprint": code_fingerprint(),
        "variants": {
            v.column: {"planner": v.planner, "params": dict(v.params), "description": v.description}
            for v in variants
        },
    }
