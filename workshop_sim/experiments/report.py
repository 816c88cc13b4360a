"""The human-readable side of a reproduced table: Markdown, figures, and the output folder."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from workshop_sim.experiments.comparisons import format_p, paper_statistics, verdict
from workshop_sim.experiments.protocol import GOAL, PAPER_PARAMS, START
from workshop_sim.experiments.runs import Run
from workshop_sim.experiments.tables import (
    RUN_COLUMNS,
    TableResult,
    run_row,
    summary,
    write_csv,
)
from workshop_sim.io.results import atomic_output_dir, write_json


def write_table_outputs(result: TableResult, out_dir: str | Path) -> Path:
    """Write the CSV, Markdown, JSON, per-run CSV, maps and figures of ``result`` into ``out_dir``.

    Everything except the ``*ms_per_iteration`` columns (and the timing
    lines of the Markdown) is byte-identical for the same arguments.
    """
    from workshop_sim.io.movingai import write_map

    name = result.spec.name
    with atomic_output_dir(out_dir, kind="reproduce") as tmp:
        write_csv(tmp / f"{name}.csv", result.columns, result.rows)
        write_csv(tmp / f"{name}_runs.csv", RUN_COLUMNS, (run_row(r) for r in result.runs))
        if result.ablation_rows:
            write_csv(tmp / f"{name}_ablation.csv", result.ablation_columns, result.ablation_rows)
        write_json(tmp / f"{name}.json", summary(result))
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
                f"{format_p(e['wilcoxon_pairs']['p_value'])} (n={e['wilcoxon_pairs']['n']})",
                f"{format_p(e['wilcoxon_maps']['p_value'])} (n={e['wilcoxon_maps']['n']})",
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
        f"{s['improved']} vs {s['baseline']} p = {format_p(s['p_value'])} (n={s['n']})"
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
