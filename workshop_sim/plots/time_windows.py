"""The time-window model of the paper's Figs. 10 and 12, drawn on any matplotlib axes.

A *time window* is ``(row_label, agv, t_start, t_end)``: the AGV occupies the
resource named by ``row_label`` (a segment such as ``"A45-A46"`` or a cell such
as ``"3,4"``) from ``t_start`` to ``t_end`` (in T).  Two windows of different
AGVs on the same row that share a stretch of time of positive length are a
conflict; windows that only touch (one leaves at the instant the other enters)
are not.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workshop_sim.plots.style import agv_colors, legend_outside, natural_key, thin_labels

#: ``(row_label, agv, t_start, t_end)``.
TimeWindow = tuple[str, str, float, float]

#: Overlaps shorter than this (in T) are rounding noise, not conflicts.
EPS = 1e-9

BAR_HEIGHT = 0.7


@dataclass(frozen=True)
class Overlap:
    """Two AGVs on the same row at once; ``t_start``/``t_end`` bound the shared stretch.

    ``kind`` is ``"overlap"`` for two windows (``agv_a`` entered first, ties by
    id) or ``"wait"`` for a wait of ``agv_b`` on a row that ``agv_a`` holds.
    """

    row: str
    agv_a: str
    agv_b: str
    t_start: float
    t_end: float
    kind: str = "overlap"

    @property
    def duration(self) -> float:
        """Length of the shared stretch in T."""
        return self.t_end - self.t_start


@dataclass
class TimeWindowArtists:
    """What :func:`draw_time_windows` drew, so callers and tests can inspect it.

    Attributes
    ----------
    rows : list of str
        Row labels from top to bottom.
    bars : dict
        AGV id -> the ``PolyCollection`` holding all its bars (one polygon each).
    bars_per_row : dict
        Row label -> number of bars drawn on it.
    wait_bars : dict
        AGV id -> the ``PolyCollection`` of its waits (hollow, dotted bars).
    waits_per_row : dict
        Row label -> number of wait bars drawn on it.
    overlaps : list of Overlap
        The conflicts marked, one hatched patch each.
    overlap_patches : PolyCollection or None
        The hatched patches, ``None`` when no overlap is marked.
    legend : matplotlib.legend.Legend or None
    """

    rows: list[str] = field(default_factory=list)
    bars: dict[str, Any] = field(default_factory=dict)
    bars_per_row: dict[str, int] = field(default_factory=dict)
    wait_bars: dict[str, Any] = field(default_factory=dict)
    waits_per_row: dict[str, int] = field(default_factory=dict)
    overlaps: list[Overlap] = field(default_factory=list)
    overlap_patches: Any = None
    legend: Any = None

    @property
    def n_bars(self) -> int:
        """Total number of bars drawn."""
        return sum(self.bars_per_row.values())


def clip_windows(windows: Iterable[TimeWindow], window: tuple[float, float]) -> list[TimeWindow]:
    """The windows that intersect ``window = (t0, t1)``, unchanged.

    Examples
    --------
    >>> clip_windows([("a", "AGV1", 0, 1), ("a", "AGV1", 3, 4)], (0.5, 2))
    [('a', 'AGV1', 0, 1)]
    """
    t0, t1 = window
    return [w for w in windows if w[3] > t0 and w[2] < t1]


def find_overlaps(
    windows: Iterable[TimeWindow], others: Iterable[TimeWindow] | None = None
) -> list[Overlap]:
    """Pairs of windows of different AGVs that share a row and a positive stretch of time.

    With ``others`` (e.g. waits), only pairs of one window from ``windows`` and
    one from ``others`` count, reported with ``kind="wait"``.  A sweep over each
    row sorted by start time, so the cost is ``O(n log n + overlaps)``.  The
    result is ordered by row label, then time.

    Examples
    --------
    >>> find_overlaps([
    ...     ("A45-A46", "AGV1", 2.0, 3.0),
    ...     ("A45-A46", "AGV2", 2.4, 3.4),
    ...     ("A46-A47", "AGV1", 3.0, 4.0),
    ...     ("A46-A47", "AGV2", 4.0, 5.0),   # only touches: no conflict
    ... ])
    [Overlap(row='A45-A46', agv_a='AGV1', agv_b='AGV2', t_start=2.4, t_end=3.0, kind='overlap')]
    >>> find_overlaps([("3,4", "AGV1", 0.0, 5.0)], others=[("3,4", "AGV2", 1.0, 6.0)])
    [Overlap(row='3,4', agv_a='AGV1', agv_b='AGV2', t_start=1.0, t_end=5.0, kind='wait')]
    """
    cross = others is not None
    # (t0, agv, t1, is_other): plain tuple order sorts by start, ties by id.
    by_row: dict[str, list[tuple[float, str, float, bool]]] = defaultdict(list)
    for row, agv, t0, t1 in windows:
        by_row[row].append((float(t0), agv, float(t1), False))
    for row, agv, t0, t1 in others or ():
        by_row[row].append((float(t0), agv, float(t1), True))
    out: list[Overlap] = []
    for row in sorted(by_row, key=natural_key):
        items = by_row[row]
        if len(items) < 2:
            continue
        items.sort()
        active: list[tuple[float, str, float, bool]] = []
        for t0, agv, t1, is_other in items:
            active = [w for w in active if w[2] > t0 + EPS]
            for _a0, other, a1, other_is_other in active:
                end = min(a1, t1)
                if other == agv or end - t0 <= EPS:
                    continue
                if not cross:
                    out.append(Overlap(row, other, agv, t0, end))
                elif is_other != other_is_other:
                    holder, waiter = (agv, other) if other_is_other else (other, agv)
                    out.append(Overlap(row, holder, waiter, t0, end, "wait"))
            active.append((t0, agv, t1, is_other))
    return out


def order_rows(windows: Iterable[TimeWindow]) -> list[str]:
    """Row labels by the first time anything enters them, ties by label.

    Examples
    --------
    >>> order_rows([("b", "AGV1", 1, 2), ("a", "AGV1", 1, 2), ("c", "AGV2", 0, 1)])
    ['c', 'a', 'b']
    """
    first: dict[str, float] = {}
    for row, _agv, t0, _t1 in windows:
        if row not in first or t0 < first[row]:
            first[row] = t0
    return sorted(first, key=lambda r: (first[r], natural_key(r)))


def rect_vertices(
    spans: Sequence[tuple[float, float, float]], height: float, shift: float = 0.0
) -> np.ndarray:
    """Corners of one bar per ``(t0, t1, y)``, ``height`` tall and centred ``shift`` below ``y``.

    An ``(n, 4, 2)`` array, the fastest input of ``PolyCollection``.

    Examples
    --------
    >>> rect_vertices([(0.0, 2.0, 1.0)], 0.5).tolist()
    [[[0.0, 0.75], [2.0, 0.75], [2.0, 1.25], [0.0, 1.25]]]
    """
    a = np.asarray(spans, dtype=float).reshape(-1, 3)
    t0, t1, y = a[:, 0], a[:, 1], a[:, 2] + shift
    lo, hi = y - height / 2, y + height / 2
    return np.stack([np.column_stack(p) for p in ((t0, lo), (t1, lo), (t1, hi), (t0, hi))], axis=1)


def draw_time_windows(
    ax,
    windows: Iterable[TimeWindow],
    *,
    waits: Iterable[TimeWindow] = (),
    highlight_overlaps: bool = True,
    window: tuple[float, float] | None = None,
    rows: Sequence[str] | None = None,
    colors: Mapping[str, Any] | None = None,
    ylabel: str = "segment",
    legend: bool = True,
) -> TimeWindowArtists:
    """Draw time windows as a Gantt chart: one row per label, one colour per AGV.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    windows : iterable of ``(row_label, agv, t_start, t_end)``
        The occupation intervals, times in T.
    waits : iterable of ``(row_label, agv, t_start, t_end)``, optional
        Stretches where an AGV waited to enter a row; drawn as hollow dotted
        bars in the AGV's colour.  A wait for a row another AGV holds is a
        conflict and is hatched like an overlap.
    highlight_overlaps : bool, optional
        Hatch in red every stretch where two AGVs hold the same row, or one
        waits for a row another holds (default True).
    window : (t0, t1), optional
        Zoom: only windows intersecting ``[t0, t1]`` are drawn, and the time
        axis spans exactly that range.  Rows with nothing in range are dropped.
    rows : sequence of str, optional
        Row order from top to bottom; rows not listed follow in
        :func:`order_rows` order.  Default: :func:`order_rows`.
    colors : mapping, optional
        AGV id -> colour, to share colours with other charts of the same run;
        default :func:`~workshop_sim.plots.style.agv_colors` of the AGVs drawn.
    ylabel : str, optional
        Label of the row axis, e.g. ``"segment"`` or ``"cell (row,col)"``.
    legend : bool, optional
        Put a legend of the AGVs (and of the conflict hatch) outside the axes.

    Returns
    -------
    TimeWindowArtists
        The bar collections per AGV, the bar count per row and the overlap patches.

    Examples
    --------
    The two AGVs of the paper's Table 3 share segment A45-A46:

    >>> from matplotlib.figure import Figure
    >>> ax = Figure().add_subplot()
    >>> art = draw_time_windows(ax, [
    ...     ("A44-A45", "AGV1", 1.0, 2.0), ("A45-A46", "AGV1", 2.0, 3.0),
    ...     ("A54-A45", "AGV2", 1.0, 2.4), ("A45-A46", "AGV2", 2.4, 3.4),
    ... ])
    >>> art.rows, art.n_bars, art.bars_per_row["A45-A46"]
    (['A44-A45', 'A54-A45', 'A45-A46'], 4, 2)
    >>> [(o.row, o.t_start, o.t_end) for o in art.overlaps]
    [('A45-A46', 2.4, 3.0)]
    >>> ax.get_xlabel()
    'time (T)'
    """
    data = _normalised(windows, window)
    wait_data = _normalised(waits, window)
    present = _row_order(data + wait_data, rows)
    agvs = sorted({a for _r, a, _t0, _t1 in data + wait_data}, key=natural_key)
    palette = dict(colors) if colors is not None else agv_colors(agvs)
    art = TimeWindowArtists(
        rows=present,
        bars_per_row=dict.fromkeys(present, 0),
        waits_per_row=dict.fromkeys(present, 0),
    )
    y_of = {r: i for i, r in enumerate(present)}
    _draw_holds(ax, art, data, y_of, agvs, palette, above_waits=bool(wait_data))
    _draw_waits(ax, art, wait_data, y_of, palette)
    if highlight_overlaps:
        _draw_overlaps(ax, art, data, wait_data, y_of)
    _set_axes(ax, present, data + wait_data, window, ylabel)
    if legend and agvs:
        art.legend = _legend(ax, art, agvs, palette)
    return art


def _normalised(
    windows: Iterable[TimeWindow], window: tuple[float, float] | None
) -> list[TimeWindow]:
    """The windows with text labels and float times, clipped to ``window`` if given."""
    out = [(str(r), str(a), float(t0), float(t1)) for r, a, t0, t1 in windows]
    return out if window is None else clip_windows(out, window)


def _row_order(windows: list[TimeWindow], rows: Sequence[str] | None) -> list[str]:
    """The rows drawn, top to bottom: ``rows`` first (those present), then :func:`order_rows`."""
    present = order_rows(windows)
    if rows is None:
        return present
    wanted = [r for r in dict.fromkeys(rows) if r in set(present)]
    return wanted + [r for r in present if r not in set(wanted)]


def _spans_by_agv(
    windows: list[TimeWindow], y_of: Mapping[str, int], per_row: dict[str, int]
) -> dict[str, list[tuple[float, float, float]]]:
    """Each AGV's ``(t0, t1, y)`` bars, counting them into ``per_row``."""
    spans: dict[str, list[tuple[float, float, float]]] = defaultdict(list)
    for r, a, t0, t1 in windows:
        spans[a].append((t0, t1, y_of[r]))
        per_row[r] += 1
    return spans


