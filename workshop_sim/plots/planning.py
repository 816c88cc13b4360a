"""The paper's planning figures: paths on a map and convergence (Figs. 5, 7), rho (Fig. 6).

Every function returns a matplotlib ``Figure`` drawn on the Agg backend; the
caller saves or closes it.  Figs. 5 and 7 show the same things for the Table 1
and the Table 2 variants, so they are one drawing routine each
(:func:`paths_figure`, :func:`convergence_figure`) with the table in the title.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import partial

import numpy as np

from workshop_sim.core.grid import Cell, GridMap


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def paths_figure(
    grid: GridMap,
    paths: Mapping[str, Sequence[Cell]],
    start: Cell,
    goal: Cell,
    lengths: Mapping[str, float] | None = None,
    optimum: float | None = None,
    *,
    table: int = 1,
):
    """Figs. 5 (a–c) and 7 (a, b): one map with the path of each variant, one panel per variant.

    Parameters
    ----------
    grid : GridMap
        The map.
    paths : mapping of label to list of cells
        E.g. ``{"CACO": [...], "CACOS": [...], "CACOIS": [...]}``; an empty path is drawn as
        "no path found".
    start, goal : cell
        Marked on every panel.
    lengths : mapping of label to float, optional
        Path lengths for the panel titles.
    optimum : float, optional
        A* length, to show each length as a multiple of it.
    table : int
        The paper's table whose variants these are (1: Fig. 5, 2: Fig. 7), for the title.

    Examples
    --------
    >>> import numpy as np
    >>> from workshop_sim.core.grid import GridMap
    >>> g = GridMap(np.zeros((3, 3), dtype=bool))
    >>> fig = fig5_paths(g, {"CACO": [(0, 0), (1, 1), (2, 2)], "CACOS": []}, (0, 0), (2, 2))
    >>> len(fig.axes)
    2
    >>> g = GridMap(np.zeros((2, 2), dtype=bool))
    >>> fig = fig7_paths(g, {"MNCTACO": [(0, 0), (1, 1)]}, (0, 0), (1, 1))
    >>> len(fig.axes), fig.get_suptitle()
    (1, 'Table 2 variants on map 1 (seed 1)')
    """
    from workshop_sim.plots.layout import draw_map

    plt = _pyplot()
    n = max(1, len(paths))
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 4.6), squeeze=False)
    for ax, (label, path) in zip(axes[0], paths.items(), strict=False):
        draw_map(ax, grid)
        if path:
            rows, cols = zip(*path, strict=True)
            ax.plot(cols, rows, "-o", color="tab:blue", linewidth=2, markersize=3)
        ax.plot(start[1], start[0], "s", color="tab:green", markersize=9, label="start")
        ax.plot(goal[1], goal[0], "*", color="tab:red", markersize=13, label="goal")
        title = label
        length = (lengths or {}).get(label)
        if length is not None and math.isfinite(length):
            title += f"\nlength {length:.2f} m"
            if optimum:
                title += f" ({length / optimum:.3f} x optimum)"
        elif not path:
            title += "\nno path found"
        ax.set_title(title, fontsize="medium")
    axes[0][0].legend(loc="lower right", fontsize="small")
    fig.suptitle(f"Table {table} variants on map 1 (seed 1)")
    fig.tight_layout()
    return fig


def convergence_figure(
    histories: Mapping[str, Sequence[float]],
    optimum: float | None = None,
    mean_ratio: Mapping[str, Sequence[float]] | None = None,
    *,
    table: int = 1,
):
    """Figs. 5 (d) and 7 (c): best length per iteration of one run per variant, and the mean.

    Parameters
    ----------
    histories : mapping of label to sequence of float
        Iteration-best lengths (``inf`` where no ant arrived), e.g. ``PlanResult.history``.
    optimum : float, optional
        A* length, drawn as a dotted line.
    mean_ratio : mapping of label to sequence of float, optional
        Mean best-so-far / optimum per iteration over many runs; adds a second panel.
    table : int
        The paper's table whose variants these are (1: Fig. 5, 2: Fig. 7), for the title.

    Examples
    --------
    >>> fig = fig5_convergence({"CACO": [30.0, 28.0, float("inf"), 28.0]}, optimum=27.0,
    ...                        mean_ratio={"CACO": [1.2, 1.1, 1.05, 1.04]})
    >>> len(fig.axes)
    2
    >>> len(fig7_convergence({"MNCTACO": [5.0, 4.0]}).axes)
    1
    """
    plt = _pyplot()
    ncols = 2 if mean_ratio else 1
    fig, axes = plt.subplots(1, ncols, figsize=(6.0 * ncols, 4.2), squeeze=False)
    ax = axes[0][0]
    for i, (label, hist) in enumerate(histories.items()):
        h = np.asarray(hist, dtype=float)
        if h.size == 0:
            continue
        t = np.arange(1, h.size + 1)
        color = f"C{i}"
        ax.plot(t, np.where(np.isfinite(h), h, np.nan), color=color, alpha=0.35, linewidth=1)
        best = np.minimum.accumulate(np.where(np.isfinite(h), h, np.inf))
        ax.plot(t, np.where(np.isfinite(best), best, np.nan), color=color, label=label)
        finite = np.isfinite(best)
        if finite.any():
            first = int(np.argmax(best == best[finite][-1]))
            ax.plot(t[first], best[first], "o", color=color)
    if optimum:
        ax.axhline(optimum, color="0.3", linestyle=":", linewidth=1, label="optimum (A*)")
    ax.set_xlabel("iteration")
    ax.set_ylabel("path length (m)")
    ax.set_title(
        "one run: best so far (line), iteration best (faint),\nfirst-best convergence (dot)",
        fontsize="medium",
    )
    ax.legend(fontsize="small")
    if mean_ratio:
        ax = axes[0][1]
        for i, (label, curve) in enumerate(mean_ratio.items()):
            c = np.asarray(curve, dtype=float)
            if c.size:
                ax.plot(np.arange(1, c.size + 1), c, color=f"C{i}", label=label)
        ax.axhline(1.0, color="0.3", linestyle=":", linewidth=1)
        ax.set_xlabel("iteration")
        ax.set_ylabel("best so far / optimum")
        ax.set_title("mean over all maps x seeds", fontsize="medium")
        ax.legend(fontsize="small")
    fig.suptitle(f"Convergence, Table {table} variants")
    fig.tight_layout()
    return fig


#: The paper's names: Fig. 5 shows the Table 1 variants, Fig. 7 the same for Table 2.
fig5_paths = partial(paths_figure, table=1)
fig5_convergence = partial(convergence_figure, table=1)
fig7_paths = partial(paths_figure, table=2)
fig7_convergence = partial(convergence_figure, table=2)


def fig6_rho(
    iterations: int = 140,
    rho: float = 0.4,
    rho_max: float = 0.9,
    rho_min: float = 0.1,
    schedules: Sequence[str] | None = None,
):
    """Fig. 6: the pheromone volatilisation rate per iteration under each schedule.

    The falling schedule is the default adaptive one (what the paper's text and
    Fig. 6 describe); "literal" is eq. 6 as printed.

    Examples
    --------
    >>> fig = fig6_rho(10)
    >>> sorted(line.get_label() for line in fig.axes[0].get_lines())
    ['constant', 'falling (default)', 'literal (eq. 6 as printed)', 'rising']
    """
    from workshop_sim.planning.rho import SCHEDULES, rho_schedule, rho_values

    plt = _pyplot()
    names = list(schedules or SCHEDULES)
    labels = {"falling": "falling (default)", "literal": "literal (eq. 6 as printed)"}
    styles = {"constant": ":", "falling": "-", "literal": "--", "rising": "-."}
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    t = np.arange(1, iterations + 1)
    for name in names:
        values = rho_values(rho_schedule(name, rho, rho_max, rho_min), iterations)
        ax.plot(t, values, styles.get(name, "-"), label=labels.get(name, name))
    ax.set_xlabel("iteration t")
    ax.set_ylabel("rho")
    ax.set_ylim(0.0, 1.0)
    ax.set_title(f"Pheromone volatilisation rate (K = {iterations})")
    ax.legend(fontsize="small")
    fig.tight_layout()
    return fig
