"""Paired comparisons of two variants of a table, and the verdict against the paper's target.

Built on the generic tests of :mod:`workshop_sim.experiments.stats`; the pairs
are the (map, seed) runs of the two variants.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from workshop_sim.experiments.protocol import TableSpec
from workshop_sim.experiments.runs import Run
from workshop_sim.experiments.stats import (
    bootstrap_reduction_ci,
    complete_pairs,
    mean_ci,
    paired_wilcoxon,
)


def finite_mean(values: Iterable[float]) -> float:
    """The mean of the finite ``values`` (``nan`` and ``inf`` left out; ``nan`` if none is).

    Examples
    --------
    >>> finite_mean([1.0, float("nan"), 3.0, float("inf")]), finite_mean([])
    (2.0, nan)
    """
    x = np.asarray(list(values), dtype=float)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else math.nan


def format_p(p: float) -> str:
    """A p-value for prose and tables: 4 decimals, scientific below 0.001, ``–`` if undefined.

    Examples
    --------
    >>> format_p(0.25), format_p(1.5e-5), format_p(float("nan"))
    ('0.2500', '1.50e-05', '–')
    """
    return "–" if not math.isfinite(p) else (f"{p:.2e}" if p < 0.001 else f"{p:.4f}")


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
        xm = [finite_mean(a[k] for k in keys if k[0] == m) for m in maps]
        ym = [finite_mean(b[k] for k in keys if k[0] == m) for m in maps]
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
        f"(first best, p = {format_p(p)}) at {shape} mean length / optimum "
        f"({i:.4f} vs {b:.4f}, p = {format_p(length['wilcoxon_pairs']['p_value'])}): "
        f"target {'met' if target_met(comparison, alpha) else 'not met'}."
    )


def paper_statistics(spec: TableSpec) -> list[dict[str, Any]]:
    """The same Wilcoxon test applied to the paper's own 15 rows (one run per map).

    Examples
    --------
    >>> from workshop_sim.experiments.protocol import TABLE2
    >>> s = paper_statistics(TABLE2)[0]
    >>> s["baseline"], s["improved"], s["p_value"] < 0.001
    ('MNCTACO', 'MNCTACOIPVC', True)
    """
    out = []
    for c in spec.all_comparisons:
        t = paired_wilcoxon(spec.paper_columns[c.baseline], spec.paper_columns[c.improved])
        out.append({"baseline": c.baseline, "improved": c.improved, **t.__dict__})
    return out