def _draw_holds(
    ax,
    art: TimeWindowArtists,
    data: list[TimeWindow],
    y_of: Mapping[str, int],
    agvs: Sequence[str],
    palette: Mapping[str, Any],
    *,
    above_waits: bool,
) -> None:
    """One filled bar per window, one collection per AGV."""
    # With waits, a row is split: holds on top, waits in a strip below them, so
    # that a wait never hides the bar of the AGV it waits for (y grows downwards).
    hold_h, hold_shift = (0.5, -0.12) if above_waits else (BAR_HEIGHT, 0.0)
    spans = _spans_by_agv(data, y_of, art.bars_per_row)
    # Outlines help on a few bars and turn thousands of thin ones black.
    edge = 0.3 if len(data) <= 600 else 0.0
    for a in agvs:
        if not spans[a]:
            continue
        art.bars[a] = _add_bars(
            ax,
            spans[a],
            hold_h,
            hold_shift,
            facecolors=[palette[a]],
            edgecolors="black",
            linewidths=edge,
            label=a,
            zorder=2,
        )


def _draw_waits(
    ax,
    art: TimeWindowArtists,
    wait_data: list[TimeWindow],
    y_of: Mapping[str, int],
    palette: Mapping[str, Any],
) -> None:
    """One hollow dotted bar per wait, in a strip under the holds."""
    wait_spans = _spans_by_agv(wait_data, y_of, art.waits_per_row)
    for a in sorted(wait_spans, key=natural_key):
        art.wait_bars[a] = _add_bars(
            ax,
            wait_spans[a],
            0.22,
            0.26,
            facecolors="white",
            edgecolors=[palette[a]],
            linewidths=1.2,
            linestyles="dotted",
            hatch="..",
            zorder=4,
        )


