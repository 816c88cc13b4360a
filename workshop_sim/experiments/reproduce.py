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
"""

from __future__ import annotations

import csv
import math
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from workshop_sim.experiments.stats import (
    bootstrap_reduction_ci,
    complete_pairs,
    mean_ci,
    paired_wilcoxon,
    reduction,
)
from workshop_sim.grid import Cell, GridMap, random_grid
from workshop_sim.planning import plan
from workshop_sim.planning.astar import astar
from workshop_sim.results import atomic_output_dir, write_json
from workshop_sim.seeding import derive_rng


def paper_cell(x: int, y: int) -> Cell:
    """The 0-based ``(row, col)`` cell of the paper's 1-based MATLAB point ``(x, y)``.

    Examples
    --------
    >>> paper_cell(3, 18), paper_cell(17, 3)
    ((17, 2), (2, 16))
    """
    return (y - 1, x - 1)


#: The paper's start and goal as printed, 1-based ``(x, y)``.
PAPER_START_XY: tuple[int, int] = (3, 18)
PAPER_GOAL_XY: tuple[int, int] = (17, 3)
START: Cell = paper_cell(*PAPER_START_XY)
GOAL: Cell = paper_cell(*PAPER_GOAL_XY)

#: The paper's parameters for every variant (Section IV-B); ``rho_max``/``rho_min`` for eq. 6.
PAPER_PARAMS: dict[str, float] = {
    "alpha": 1.0,
    "beta": 7.0,
    "rho": 0.4,
    "q": 1.0,
    "rho_max": 0.9,
    "rho_min": 0.1,
}
MAP_ROWS = MAP_COLS = 20
OBSTACLE_DENSITY = 0.3
#: A map is redrawn at most this often before the protocol gives up (never reached at 30 %).
MAX_REDRAWS = 1000


@dataclass(frozen=True)
class Variant:
    """One column of a table: a planner configuration.

    ``planner`` is a registry name of :func:`workshop_sim.planning.plan` and
    ``params`` are extra keywords for it (on top of :data:`PAPER_PARAMS`).
    """

    column: str
    planner: str
    params: tuple[tuple[str, Any], ...] = ()
    description: str = ""

    @property
    def key(self) -> tuple[str, tuple[tuple[str, Any], ...]]:
        """What makes two columns the same computation (run once, reported twice)."""
        return (self.planner, tuple(sorted(self.params)))


@dataclass(frozen=True)
class Comparison:
    """``improved`` against ``baseline``: a paper column ``100 (1 - improved / baseline)``.

    Comparisons the paper did not print (e.g. CACOS vs CACO) are labelled
    ``"IMPROVED vs BASELINE"`` and get statistics but no CSV column.
    """

    column: str
    baseline: str
    improved: str


@dataclass(frozen=True)
class TableSpec:
    """What one of the paper's tables compares and what the paper reported (per map, averages)."""

    name: str
    title: str
    variants: tuple[Variant, ...]
    comparisons: tuple[Comparison, ...]
    paper_columns: dict[str, tuple[float, ...]]
    paper_average: tuple[float, ...]
    figure: str
    extra_comparisons: tuple[Comparison, ...] = ()
    #: ``ablation=True``: more configurations, compared with ``ablation_baseline``.
    ablation: tuple[Variant, ...] = ()
    ablation_baseline: str = ""
    ablation_title: str = ""

    @property
    def all_comparisons(self) -> tuple[Comparison, ...]:
        return self.comparisons + self.extra_comparisons


TABLE1 = TableSpec(
    name="table1",
    title="Simulation of the ACO algorithm with adaptive search step length",
    variants=(
        Variant("CACO", "aco", (), "classic ACO (eqs. 1-5)"),
        Variant("CACOS", "aco-simplify", (), "classic + path simplification (Alg. 2)"),
        # Step + simplification without eq. 6 is the improved colony with a constant rho;
        # the double step's test is the paper's literal one, not the colony's default guard.
        Variant(
            "CACOIS",
            "aco-improved",
            (("rho_schedule", "constant"), ("step_guard", "paper")),
            "adaptive step length (Alg. 1 as printed) + simplification (Alg. 2), constant rho 0.4",
        ),
    ),
    comparisons=(
        Comparison("RPC1", "CACO", "CACOIS"),
        Comparison("RPNCT2", "CACOS", "CACOIS"),
    ),
    paper_columns={
        "CACO": (17, 23, 21, 22, 21, 22, 20, 17, 24, 14, 15, 16, 14, 16, 29),
        "CACOS": (12, 12, 12, 20, 12, 17, 12, 14, 12, 13, 9, 11, 11, 11, 13),
        "CACOIS": (9, 9, 13, 13, 10, 10, 11, 10, 11, 10, 11, 10, 9, 15, 12),
    },
    paper_average=(19.4, 12.73, 10.87, 43.97, 14.61),
    figure="fig5",
    extra_comparisons=(Comparison("CACOS vs CACO", "CACO", "CACOS"),),
    ablation=tuple(
        Variant(
            guard,
            "aco-improved",
            (("rho_schedule", "constant"), ("step_guard", guard)),
            f"CACOIS with step_guard={guard!r}",
        )
        for guard in ("paper", "reinforced", "lookahead", "closer")
    ),
    ablation_baseline="paper",
    ablation_title="double-step guards of CACOIS",
)

