"""``agv_gantt.png``: one row per AGV: when it moved, turned, handled, waited or was idle.

The states follow the rules of :mod:`workshop_sim.plots.derive`: *idle* is not
assigned to any task; *moving* is any move in ``moves.csv`` (an idle AGV that
moves aside to let another pass is moving too), one bar per uninterrupted
stretch of moves; *waiting* is a paired
``wait_start``/``wait_end``; *loaded*, drawn as a strip under the row, runs
from the pickup to completion (known from the ``planned`` events' legs, or
from the scenario's pickups in ``metrics.json``, or from the end of loading).
With the vehicle model, *turning* (``turn_start`` to ``turn_end``) and
*handling* (``load_start`` to ``load_end``, ``unload_start`` to ``unload_end``)
are states of their own, paired as :func:`workshop_sim.core.trace.activities`
says; a run without them draws as it always has.  With batteries and
failures three more states are drawn, read as the utilisation split of
``metrics.json`` reads them (:mod:`workshop_sim.analysis.operations`) and
named as it names them: *charging* (``charge_start`` to ``charge_end``), *to
charger* (the moves of a trip to a charger, task ``charge:NAME``, and the
waits in a charger's queue, ``charger_wait_start`` to ``charger_wait_end``)
and *broken* (``breakdown`` to ``repaired``), paired as
:func:`workshop_sim.core.trace.spans` says; a move to a charger is drawn as
*to charger*, not *moving*, and none of the three is *idle*.  A busy AGV that
is neither moving, turning, handling nor waiting (e.g. at the instant of a
pickup) is left blank.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from workshop_sim.core.trace import activities, is_charge_task
from workshop_sim.core.trace import spans as energy_spans
from workshop_sim.plots.derive import Results, task_spans, waits
from workshop_sim.plots.style import (
    agv_colors,
    legend_outside,
    natural_key,
    plural,
    rows_figsize,
    thin_labels,
)
from workshop_sim.plots.time_windows import EPS, clip_windows, rect_vertices

#: State -> (colour, bar height, offset from the row centre; y grows downwards).
STATES = {
    "idle": ("0.88", 0.6, -0.08),
    "moving": ("tab:blue", 0.6, -0.08),
    "waiting": ("tab:red", 0.6, -0.08),
    "turning": ("tab:purple", 0.6, -0.08),
    "handling": ("tab:green", 0.6, -0.08),
    "charging": ("tab:olive", 0.6, -0.08),
    "to_charger": ("tab:cyan", 0.6, -0.08),
    "broken": ("0.2", 0.6, -0.08),
    "loaded": ("tab:orange", 0.16, 0.32),
}


def state_label(state: str) -> str:
    """The legend's name of a state: the utilisation split's key, in words.

    Examples
    --------
    >>> state_label("to_charger"), state_label("moving")
    ('to charger', 'moving')
    """
    return state.replace("_", " ")


@dataclass
class AgvGanttArtists:
    """What :func:`draw_agv_gantt` drew.

    Attributes
    ----------
    rows : list of str
        AGV ids from top to bottom.
    states : dict
        State -> ``PolyCollection`` of its bars (absent when the state never occurs).
    counts : dict
        State -> AGV id -> number of bars.
    loaded_known : bool
        Whether the legs or the pickups were known, so that loads could be drawn.
    """

    rows: list[str] = field(default_factory=list)
    states: dict[str, Any] = field(default_factory=dict)
    counts: dict[str, dict[str, int]] = field(default_factory=dict)
    loaded_known: bool = False
    legend: Any = None


def _complement(
    spans: list[tuple[float, float]], lo: float, hi: float
) -> list[tuple[float, float]]:
    # The stretches of [lo, hi] not covered by any span.
    out, t = [], lo
    for a, b in sorted(spans):
        if a > t:
            out.append((t, a))
        t = max(t, b)
    if hi > t:
        out.append((t, hi))
    return out


def merge_touching(spans: Iterable[tuple[str, float, float]]) -> list[tuple[str, float, float]]:
    """Join each AGV's back-to-back or overlapping spans: one bar per uninterrupted stretch.

    Examples
    --------
    >>> merge_touching([("A", 0.0, 1.0), ("B", 0.0, 1.0), ("A", 1.0, 2.0), ("A", 3.0, 4.0)])
    [('A', 0.0, 2.0), ('A', 3.0, 4.0), ('B', 0.0, 1.0)]
    """
    out: list[tuple[str, float, float]] = []
    for agv, t0, t1 in sorted(spans, key=lambda s: (natural_key(s[0]), s[1], s[2])):
        if out and out[-1][0] == agv and t0 <= out[-1][2] + EPS:
            out[-1] = (agv, out[-1][1], max(out[-1][2], t1))
        else:
            out.append((agv, t0, t1))
    return out


def agv_states(results: Results) -> tuple[dict[str, list[tuple[str, float, float]]], bool]:
    """State intervals per state: ``{state: [(agv, t0, t1), ...]}`` and whether loads are known.

    Examples
    --------
    >>> from pathlib import Path
    >>> from workshop_sim.core.trace import Event, Move
    >>> r = Results(Path("."), [Move("A", "J", (0, 0), (0, 1), 1.0, 2.0)],
    ...             [Event(1.0, "A", "J", "assigned"), Event(2.0, "A", "J", "completed"),
    ...              Event(3.0, "B", "", "wait_start"), Event(4.0, "B", "", "wait_end")])
    >>> states, known = agv_states(r)
    >>> states["idle"]
    [('A', 0.0, 1.0), ('A', 2.0, 4.0), ('B', 0.0, 4.0)]
    >>> states["moving"], states["waiting"], known
    ([('A', 1.0, 2.0)], [('B', 3.0, 4.0)], False)
    >>> r = Results(Path("."), [], [Event(0.0, "A", "J", "load_start", "at=0,0 duration=2"),
    ...                             Event(2.0, "A", "J", "load_end", "at=0,0")])
    >>> agv_states(r)[0]["handling"]
    [('A', 0.0, 2.0)]
    >>> r = Results(Path("."), [Move("A", "charge:C", (0, 0), (0, 1), 0.0, 1.0)],
    ...             [Event(1.0, "A", "charge:C", "charge_start", "at=0,1 charger=C soc=0.1"),
    ...              Event(3.0, "A", "charge:C", "charge_end", "at=0,1 soc=0.9"),
    ...              Event(4.0, "A", "", "breakdown", "at=0,1"),
    ...              Event(6.0, "A", "", "repaired", "at=0,1")])
    >>> states = agv_states(r)[0]
    >>> states["to_charger"], states["charging"], states["broken"], states["moving"]
    ([('A', 0.0, 1.0)], [('A', 1.0, 3.0)], [('A', 4.0, 6.0)], [])
    >>> states["idle"]
    [('A', 3.0, 4.0)]
    """
    end = results.end
    pickups = results.pickups
    spans = task_spans(results.events, results.moves, pickups, end)
    busy: dict[str, list[tuple[float, float]]] = defaultdict(list)
    out: dict[str, list[tuple[str, float, float]]] = {s: [] for s in STATES}
    for s in spans:
        busy[s.agv].append((s.t_assigned, s.t_completed))
        if s.t_loaded is not None and s.t_completed > s.t_loaded:
            out["loaded"].append((s.agv, s.t_loaded, s.t_completed))
    energy = energy_spans(results.events, results.agvs, end)
    out["charging"] = [(a, t0, t1) for a, own in energy["charging"].items() for t0, t1 in own]
    out["broken"] = [(a, t0, t1) for a, own in energy["broken"].items() for t0, t1 in own]
    to_charger = [(m.agv, m.t_depart, m.t_arrive) for m in results.moves if is_charge_task(m.task)]
    to_charger += [(a, t0, t1) for a, own in energy["charger_wait"].items() for t0, t1 in own]
    out["to_charger"] = merge_touching(to_charger)
    wait_list = waits(results.events, results.moves, end)
    # A wait on a trip to a charger is a wait, but, like the trip, not idle time.
    for agv, t0, t1 in out["charging"] + out["broken"] + out["to_charger"]:
        busy[agv].append((t0, t1))
    for w in wait_list:
        if is_charge_task(w.task):
            busy[w.agv].append((w.t_start, w.t_end))
    for agv in results.agvs:
        out["idle"].extend((agv, a, b) for a, b in _complement(busy[agv], 0.0, end))
    out["moving"] = merge_touching(
        (m.agv, m.t_depart, m.t_arrive) for m in results.moves if not is_charge_task(m.task)
    )
    out["waiting"] = [(w.agv, w.t_start, w.t_end) for w in wait_list]
    for act in activities(results.events, end):
        state = "turning" if act.kind == "turning" else "handling"
        out[state].append((act.agv, act.t_start, act.t_end))
    legs = any(e.event == "planned" and "reason" in e.fields for e in results.events)
    return out, pickups is not None or legs


def draw_agv_gantt(results: Results, *, window: tuple[float, float] | None = None):
    """Draw the per-AGV timeline of a run on a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Its ``chart_artists`` attribute is the :class:`AgvGanttArtists` drawn.

    Examples
    --------
    >>> from pathlib import Path
    >>> from workshop_sim.core.trace import Event, Move
    >>> r = Results(Path("."), [Move("A", "J", (0, 0), (0, 1), 1.0, 2.0)],
    ...             [Event(1.0, "A", "J", "assigned"), Event(2.0, "A", "J", "completed")])
    >>> art = draw_agv_gantt(r).chart_artists
    >>> art.rows, art.counts["moving"], art.counts["idle"]
    (['A'], {'A': 1}, {'A': 1})
    """
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    states, loaded_known = agv_states(results)
    rows = results.agvs
    y_of = {a: i for i, a in enumerate(rows)}
    fig = Figure(figsize=rows_figsize(len(rows)), layout="constrained")
    ax = fig.add_subplot()
    art = AgvGanttArtists(rows=rows, loaded_known=loaded_known)
    handles = []
    for state, (color, height, shift) in STATES.items():
        spans = states[state]
        if window is not None:
            spans = [
                (a, t0, t1) for _r, a, t0, t1 in clip_windows([("", *s) for s in spans], window)
            ]
        art.counts[state] = {}
        for agv, _t0, _t1 in spans:
            art.counts[state][agv] = art.counts[state].get(agv, 0) + 1
        if not spans:
            continue
        verts = rect_vertices([(t0, t1, y_of[agv]) for agv, t0, t1 in spans], height, shift)
        coll = PolyCollection(verts, facecolors=color, edgecolors="none", zorder=2)
        ax.add_collection(coll)
        art.states[state] = coll
        handles.append(Patch(facecolor=color, label=state_label(state)))
    if not loaded_known:
        handles.append(Patch(facecolor="none", edgecolor="none", label="loaded: unknown"))
    end = results.end
    lo, hi = window if window is not None else (0.0, max(end, 1.0))
    ax.set_xlim(lo, hi)
    ax.set_ylim(len(rows) - 0.5 if rows else 0.5, -0.5)
    step = thin_labels(len(rows))
    ax.set_yticks(range(0, len(rows), step))
    ax.set_yticklabels(rows[::step], fontsize="small")
    colors = agv_colors(rows)
    for label, agv in zip(ax.get_yticklabels(), rows[::step], strict=True):
        label.set_color(colors[agv])
    ax.set_xlabel("time (T)")
    ax.set_ylabel("AGV")
    ax.grid(axis="x", color="0.85", linewidth=0.5, zorder=0)
    ax.set_axisbelow(True)
    n_wait = sum(art.counts["waiting"].values())
    title = f"What each AGV did: {plural(len(rows), 'AGV')}, {plural(n_wait, 'wait')}"
    n_turn, n_handle = (sum(art.counts[s].values()) for s in ("turning", "handling"))
    if n_turn or n_handle:
        title += f", {plural(n_turn, 'turn')}, {plural(n_handle, 'handling stop')}"
    n_charge, n_broken = (sum(art.counts[s].values()) for s in ("charging", "broken"))
    if n_charge or n_broken:
        title += f", {plural(n_charge, 'charge')}, {plural(n_broken, 'breakdown')}"
    ax.set_title(title)
    if handles:
        art.legend = legend_outside(ax, handles, title="state")
    fig.chart_artists = art
    return fig
