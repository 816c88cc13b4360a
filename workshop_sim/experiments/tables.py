"""The rows and columns of a reproduced table, and its CSV and JSON forms.

:class:`TableResult` holds everything :func:`~workshop_sim.experiments.reproduce.reproduce_table`
computed; the files are rendered from it.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from workshop_sim.experiments.comparisons import finite_mean, paper_statistics, target_met
from workshop_sim.experiments.protocol import Comparison, ProtocolMap, TableSpec, Variant
from workshop_sim.experiments.runs import Run
from workshop_sim.experiments.stats import reduction


def table_columns(variants: Sequence[Variant], comparisons: Sequence[Comparison]) -> list[str]:
    """The CSV columns: the paper's, then the optimum and redraws, then ours per variant.

    Examples
    --------
    >>> from workshop_sim.experiments.protocol import TABLE2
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
            row[v.column] = finite_mean(r.first_best for r in rs)
            row[f"{v.column}_last_change"] = finite_mean(r.last_change for r in rs)
            row[f"{v.column}_length_ratio"] = finite_mean(r.length_ratio for r in rs)
            row[f"{v.column}_optimum_rate"] = finite_mean(float(r.found_optimum) for r in rs)
            row[f"{v.column}_success_rate"] = finite_mean(float(r.success) for r in rs)
            row[f"{v.column}_dead_ant_rate"] = finite_mean(r.dead_ant_rate for r in rs)
            row[f"{v.column}_ms_per_iteration"] = finite_mean(r.ms_per_iteration for r in rs)
        for c in comparisons:
            row[c.column] = reduction(row[c.baseline], row[c.improved])
        row["optimum_length"] = m.optimum_length
        row["redraws"] = m.redraws
        rows.append(row)
    average: dict[str, Any] = {"No.": "Average value"}
    for key in rows[0] if rows else []:
        if key != "No.":
            average[key] = finite_mean(row[key] for row in rows)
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


def run_row(run: Run) -> dict[str, Any]:
    """The :data:`RUN_COLUMNS` of ``run`` as a CSV row (a failed run has no length)."""
    row = {c: getattr(run, c) for c in RUN_COLUMNS}
    row["length"] = run.length if run.success else math.nan
    return row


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


def summary(result: TableResult) -> dict[str, Any]:
    """The JSON summary of ``result``: config, rows without timings, statistics, targets."""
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