TABLE2 = TableSpec(
    name="table2",
    title="Simulation of the improved ACO algorithm with adaptive pheromone volatilization",
    variants=(
        Variant("MNCTACO", "aco", (), "classic ACO, constant rho 0.4"),
        Variant(
            "MNCTACOIPVC",
            "aco-adaptive",
            (("rho_schedule", "falling"),),
            "adaptive rho (eq. 6, falling from rho_max to rho_min)",
        ),
    ),
    comparisons=(Comparison("RPMNCT", "MNCTACO", "MNCTACOIPVC"),),
    ablation=tuple(
        Variant(name, "aco-adaptive", (("rho_schedule", name),), f"adaptive colony, {name} rho")
        for name in ("constant", "falling", "literal", "rising")
    ),
    ablation_baseline="constant",
    ablation_title="rho schedules of the adaptive colony",
    paper_columns={
        "MNCTACO": (18, 19, 18, 24, 16, 14, 18, 23, 15, 17, 20, 14, 17, 20, 22),
        "MNCTACOIPVC": (7, 7, 7, 9, 12, 5, 6, 8, 8, 8, 6, 5, 7, 7, 10),
    },
    paper_average=(18.33, 7.47, 59.25),
    figure="fig7",
)

TABLES: dict[str, TableSpec] = {"table1": TABLE1, "table2": TABLE2}

# -- maps ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ProtocolMap:
    """One random map of the protocol, with its A* optimum.

    ``index`` is 1-based like the paper's ``No.``; ``redraws`` counts the maps
    drawn and rejected (goal unreachable) before this one.
    """

    index: int
    grid: GridMap
    redraws: int
    optimum_length: float
    optimum_path: list[Cell]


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


# -- runs ---------------------------------------------------------------------------


@dataclass
class Run:
    """One planner run: a variant on a map with a seed.

    ``first_best`` / ``last_change`` are the two convergence iterations
    (1-based, ``nan`` when no ant ever arrived).  ``ms_per_iteration`` and
    ``cpu_ms_per_iteration`` are measured times and the only fields that vary
    between identical runs.
    """

    map: int
    seed: int
    variant: str
    planner: str
    success: bool
    length: float
    optimum_length: float
    first_best: float
    last_change: float
    dead_ants: int
    ant_walks: int
    ms_per_iteration: float
    cpu_ms_per_iteration: float
    error: str = ""
    path: list[Cell] = field(default_factory=list, repr=False)
    history: list[float] = field(default_factory=list, repr=False)

    @property
    def length_ratio(self) -> float:
        """Path length over the A* optimum (``nan`` on failure)."""
        return self.length / self.optimum_length if self.success else math.nan

    @property
    def found_optimum(self) -> bool:
        """Whether the run's path is as short as A*'s (up to rounding)."""
        return self.success and self.length <= self.optimum_length * (1.0 + 1e-9)

    @property
    def dead_ant_rate(self) -> float:
        """Share of all ant walks (ants x iterations) that died in a dead end."""
        return self.dead_ants / self.ant_walks if self.ant_walks else math.nan


@dataclass(frozen=True)
class _Unit:
    """Everything a worker process needs for one (map, seed) pair."""

    map_index: int
    seed_index: int
    blocked: np.ndarray
    corner_cutting: bool
    optimum_length: float
    root_seed: int
    variants: tuple[Variant, ...]
    ants: int
    iterations: int


def _iteration(stats: Mapping[str, Any], key: str) -> float:
    value = stats.get(key)
    return math.nan if value is None else float(value)


def run_variant(
    variant: Variant,
    graph,
    start: Cell,
    goal: Cell,
    rng: np.random.Generator,
    ants: int = 50,
    iterations: int = 140,
):
    """Plan with ``variant`` under the paper's parameters; returns the ``PlanResult``.

    Examples
    --------
    >>> import numpy as np
    >>> from workshop_sim.grid import GridMap
    >>> g = GridMap(np.zeros((3, 3), dtype=bool)).to_graph()
    >>> r = run_variant(TABLE1.variants[0], g, (0, 0), (2, 2), np.random.default_rng(0),
    ...                 ants=4, iterations=3)
    >>> r.success, len(r.history)
    (True, 3)
    """
    params = {**PAPER_PARAMS, "ants": ants, "iterations": iterations, **dict(variant.params)}
    return plan(graph, start, goal, planner=variant.planner, rng=rng, **params)