def _draw_overlaps(
    ax,
    art: TimeWindowArtists,
    data: list[TimeWindow],
    wait_data: list[TimeWindow],
    y_of: Mapping[str, int],
) -> None:
    """Hatch every stretch where two AGVs hold one row, or one waits for a row another holds."""
    art.overlaps = find_overlaps(data)
    if wait_data:
        art.overlaps += find_overlaps(data, others=wait_data)
    if art.overlaps:
        art.overlap_patches = _add_bars(
            ax,
            [(o.t_start, o.t_end, y_of[o.row]) for o in art.overlaps],
            1.0,
            facecolors=[(1.0, 0.0, 0.0, 0.08)],
            edgecolors="red",
            linewidths=0.8,
            hatch="////",
            zorder=3,
        )


def _add_bars(
    ax, spans: Sequence[tuple[float, float, float]], height: float, shift: float = 0.0, **style: Any
) -> Any:
    """One ``PolyCollection`` of bars (see :func:`rect_vertices`) in ``style``, added to ``ax``."""
    from matplotlib.collections import PolyCollection

    coll = PolyCollection(rect_vertices(spans, height, shift), **style)
    ax.add_collection(coll)
    return coll


def _set_axes(
    ax,
    present: list[str],
    everything: list[TimeWindow],
    window: tuple[float, float] | None,
    ylabel: str,
) -> None:
    """Time range (the zoom, or the whole run from 0 T), row ticks and labels."""
    n = len(present)
    if everything:
        lo = min(w[2] for w in everything)
        hi = max(w[3] for w in everything)
    else:
        lo, hi = 0.0, 1.0
    if window is not None:
        lo, hi = window
    elif lo >= 0:
        lo = 0.0  # whole runs start at 0 T, like the paper's figures
    pad = 0.0 if window is not None else 0.01 * max(hi - lo, 1.0)
    ax.set_xlim(lo - pad, hi + pad)
    ax.set_ylim(n - 0.5 if n else 0.5, -0.5)
    step = thin_labels(n)
    ax.set_yticks(range(0, n, step))
    ax.set_yticklabels(present[::step], fontsize="small" if n <= 30 else "x-small")
    ax.set_xlabel("time (T)")
    ax.set_ylabel(ylabel)
    ax.grid(axis="x", color="0.85", linewidth=0.5, zorder=0)
    ax.set_axisbelow(True)
    if not everything:
        ax.text(0.5, 0.5, "no time windows", transform=ax.transAxes, ha="center", va="center")


def _legend(ax, art: TimeWindowArtists, agvs: Sequence[str], palette: Mapping[str, Any]) -> Any:
    """The AGVs' colours, and the wait and conflict marks when any were drawn, outside the axes."""
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=palette[a], edgecolor="black", label=a) for a in agvs]
    if art.wait_bars:
        handles.append(
            Patch(
                facecolor="white",
                edgecolor="0.3",
                linestyle="dotted",
                hatch="..",
                label="waiting to enter",
            )
        )
    if art.overlap_patches is not None:
        handles.append(
            Patch(facecolor=(1, 0, 0, 0.08), edgecolor="red", hatch="////", label="conflict")
        )
    return legend_outside(ax, handles, title="AGV")
