"""``summary.csv`` and ``sweep.png``: means with 95 % confidence intervals per factor combination.

The interval is Student's t over the replications that finished
(:func:`workshop_sim.experiments.stats.mean_ci`); with one replication it is
empty.  For a fleet-size sweep (the plotted factor is ``fleet.count``) the
knee is the smallest fleet whose mean throughput is within
:data:`KNEE_TOLERANCE` of the best one, per level of the other factors.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from workshop_sim.experiments.stats import mean_ci
from workshop_sim.io.results import atomic_file, csv_line
from workshop_sim.sweep.design import Sweep, level_text
from workshop_sim.sweep.results_file import cell_text

#: The knee is the smallest fleet within this fraction of the best throughput.
KNEE_TOLERANCE = 0.05

#: The factor that makes a sweep a fleet-size sweep.
FLEET_FACTOR = "fleet.count"


def _number(text: str) -> float:
    return float(text) if text not in ("", None) else math.nan


def summarise(
    sweep: Sweep, rows: Sequence[dict[str, str]], metrics: Sequence[str]
) -> list[dict[str, Any]]:
    """One row per factor combination: its levels, run and error counts, each metric's mean and CI.

    Columns per metric: ``{m}_mean``, ``{m}_ci_low``, ``{m}_ci_high``.
    """
    out = []
    keys = sweep.factor_keys
    combos: dict[tuple[str, ...], list[dict[str, str]]] = {}
    for run in sweep.runs:
        combos.setdefault(tuple(run.level_texts()[k] for k in keys), [])
    for row in rows:
        combos.setdefault(tuple(row[k] for k in keys), []).append(row)
    for levels, mine in combos.items():
        ok = [r for r in mine if r["status"] == "ok"]
        entry: dict[str, Any] = dict(zip(keys, levels, strict=True))
        entry["runs"] = len(ok)
        entry["errors"] = len(mine) - len(ok)
        for m in metrics:
            mean, low, high = mean_ci([_number(r.get(m, "")) for r in ok])
            entry[f"{m}_mean"], entry[f"{m}_ci_low"], entry[f"{m}_ci_high"] = mean, low, high
        out.append(entry)
    return out


def write_summary(path: Path, summary: Sequence[dict[str, Any]]) -> None:
    """Write ``summary.csv`` atomically."""
    columns = list(summary[0]) if summary else []
    with atomic_file(path) as fh:
        fh.write(csv_line(columns))
        for r in summary:
            fh.write(csv_line(cell_text(r[c]) for c in columns))


def plot_factor(sweep: Sweep) -> str | None:
    """The factor on the x axis: the first one whose levels are all numbers, else the first."""
    for key, levels in sweep.factors:
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in levels):
            return key
    return sweep.factor_keys[0] if sweep.factors else None


def knee(xs: Sequence[float], throughputs: Sequence[float], tolerance: float = KNEE_TOLERANCE):
    """The smallest ``x`` whose throughput is within ``tolerance`` of the best (None if none).

    Examples
    --------
    >>> knee([4, 6, 8, 10], [50.0, 96.0, 100.0, 99.0])
    6
    >>> knee([2, 4], [float("nan"), float("nan")]) is None
    True
    """
    finite = [(x, t) for x, t in zip(xs, throughputs, strict=True) if math.isfinite(t)]
    if not finite:
        return None
    best = max(t for _, t in finite)
    return min(x for x, t in finite if t >= (1.0 - tolerance) * best)


def series(sweep: Sweep, summary: Sequence[dict[str, Any]], x_key: str):
    """Rows of the summary grouped into lines: ``{label: [(x level, row), ...]}`` in level order."""
    others = [k for k in sweep.factor_keys if k != x_key]
    order = {level_text(v): i for i, v in enumerate(dict(sweep.factors)[x_key])}
    lines: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    for row in summary:
        label = ", ".join(f"{k}={row[k]}" for k in others) or "all runs"
        lines.setdefault(label, []).append((row[x_key], row))
    for points in lines.values():
        points.sort(key=lambda p: order[p[0]])
    return lines


def knees(sweep: Sweep, summary: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per line of a fleet-size sweep, the knee fleet size; empty for other sweeps."""
    if plot_factor(sweep) != FLEET_FACTOR or "throughput_mean" not in (
        summary[0] if summary else {}
    ):
        return {}
    out = {}
    for label, points in series(sweep, summary, FLEET_FACTOR).items():
        xs = [float(x) for x, _ in points]
        k = knee(xs, [r["throughput_mean"] for _, r in points])
        out[label] = None if k is None else int(k) if float(k).is_integer() else k
    return out