def _run_unit(unit: _Unit) -> list[Run]:
    """All variants on one (map, seed) pair, each from the same ant stream."""
    graph = GridMap(unit.blocked, corner_cutting=unit.corner_cutting).to_graph()
    done: dict[tuple, Run] = {}
    runs = []
    for variant in unit.variants:
        if variant.key in done:
            runs.append(_relabel(done[variant.key], variant.column))
            continue
        rng = derive_rng(unit.root_seed, "reproduce", "ants", unit.map_index, unit.seed_index)
        wall, cpu = time.perf_counter(), time.process_time()
        error = ""
        try:
            res = run_variant(variant, graph, START, GOAL, rng, unit.ants, unit.iterations)
        except Exception as exc:  # recorded in the result so one failure does not sink a sweep
            res, error = None, f"{type(exc).__name__}: {exc}"
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        stats = res.stats if res is not None else {}
        run = Run(
            map=unit.map_index,
            seed=unit.seed_index,
            variant=variant.column,
            planner=variant.planner,
            success=bool(res is not None and res.success),
            length=float(res.length) if res is not None else math.inf,
            optimum_length=unit.optimum_length,
            first_best=_iteration(stats, "convergence_iteration_first_best"),
            last_change=_iteration(stats, "convergence_iteration_last_change"),
            dead_ants=int(stats.get("dead_ants", 0)),
            ant_walks=unit.ants * unit.iterations,
            ms_per_iteration=1000.0 * wall / unit.iterations,
            cpu_ms_per_iteration=1000.0 * cpu / unit.iterations,
            error=error,
            path=list(res.path) if res is not None else [],
            history=[float(h) for h in (res.history or [])] if res is not None else [],
        )
        done[variant.key] = run
        runs.append(run)
    return runs


def _relabel(run: Run, column: str) -> Run:
    return Run(**{**run.__dict__, "variant": column})


def _progress_bar(total: int, desc: str, progress: bool | None):
    from tqdm import tqdm

    enabled = sys.stderr.isatty() if progress is None else bool(progress)
    return tqdm(total=total, desc=desc, unit="run", disable=not enabled, file=sys.stderr)


def run_protocol(
    maps: Sequence[ProtocolMap],
    variants: Sequence[Variant],
    seeds: int,
    root_seed: int,
    corner_cutting: bool = False,
    jobs: int = 1,
    ants: int = 50,
    iterations: int = 140,
    progress: bool | None = None,
    desc: str = "reproduce",
) -> list[Run]:
    """Run every variant on every map with ``seeds`` seeds; runs ordered by (map, seed, variant).

    ``jobs > 1`` spreads the (map, seed) pairs over that many processes; the
    result does not depend on ``jobs``.  ``progress`` shows a tqdm bar: ``None``
    means only when standard error is a terminal.
    """
    units = [
        _Unit(
            m.index,
            s,
            np.asarray(m.grid.blocked),
            corner_cutting,
            m.optimum_length,
            root_seed,
            tuple(variants),
            ants,
            iterations,
        )
        for m in maps
        for s in range(1, seeds + 1)
    ]
    results: dict[tuple[int, int], list[Run]] = {}
    with _progress_bar(len(units) * len(variants), desc, progress) as bar:
        if jobs <= 1:
            for unit in units:
                results[unit.map_index, unit.seed_index] = _run_unit(unit)
                bar.update(len(variants))
        else:
            pool = ProcessPoolExecutor(max_workers=jobs)
            try:
                futures = {pool.submit(_run_unit, u): (u.map_index, u.seed_index) for u in units}
                for fut in as_completed(futures):
                    results[futures[fut]] = fut.result()
                    bar.update(len(variants))
            except BaseException:
                # Ctrl-C or a crash: drop the queued pairs instead of finishing them first.
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown()
    return [run for key in sorted(results) for run in results[key]]


# -- tables -------------------------------------------------------------------------


def _nanmean(values: Iterable[float]) -> float:
    x = np.asarray(list(values), dtype=float)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else math.nan


def table_columns(variants: Sequence[Variant], comparisons: Sequence[Comparison]) -> list[str]:
    """The CSV columns: the paper's, then the optimum and redraws, then ours per variant.

    Examples
    --------
    >>> table_columns(TABLE2.variants, TABLE2.comparisons)[:4]
    ['No.', 'MNCTACO', 'MNCTACOIPVC', 'RPMNCT']
    """
    cols = ["No.", *(v.column for v in variants), *(c.column for c in comparisons)]
    cols += ["optimum_length", "redraws"]
    for v in variants:
        cols += [
            f"{v.column}_last_change",
            f"{v.column}_length_ratio",
            f"{v.column}_optimum_rate",
            f"{v.column}_success_rate",
            f"{v.column}_dead_ant_rate",
            f"{v.column}_ms_per_iteration",
        ]
    return cols


