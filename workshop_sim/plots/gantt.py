"""``gantt.png``: the time-window chart of a run, in the style of the paper's Figs. 10 and 12.

One row per cell (or segment) that more than one AGV used, one bar per
holding interval in the AGV's colour, hollow dotted bars where an AGV waited
to enter, and red hatching where the trace shows a conflict: an AGV waiting
for a cell another holds, or two AGVs holding the same row at once (which the
collision check would also report).  See :mod:`workshop_sim.plots.derive` for
how the intervals are read from ``moves.csv`` and ``events.csv``.
"""

from __future__ import annotations

from workshop_sim.plots.derive import (
    Results,
    cell_windows,
    segment_windows,
    used_by_several,
    wait_windows,
    waits,
)
from workshop_sim.plots.style import agv_colors, natural_key, plural, rows_figsize
from workshop_sim.plots.time_windows import (
    TimeWindow,
    clip_windows,
    draw_time_windows,
    find_overlaps,
    order_rows,
)

#: ``by`` -> (row axis label, noun used in titles).
ROW_KINDS = {
    "cell": ("cell (row,col)", "cell"),
    "segment": ("segment (row,col-row,col)", "segment"),
}


def gantt_windows(
    results: Results, by: str = "cell", gantt_all: bool = False
) -> tuple[list[TimeWindow], list[TimeWindow]]:
    """The ``(windows, waits)`` the chart draws, before any zoom.

    ``by="cell"`` gives holding intervals of cells and the waits for them;
    ``by="segment"`` gives segment traversals and no waits (an AGV waits for a
    cell, not a segment).  Unless ``gantt_all``, only rows used by more than one
    AGV are kept.

    Examples
    --------
    >>> from pathlib import Path
    >>> from workshop_sim.core.trace import Move
    >>> r = Results(Path("."), [Move("A", "J", (0, 0), (0, 1), 0.0, 1.0),
    ...                         Move("B", "K", (1, 1), (0, 1), 1.0, 2.0)], [])
    >>> gantt_windows(r)
    ([('0,1', 'A', 0.0, 2.0), ('0,1', 'B', 1.0, 2.0)], [])
    >>> len(gantt_windows(r, gantt_all=True)[0])
    4
    """
    if by not in ROW_KINDS:
        raise ValueError(f"by must be one of {', '.join(ROW_KINDS)}, got {by!r}")
    end = results.end
    if by == "cell":
        windows = cell_windows(results.moves, end)
        wait_list = wait_windows(waits(results.events, results.moves, end))
    else:
        windows = segment_windows(results.moves)
        wait_list = []
    if not gantt_all:
        keep = used_by_several(windows + wait_list)
        windows = [w for w in windows if w[0] in keep]
        wait_list = [w for w in wait_list if w[0] in keep]
    return windows, wait_list


#: Default bound on the rows of ``gantt.png`` (beyond it bars become slivers).
MAX_ROWS = 60


def pick_rows(
    windows: list[TimeWindow], wait_list: list[TimeWindow], max_rows: int | None
) -> list[str]:
    """The rows to draw: all of them, or the ``max_rows`` most telling ones.

    Rows rank by the conflicts marked on them, then by how many AGVs use them,
    then by how many windows they hold; the result is in chart order (first use).

    Examples
    --------
    >>> w = [("a", "X", 0, 1), ("b", "X", 1, 2), ("b", "Y", 3, 4), ("c", "X", 5, 6)]
    >>> pick_rows(w, [("c", "Y", 5, 6)], max_rows=2)
    ['b', 'c']
    >>> pick_rows(w, [], max_rows=None)
    ['a', 'b', 'c']
    """
    rows = order_rows(windows + wait_list)
    if max_rows is None or len(rows) <= max_rows:
        return rows
    conflicts: dict[str, int] = dict.fromkeys(rows, 0)
    for o in find_overlaps(windows) + find_overlaps(windows, others=wait_list):
        conflicts[o.row] += 1
    agvs: dict[str, set[str]] = {r: set() for r in rows}
    count: dict[str, int] = dict.fromkeys(rows, 0)
    for r, a, _t0, _t1 in windows + wait_list:
        agvs[r].add(a)
        count[r] += 1
    ranked = sorted(rows, key=lambda r: (-conflicts[r], -len(agvs[r]), -count[r], natural_key(r)))
    keep = set(ranked[:max_rows])
    return [r for r in rows if r in keep]