def _bars(ys: Sequence[float], rows: Sequence[dict[str, Any]], metric: str) -> list[list[float]]:
    # Asymmetric error bars from the CI bounds; none where the interval is undefined.
    low = [r[f"{metric}_ci_low"] for r in rows]
    high = [r[f"{metric}_ci_high"] for r in rows]
    return [
        [y - lo if math.isfinite(lo) else 0.0 for y, lo in zip(ys, low, strict=True)],
        [hi - y if math.isfinite(hi) else 0.0 for y, hi in zip(ys, high, strict=True)],
    ]


def _shown(text: object) -> str:
    """``text`` as a label matplotlib draws literally: control characters escaped, ``$`` too.

    A level is the user's string; drawn raw, a carriage return has no glyph and
    ``$...$`` would be parsed as mathematics.

    Examples
    --------
    >>> _shown("a\\rb"), _shown("$x$"), _shown(3)
    ('a\\\\rb', '\\\\$x\\\\$', '3')
    """
    out = "".join(
        c.encode("unicode_escape").decode("ascii") if not c.isprintable() else c for c in str(text)
    )
    return out.replace("$", r"\$")


def draw_sweep(sweep: Sweep, summary: Sequence[dict[str, Any]], metric: str = "throughput"):
    """The figure of ``sweep.png``: ``metric`` against the plotted factor, one line per level."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.8))
    ax = fig.subplots()
    x_key = plot_factor(sweep)
    numeric = x_key is not None and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in dict(sweep.factors)[x_key]
    )
    if x_key is None:
        lines = {"all runs": [("", summary[0])]} if summary else {}
    else:
        lines = series(sweep, summary, x_key)
    marks = knees(sweep, summary)
    for n, (label, points) in enumerate(lines.items()):
        xs = [float(x) for x, _ in points] if numeric else list(range(len(points)))
        rows = [r for _, r in points]
        ys = [r[f"{metric}_mean"] for r in rows]
        shown = ax.errorbar(
            xs, ys, yerr=_bars(ys, rows, metric), marker="o", capsize=3, label=_shown(label)
        )
        k = marks.get(label)
        if k is not None:
            y = ys[xs.index(float(k))]
            color = shown[0].get_color()
            ax.plot([k], [y], marker="*", markersize=16, color=color, markeredgecolor="black")
            ax.annotate(
                f"knee: {k}",
                (k, y),
                textcoords="offset points",
                xytext=(6, -14 - 12 * n),
                fontsize="small",
            )
        if not numeric:
            ax.set_xticks(xs, [_shown(x) for x, _ in points])
    ax.set_xlabel(x_key or "")
    ax.set_ylabel(metric + (" (jobs per 1000 T)" if metric.startswith("throughput") else ""))
    reps = sweep.replications if not sweep.note else 1
    ax.set_title(
        f"{sweep.name}: mean of {reps} replication{'s' if reps != 1 else ''}"
        + (", bars 95 % CI" if reps > 1 else "")
        + (f"; star: smallest fleet within {KNEE_TOLERANCE:.0%} of the best" if marks else ""),
        fontsize="medium",
    )
    if len(lines) > 1:
        ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