#: Columns holding measured times: the only ones that differ between identical runs.
def timing_columns(columns: Iterable[str]) -> list[str]:
    """The columns of ``columns`` that hold wall-clock times.

    Examples
    --------
    >>> timing_columns(["CACO", "CACO_ms_per_iteration"])
    ['CACO_ms_per_iteration']
    """
    return [c for c in columns if c.endswith("ms_per_iteration")]


def table_rows(
    runs: Sequence[Run],
    maps: Sequence[ProtocolMap],
    variants: Sequence[Variant],
    comparisons: Sequence[Comparison],
) -> list[dict[str, Any]]:
    """One row per map (means over seeds), then the paper's ``Average value`` row.

    The convergence columns use the first-best definition and average over
    the seeds that found a path.  A reduction column is
    ``100 (1 - improved / baseline)`` of the row's means; in the average row
    it is taken of the column averages, as the paper does (e.g. 43.97 % =
    1 - 10.87 / 19.4).
    """
    by_key: dict[tuple[int, str], list[Run]] = {}
    for r in runs:
        by_key.setdefault((r.map, r.variant), []).append(r)
    rows = []
    for m in maps:
        row: dict[str, Any] = {"No.": m.index}
        for v in variants:
            rs = by_key.get((m.index, v.column), [])
            row[v.column] = _nanmean(r.first_best for r in rs)
            row[f"{v.column}_last_change"] = _nanmean(r.last_change for r in rs)
            row[f"{v.column}_length_ratio"] = _nanmean(r.length_ratio for r in rs)
            row[f"{v.column}_optimum_rate"] = _nanmean(float(r.found_optimum) for r in rs)
            row[f"{v.column}_success_rate"] = _nanmean(float(r.success) for r in rs)
            row[f"{v.column}_dead_ant_rate"] = _nanmean(r.dead_ant_rate for r in rs)
            row[f"{v.column}_ms_per_iteration"] = _nanmean(r.ms_per_iteration for r in rs)
        for c in comparisons:
            row[c.column] = reduction(row[c.baseline], row[c.improved])
        row["optimum_length"] = m.optimum_length
        row["redraws"] = m.redraws
        rows.append(row)
    average: dict[str, Any] = {"No.": "Average value"}
    for key in rows[0] if rows else []:
        if key != "No.":
            average[key] = _nanmean(row[key] for row in rows)
    for c in comparisons:
        average[c.column] = reduction(average[c.baseline], average[c.improved])
    rows.append(average)
    return rows


def _cell_text(value: Any) -> str:
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return "" if not math.isfinite(value) else f"{float(value):.6f}"
    return str(value)


