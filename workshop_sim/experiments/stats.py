"""Paired statistics for comparing planner variants run on the same maps and seeds.

Runs of two variants on one map with one seed form a pair.  Pairs that share a
map are not independent (the map decides much of the difficulty), so besides
the test over all map x seed pairs this module offers map-level summaries:
t intervals over per-map means and a bootstrap that resamples whole maps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PairedTest:
    """Result of a Wilcoxon signed-rank test on paired samples ``a`` and ``b``.

    Attributes
    ----------
    n : int
        Number of complete pairs (both values finite).
    n_nonzero : int
        Pairs whose difference is not zero; the Wilcoxon test ranks only these.
    statistic : float
        The Wilcoxon statistic (``nan`` when every difference is zero).
    p_value : float
        Two-sided p-value (1.0 when every difference is zero).
    median_difference : float
        Median of ``a - b`` over the complete pairs.
    log10_p_value : float
        ``log10(p_value)``, which keeps tiny p-values readable where JSON rounds
        floats to a few decimals.
    """

    n: int
    n_nonzero: int
    statistic: float
    p_value: float
    median_difference: float
    log10_p_value: float = 0.0


def complete_pairs(a: Sequence[float], b: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of ``a`` and ``b`` where both values are finite.

    Examples
    --------
    >>> complete_pairs([1.0, float("nan"), 3.0], [2.0, 5.0, float("inf")])
    (array([1.]), array([2.]))
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"paired samples differ in shape: {x.shape} vs {y.shape}")
    keep = np.isfinite(x) & np.isfinite(y)
    return x[keep], y[keep]


def paired_wilcoxon(a: Sequence[float], b: Sequence[float]) -> PairedTest:
    """Two-sided Wilcoxon signed-rank test of paired ``a`` and ``b`` (non-finite pairs dropped).

    Zero differences are dropped before ranking (scipy's ``zero_method="wilcox"``),
    which is the textbook test; ``n_nonzero`` says how many pairs remained.

    Examples
    --------
    >>> t = paired_wilcoxon([12, 15, 11, 19, 14, 16, 20, 13], [8, 9, 7, 10, 9, 11, 12, 9])
    >>> t.n, t.n_nonzero, round(t.p_value, 4), t.median_difference
    (8, 8, 0.0078, 5.0)
    >>> paired_wilcoxon([3, 4], [3, 4]).p_value
    1.0
    """
    from scipy import stats

    x, y = complete_pairs(a, b)
    d = x - y
    n_nonzero = int(np.count_nonzero(d))
    median = float(np.median(d)) if d.size else math.nan
    if n_nonzero == 0:
        return PairedTest(int(d.size), 0, math.nan, 1.0, median, 0.0)
    res = stats.wilcoxon(x, y, zero_method="wilcox", alternative="two-sided")
    p = float(res.pvalue)
    log_p = math.log10(p) if p > 0 else -math.inf
    return PairedTest(int(d.size), n_nonzero, float(res.statistic), p, median, log_p)


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """Mean of the finite ``values`` with a Student-t confidence interval ``(mean, low, high)``.

    With fewer than two values the interval is ``nan``.

    Examples
    --------
    >>> m, lo, hi = mean_ci([10, 12, 14, 16])
    >>> m, round(lo, 3), round(hi, 3)
    (13.0, 8.891, 17.109)
    """
    from scipy import stats

    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(x.mean())
    if x.size < 2:
        return (mean, math.nan, math.nan)
    sem = float(x.std(ddof=1)) / math.sqrt(x.size)
    half = float(stats.t.ppf(0.5 + level / 2.0, x.size - 1)) * sem
    return (mean, mean - half, mean + half)


def reduction(baseline: float, improved: float) -> float:
    """Percentage by which ``improved`` is below ``baseline``: ``100 (1 - improved / baseline)``.

    This is the paper's RPC1 / RPNCT2 / RPMNCT; ``nan`` when ``baseline`` is 0 or not finite.

    Examples
    --------
    >>> round(reduction(19.4, 10.87), 2)
    43.97
    """
    if not (math.isfinite(baseline) and math.isfinite(improved)) or baseline == 0:
        return math.nan
    return 100.0 * (1.0 - improved / baseline)


def bootstrap_reduction_ci(
    baseline_by_map: Sequence[float],
    improved_by_map: Sequence[float],
    rng: np.random.Generator,
    n_boot: int = 4000,
    level: float = 0.95,
) -> tuple[float, float, float]:
    """Reduction of the mean over maps with a percentile bootstrap CI that resamples maps.

    Each argument holds one value per map (e.g. the mean over seeds).  Returns
    ``(reduction, low, high)`` in percent; the point estimate is
    ``reduction(mean(baseline), mean(improved))``, the paper's average-row formula.

    Examples
    --------
    >>> import numpy as np
    >>> r, lo, hi = bootstrap_reduction_ci([20, 22, 18, 24], [10, 12, 9, 11],
    ...                                    np.random.default_rng(0), n_boot=500)
    >>> round(r, 2), lo < r < hi
    (50.0, True)
    """
    x, y = complete_pairs(baseline_by_map, improved_by_map)
    point = reduction(float(x.mean()), float(y.mean())) if x.size else math.nan
    if x.size < 2:
        return (point, math.nan, math.nan)
    idx = rng.integers(0, x.size, size=(n_boot, x.size))
    xb, yb = x[idx].mean(axis=1), y[idx].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        boots = 100.0 * (1.0 - yb / xb)
    boots = boots[np.isfinite(boots)]
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(boots, [tail, 1.0 - tail])
    return (point, float(low), float(high))