def draw_gantt(
    results: Results,
    *,
    by: str = "cell",
    gantt_all: bool = False,
    window: tuple[float, float] | None = None,
    max_rows: int | None = MAX_ROWS,
):
    """Draw the time-window chart of a run on a new figure.

    Parameters
    ----------
    results : Results
        A loaded results folder (:func:`~workshop_sim.plots.derive.load_results`).
    by : {"cell", "segment"}, optional
        Rows are cells (the simulator's resources, default) or undirected segments.
    gantt_all : bool, optional
        One row for every cell or segment used, not only those used by more than one AGV.
    window : (t0, t1), optional
        Zoom on this stretch of time.
    max_rows : int or None, optional
        Draw at most this many rows (default 60), chosen by :func:`pick_rows`;
        ``None`` draws every row.  Ignored with ``gantt_all``.

    Returns
    -------
    matplotlib.figure.Figure
        Its ``chart_artists`` attribute is the
        :class:`~workshop_sim.plots.time_windows.TimeWindowArtists` drawn.

    Examples
    --------
    >>> from pathlib import Path
    >>> from workshop_sim.core.trace import Event, Move
    >>> r = Results(Path("."), [Move("A", "J", (0, 0), (0, 1), 0.0, 1.0),
    ...                         Move("A", "J", (0, 1), (0, 2), 1.0, 2.0),
    ...                         Move("B", "K", (1, 1), (0, 1), 2.0, 3.0)],
    ...             [Event(1.5, "B", "K", "wait_start", "cell=0,1"),
    ...              Event(2.0, "B", "K", "wait_end")])
    >>> art = draw_gantt(r).chart_artists
    >>> art.rows, art.n_bars, [(o.kind, o.t_start, o.t_end) for o in art.overlaps]
    (['0,1'], 2, [('wait', 1.5, 2.0)])
    """
    from matplotlib.figure import Figure

    windows, wait_list = gantt_windows(results, by, gantt_all)
    if window is not None:
        windows, wait_list = clip_windows(windows, window), clip_windows(wait_list, window)
    available = len(order_rows(windows + wait_list))
    rows = pick_rows(windows, wait_list, None if gantt_all else max_rows)
    if len(rows) < available:
        keep = set(rows)
        windows = [w for w in windows if w[0] in keep]
        wait_list = [w for w in wait_list if w[0] in keep]
    n_rows = len(rows)
    fig = Figure(figsize=rows_figsize(n_rows), layout="constrained")
    ax = fig.add_subplot()
    ylabel, noun = ROW_KINDS[by]
    art = draw_time_windows(
        ax,
        windows,
        waits=wait_list,
        window=window,
        colors=agv_colors(results.agvs),
        ylabel=ylabel,
    )
    scope = f"every {noun} used" if gantt_all else f"{noun}s used by more than one AGV"
    if n_rows < available:
        scope = f"{n_rows} of {available} {scope} (most conflicts first)"
    zoom = f"{window[0]:g} T to {window[1]:g} T, " if window is not None else ""
    ax.set_title(
        f"Time windows of {scope}\n{zoom}{plural(n_rows, 'row')}, "
        f"{plural(len(art.overlaps), 'conflict')} marked",
        fontsize="medium",
    )
    if n_rows == 0:
        what = "used" if gantt_all else "used by more than one AGV"
        ax.texts[-1].set_text(f"no {noun} {what}" + (" in this window" if window else ""))
    fig.chart_artists = art
    return fig