def write_csv(path: str | Path, columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> None:
    """Write ``rows`` as CSV with a fixed column order and 6-decimal floats (empty = no value)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for row in rows:
            w.writerow([_cell_text(row.get(c, "")) for c in columns])


RUN_COLUMNS = (
    "map",
    "seed",
    "variant",
    "planner",
    "success",
    "length",
    "optimum_length",
    "length_ratio",
    "found_optimum",
    "first_best",
    "last_change",
    "dead_ants",
    "dead_ant_rate",
    "ms_per_iteration",
    "cpu_ms_per_iteration",
    "error",
)


def _run_row(run: Run) -> dict[str, Any]:
    row = {c: getattr(run, c) for c in RUN_COLUMNS}
    row["length"] = run.length if run.success else math.nan
    return row


# -- statistics ---------------------------------------------------------------------


def _paired_values(runs: Sequence[Run], column: str, attr: str) -> dict[tuple[int, int], float]:
    return {(r.map, r.seed): float(getattr(r, attr)) for r in runs if r.variant == column}


def compare_variants(
    runs: Sequence[Run],
    baseline: str,
    improved: str,
    rng: np.random.Generator,
) -> dict[str, Any]:
    """Paired statistics of ``improved`` against ``baseline`` over maps x seeds.

    For both convergence definitions and for length / optimum: the means with
    95 % t intervals over per-map means, the Wilcoxon signed-rank test over all
    map x seed pairs and over per-map means, and for convergence the reduction
    in percent with a 95 % bootstrap interval that resamples maps.
    """
    out: dict[str, Any] = {"baseline": baseline, "improved": improved}
    for metric, attr in (
        ("first_best", "first_best"),
        ("last_change", "last_change"),
        ("length_ratio", "length_ratio"),
    ):
        a = _paired_values(runs, baseline, attr)
        b = _paired_values(runs, improved, attr)
        keys = sorted(set(a) & set(b))
        x = [a[k] for k in keys]
        y = [b[k] for k in keys]
        maps = sorted({k[0] for k in keys})
        xm = [_nanmean(a[k] for k in keys if k[0] == m) for m in maps]
        ym = [_nanmean(b[k] for k in keys if k[0] == m) for m in maps]
        pairs = paired_wilcoxon(x, y)
        by_map = paired_wilcoxon(xm, ym)
        entry: dict[str, Any] = {
            "baseline_mean_ci": list(mean_ci(xm)),
            "improved_mean_ci": list(mean_ci(ym)),
            "difference_mean_ci": list(mean_ci(np.subtract(xm, ym))),
            "wilcoxon_pairs": pairs.__dict__,
            "wilcoxon_maps": by_map.__dict__,
            "improved_lower_in": int(np.sum(np.less(*complete_pairs(y, x)))),
            "improved_higher_in": int(np.sum(np.greater(*complete_pairs(y, x)))),
        }
        if metric != "length_ratio":
            entry["reduction_ci"] = list(bootstrap_reduction_ci(xm, ym, rng))
        out[metric] = entry
    return out


def target_met(comparison: Mapping[str, Any], alpha: float = 0.01) -> bool:
    """Whether ``improved`` converges sooner (paired ``p < alpha``) at equal or better length.

    "Fewer" is a positive mean difference (baseline - improved) of first-best
    iterations with Wilcoxon p over map x seed pairs below ``alpha``; "equal
    or better length" is a mean length / optimum not above the baseline's.
    """
    conv = comparison["first_best"]
    length = comparison["length_ratio"]
    fewer = conv["difference_mean_ci"][0] > 0 and conv["wilcoxon_pairs"]["p_value"] < alpha
    not_longer = length["improved_mean_ci"][0] <= length["baseline_mean_ci"][0] + 1e-12
    return bool(fewer and not_longer)


def verdict(comparison: Mapping[str, Any], alpha: float = 0.01) -> str:
    """One sentence on convergence (first best) and length of ``improved`` against ``baseline``.

    Examples
    --------
    >>> comp = {"baseline": "A", "improved": "B",
    ...         "first_best": {"difference_mean_ci": [3.0, 1.0, 5.0],
    ...                        "wilcoxon_pairs": {"p_value": 0.001}},
    ...         "length_ratio": {"baseline_mean_ci": [1.02, 1.0, 1.04],
    ...                          "improved_mean_ci": [1.01, 1.0, 1.02],
    ...                          "wilcoxon_pairs": {"p_value": 0.2}}}
    >>> v = verdict(comp)
    >>> v.startswith("B converges sooner than A (first best, p = 0.0010) at equal or better")
    True
    >>> v.endswith("(1.0100 vs 1.0200, p = 0.2000): target met.")
    True
    """
    conv, length = comparison["first_best"], comparison["length_ratio"]
    p = conv["wilcoxon_pairs"]["p_value"]
    diff = conv["difference_mean_ci"][0]
    if p < alpha:
        speed = "converges sooner than" if diff > 0 else "converges later than"
    else:
        speed = "converges neither significantly sooner nor later than"
    b, i = length["baseline_mean_ci"][0], length["improved_mean_ci"][0]
    shape = "equal or better" if i <= b + 1e-12 else "worse"
    return (
        f"{comparison['improved']} {speed} {comparison['baseline']} "
        f"(first best, p = {_fmt_p(p)}) at {shape} mean length / optimum "
        f"({i:.4f} vs {b:.4f}, p = {_fmt_p(length['wilcoxon_pairs']['p_value'])}): "
        f"target {'met' if target_met(comparison, alpha) else 'not met'}."
    )


def paper_statistics(spec: TableSpec) -> list[dict[str, Any]]:
    """The same Wilcoxon test applied to the paper's own 15 rows (one run per map).

    Examples
    --------
    >>> s = paper_statistics(TABLE2)[0]
    >>> s["baseline"], s["improved"], s["p_value"] < 0.001
    ('MNCTACO', 'MNCTACOIPVC', True)
    """
    out = []
    for c in spec.all_comparisons:
        t = paired_wilcoxon(spec.paper_columns[c.baseline], spec.paper_columns[c.improved])
        out.append({"baseline": c.baseline, "improved": c.improved, **t.__dict__})
    return out


# -- the whole reproduction ---------------------------------------------------------


@dataclass
class TableResult:
    """Everything :func:`reproduce_table` computed; the files are rendered from it."""

    spec: TableSpec
    config: dict[str, Any]
    maps: list[ProtocolMap]
    runs: list[Run]
    columns: list[str]
    rows: list[dict[str, Any]]
    statistics: dict[str, Any]
    ablation_columns: list[str] = field(default_factory=list)
    ablation_rows: list[dict[str, Any]] = field(default_factory=list)
    elapsed_s: float = math.nan
    jobs: int = 1

    @property
    def errors(self) -> list[Run]:
        """Runs whose planner raised (recorded, not re-raised)."""
        return [r for r in self.runs if r.error]

    @property
    def total_redraws(self) -> int:
        return sum(m.redraws for m in self.maps)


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
    statistics: dict[str, Any] = {
        c.column: compare_variants(
            runs, c.baseline, c.improved, derive_rng(root_seed, "reproduce", "bootstrap", c.column)
        )
        for c in spec.all_comparisons
    }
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
        statistics["ablation"] = {
            c.improved: compare_variants(
                runs,
                c.baseline,
                c.improved,
                derive_rng(root_seed, "reproduce", "bootstrap", "ablation", c.improved),
            )
            for c in abl_comparisons
        }
    result.elapsed_s = time.perf_counter() - t0
    if out_dir is not None:
        write_table_outputs(result, out_dir)
    return result


#: Modules whose source decides the numbers of a reproduction.
FINGERPRINT_MODULES = (
    "workshop_sim.grid",
    "workshop_sim.seeding",
    "workshop_sim.planning.base",
    "workshop_sim.planning.astar",
    "workshop_sim.planning.aco",
    "workshop_sim.planning.simplify",
    "workshop_sim.planning.rho",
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


def write_table_outputs(result: TableResult, out_dir: str | Path) -> Path:
    """Write the CSV, Markdown, JSON, per-run CSV, maps and figures of ``result`` into ``out_dir``.

    Everything except the ``*ms_per_iteration`` columns (and the timing
    lines of the Markdown) is byte-identical for the same arguments.
    """
    from workshop_sim.movingai import write_map

    name = result.spec.name
    with atomic_output_dir(out_dir) as tmp:
        write_csv(tmp / f"{name}.csv", result.columns, result.rows)
        write_csv(tmp / f"{name}_runs.csv", RUN_COLUMNS, (_run_row(r) for r in result.runs))
        if result.ablation_rows:
            write_csv(tmp / f"{name}_ablation.csv", result.ablation_columns, result.ablation_rows)
        write_json(tmp / f"{name}.json", _summary(result))
        (tmp / f"{name}.md").write_text(render_markdown(result))
        (tmp / "maps").mkdir()
        for m in result.maps:
            write_map(m.grid, tmp / "maps" / f"map{m.index:02d}.map")
        for fname, fig in table_figures(result).items():
            fig.savefig(tmp / fname, dpi=110)
            _close(fig)
    return Path(out_dir)


def _close(fig) -> None:
    import matplotlib.pyplot as plt

    plt.close(fig)


def _summary(result: TableResult) -> dict[str, Any]:
    det = [c for c in result.columns if c not in timing_columns(result.columns)]
    return {
        "config": result.config,
        "redraws": {"total": result.total_redraws, "per_map": [m.redraws for m in result.maps]},
        "rows": [{c: row.get(c) for c in det} for row in result.rows],
        "statistics": result.statistics,
        "paper": {
            "average": list(result.spec.paper_average),
            "wilcoxon": paper_statistics(result.spec),
        },
        "errors": [f"map {r.map} seed {r.seed} {r.variant}: {r.error}" for r in result.errors],
        "targets_met": {
            c.column: target_met(result.statistics[c.column]) for c in result.spec.all_comparisons
        },
    }


def table_figures(result: TableResult) -> dict[str, Any]:
    """The figures of a table: paths and convergence (fig5 or fig7), plus fig6 for Table 2."""
    from workshop_sim.plots import planning as figs

    spec = result.spec
    first = result.maps[0]
    example = {
        r.variant: r
        for r in result.runs
        if r.map == first.index and r.seed == 1 and r.variant in {v.column for v in spec.variants}
    }
    paths = {k: r.path for k, r in example.items()}
    lengths = {k: r.length for k, r in example.items()}
    histories = {k: r.history for k, r in example.items()}
    mean_ratio = {
        v.column: mean_best_so_far_ratio([r for r in result.runs if r.variant == v.column])
        for v in spec.variants
    }
    draw_paths = figs.fig5_paths if spec.figure == "fig5" else figs.fig7_paths
    draw_conv = figs.fig5_convergence if spec.figure == "fig5" else figs.fig7_convergence
    out = {
        f"{spec.figure}_paths.png": draw_paths(
            first.grid, paths, START, GOAL, lengths=lengths, optimum=first.optimum_length
        ),
        f"{spec.figure}_convergence.png": draw_conv(
            histories, optimum=first.optimum_length, mean_ratio=mean_ratio
        ),
    }
    if spec.name == "table2":
        out["fig6_rho.png"] = figs.fig6_rho(
            result.config["iterations"],
            rho=PAPER_PARAMS["rho"],
            rho_max=PAPER_PARAMS["rho_max"],
            rho_min=PAPER_PARAMS["rho_min"],
        )
    return out


def mean_best_so_far_ratio(runs: Sequence[Run]) -> list[float]:
    """Mean over ``runs`` of best-so-far length / optimum per iteration.

    Runs that have not found a path by an iteration are left out of its mean.

    Examples
    --------
    >>> r = Run(1, 1, "A", "aco", True, 10.0, 10.0, 2, 2, 0, 1, 0.0, 0.0,
    ...         history=[12.0, 10.0, 11.0])
    >>> mean_best_so_far_ratio([r])
    [1.2, 1.0, 1.0]
    """
    curves = []
    for r in runs:
        if r.history:
            best = np.minimum.accumulate(np.asarray(r.history, dtype=float))
            curves.append(best / r.optimum_length)
    if not curves:
        return []
    arr = np.vstack(curves)
    arr[~np.isfinite(arr)] = np.nan
    with np.errstate(invalid="ignore"):
        counts = np.sum(np.isfinite(arr), axis=0)
        sums = np.nansum(arr, axis=0)
    return [float(s / c) if c else math.nan for s, c in zip(sums, counts, strict=True)]


# -- Markdown -----------------------------------------------------------------------


def _fmt(value: Any, digits: int = 2, percent: bool = False) -> str:
    if isinstance(value, str):
        return value
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}f}%" if percent else f"{value:.{digits}f}"


def _fmt_p(p: float) -> str:
    return "–" if not math.isfinite(p) else (f"{p:.2e}" if p < 0.001 else f"{p:.4f}")


def _md_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def render_markdown(result: TableResult) -> str:
    """The table as in the paper, our average beside the paper's, and the paired statistics."""
    spec, cfg = result.spec, result.config
    variant_cols = [v.column for v in spec.variants]
    comp_cols = [c.column for c in spec.comparisons]
    header = ["No.", *variant_cols, *comp_cols]
    body = []
    for row in result.rows:
        label = row["No."] if isinstance(row["No."], str) else str(row["No."])
        if label == "Average value":
            label = "**Average value (ours)**"
        body.append(
            [label]
            + [_fmt(row[c]) for c in variant_cols]
            + [_fmt(row[c], percent=True) for c in comp_cols]
        )
    n_var = len(variant_cols)
    paper = spec.paper_average
    body.append(
        ["**Average value (paper)**"]
        + [_fmt(x) for x in paper[:n_var]]
        + [_fmt(x, percent=True) for x in paper[n_var:]]
    )
    rule = "corner cutting allowed" if cfg["corner_cutting"] else "no corner cutting"
    parts = [
        f"# Table {spec.name.removeprefix('table')}: {spec.title}",
        "",
        f"{cfg['maps']} maps x {cfg['seeds']} seeds, root seed {cfg['root_seed']}, {rule}; "
        f"{cfg['map_size'][0]}x{cfg['map_size'][1]} maps, {cfg['obstacle_density']:.0%} obstacles, "
        f"start {tuple(cfg['start'])} and goal {tuple(cfg['goal'])} (row, col) = paper "
        f"(x, y) {tuple(cfg['paper_start_xy'])} and {tuple(cfg['paper_goal_xy'])}; "
        f"{cfg['ants']} ants, {cfg['iterations']} iterations, alpha {PAPER_PARAMS['alpha']:g}, "
        f"beta {PAPER_PARAMS['beta']:g}, rho {PAPER_PARAMS['rho']:g}.",
        f"Code fingerprint `{cfg['code_fingerprint']}`. "
        f"Maps redrawn because the goal was unreachable: {result.total_redraws} "
        f"(per map: {', '.join(str(m.redraws) for m in result.maps)}).",
        "",
        "Variants: "
        + "; ".join(f"**{v.column}** = {v.description} (`{v.planner}`)" for v in spec.variants)
        + ".",
        "",
        "## Convergence iteration (first best), mean over seeds",
        "",
        'The paper\'s "minimum number of iterations after convergence"; here the 1-based '
        "iteration in which the run's final best length was first found. Reductions are "
        "1 - improved / baseline, in the average row of the column averages, as in the paper.",
        "",
        _md_table(header, body),
        "",
        "## Our extra columns (averages over maps)",
        "",
        _md_table(
            [
                "Variant",
                "last change",
                "length / optimum",
                "optimum found",
                "success",
                "dead ants",
                "ms / iteration",
            ],
            [
                [
                    c,
                    _fmt(result.rows[-1][f"{c}_last_change"]),
                    _fmt(result.rows[-1][f"{c}_length_ratio"], 4),
                    _fmt(100 * result.rows[-1][f"{c}_optimum_rate"], 1, percent=True),
                    _fmt(100 * result.rows[-1][f"{c}_success_rate"], 1, percent=True),
                    _fmt(100 * result.rows[-1][f"{c}_dead_ant_rate"], 2, percent=True),
                    _fmt(result.rows[-1][f"{c}_ms_per_iteration"]),
                ]
                for c in variant_cols
            ],
        ),
        "",
        "*ms / iteration* is wall-clock time of one planner call divided by the iterations, "
        f"measured with {result.jobs} worker process(es); it is the only figure that changes "
        "between identical runs.",
        "",
        "## Paired statistics",
        "",
        _statistics_markdown(result),
    ]
    if result.ablation_rows:
        parts += ["", _ablation_markdown(result)]
    if result.errors:
        parts += [
            "",
            f"## Errors ({len(result.errors)} runs raised; recorded as failures)",
            "",
            *[f"- map {r.map} seed {r.seed} {r.variant}: {r.error}" for r in result.errors[:20]],
        ]
    parts += ["", f"Elapsed: {result.elapsed_s:.1f} s with {result.jobs} job(s).", ""]
    return "\n".join(parts)


def _comparison_rows(label: str, comp: Mapping[str, Any]) -> list[list[str]]:
    rows = []
    for metric, metric_label in (
        ("first_best", "first best"),
        ("last_change", "last change"),
        ("length_ratio", "length / optimum"),
    ):
        e = comp[metric]
        digits = 4 if metric == "length_ratio" else 2
        b, i, d = e["baseline_mean_ci"], e["improved_mean_ci"], e["difference_mean_ci"]
        red = e.get("reduction_ci")
        rows.append(
            [
                label,
                metric_label,
                f"{_fmt(b[0], digits)} [{_fmt(b[1], digits)}, {_fmt(b[2], digits)}]",
                f"{_fmt(i[0], digits)} [{_fmt(i[1], digits)}, {_fmt(i[2], digits)}]",
                f"{_fmt(d[0], digits)} [{_fmt(d[1], digits)}, {_fmt(d[2], digits)}]",
                "–"
                if red is None
                else f"{_fmt(red[0], percent=True)} [{_fmt(red[1])}, {_fmt(red[2])}]",
                f"{e['improved_lower_in']} / {e['improved_higher_in']}",
                f"{_fmt_p(e['wilcoxon_pairs']['p_value'])} (n={e['wilcoxon_pairs']['n']})",
                f"{_fmt_p(e['wilcoxon_maps']['p_value'])} (n={e['wilcoxon_maps']['n']})",
            ]
        )
    return rows


_STATS_HEADER = (
    "Comparison",
    "metric",
    "baseline mean [95% CI]",
    "improved mean [95% CI]",
    "difference [95% CI]",
    "reduction [95% CI]",
    "improved lower / higher",
    "Wilcoxon p, maps x seeds",
    "Wilcoxon p, map means",
)


def _statistics_markdown(result: TableResult) -> str:
    rows = []
    for name, comp in result.statistics.items():
        if name != "ablation":
            label = name if " vs " in name else f"{name}: {comp['improved']} vs {comp['baseline']}"
            rows += _comparison_rows(label, comp)
    verdicts = [
        f"- {c.column}: {verdict(result.statistics[c.column])}" for c in result.spec.all_comparisons
    ]
    paper = "; ".join(
        f"{s['improved']} vs {s['baseline']} p = {_fmt_p(s['p_value'])} (n={s['n']})"
        for s in paper_statistics(result.spec)
    )
    return "\n".join(
        [
            "CIs are Student-t over per-map means (seeds of one map are not independent); the "
            "reduction CI is a bootstrap over maps; Wilcoxon signed-rank tests are two-sided, "
            'zero differences dropped. "improved lower / higher" counts map x seed pairs.',
            "",
            _md_table(_STATS_HEADER, rows),
            "",
            "Target: fewer first-best iterations with paired p < 0.01 (Wilcoxon over map x seed "
            "pairs) at equal or better mean length / optimum.",
            "",
            *verdicts,
            "",
            f"The same Wilcoxon test on the paper's own 15 rows (one run per map): {paper}.",
        ]
    )


def _ablation_markdown(result: TableResult) -> str:
    spec = result.spec
    cols = [v.column for v in spec.ablation]
    comps = [f"RP_{c}" for c in cols if c != spec.ablation_baseline]
    body = []
    for row in result.ablation_rows:
        label = str(row["No."])
        body.append(
            [label]
            + [_fmt(row[c]) for c in cols]
            + [_fmt(row[c], percent=True) for c in comps]
            + [_fmt(row[f"{c}_length_ratio"], 4) for c in cols]
        )
    rows = []
    for comp in result.statistics["ablation"].values():
        rows += _comparison_rows(f"{comp['improved']} vs {comp['baseline']}", comp)
    return "\n".join(
        [
            f"## Ablation: {spec.ablation_title}",
            "",
            "First-best convergence iteration (mean over seeds) and length / optimum per "
            f"configuration; reductions are against `{spec.ablation_baseline}`.",
            "",
            "; ".join(f"**{v.column}** = {v.description}" for v in spec.ablation) + ".",
            "",
            _md_table(
                ["No.", *cols, *comps, *(f"{c} length/opt" for c in cols)],
                body,
            ),
            "",
            _md_table(_STATS_HEADER, rows),
            "",
            *(f"- {verdict(comp)}" for comp in result.statistics["ablation"].values()),
        ]
    )
