"""The paper's worked example (Section VI, Fig. 9–12, Tables 3–5), reproduced end to end.

Two AGVs on the 10x10 floor of ``scenarios/paper_two_agvs.yaml`` are planned in
sequence, AGV#1 first.  Without coordination AGV#2 takes Table 3's route and
shares segment A45-A46 (and cells A45, A46) with AGV#1 at the same time (Fig. 10).
With load balancing, the lengths of AGV#1's segments are rewritten from its
schedule (Table 4) before AGV#2 is planned on ``balanced_length``; AGV#2 then takes
Table 5's route and the time windows no longer overlap (Figs. 11–12).

Routes are planned with A* by default, deterministic also where two routes tie
(see :mod:`workshop_sim.experiments.paper_layout`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from workshop_sim.core.errors import UserError
from workshop_sim.core.grid import Cell, GridMap
from workshop_sim.core.seeding import derive_rng
from workshop_sim.core.segment import segment_key
from workshop_sim.core.trace import Move
from workshop_sim.experiments.paper_layout import label
from workshop_sim.io.results import atomic_output_dir, write_json
from workshop_sim.planning import path_length, plan
from workshop_sim.policies.load_balancing.balancing import (
    Schedule,
    apply_balanced_lengths,
    balanced_lengths,
    preset_range,
)

#: The shipped scenario of the example, next to the package in a source checkout.
PAPER_SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "paper_two_agvs.yaml"


def paper_segment(a: Cell, b: Cell) -> str:
    """Paper label of the undirected segment ``a-b``, smaller cell first.

    Examples
    --------
    >>> paper_segment((3, 3), (3, 2))
    'A43-A44'
    """
    lo, hi = sorted((tuple(a), tuple(b)))
    return f"{label(lo)}-{label(hi)}"


def schedule_moves(agv: str, schedule: Schedule) -> list[Move]:
    """The schedule as trace moves, so the project's window and overlap rules apply to it."""
    return [
        Move(agv, "", tuple(a), tuple(b), t0, t1)
        for a, b, t0, t1 in zip(
            schedule.path, schedule.path[1:], schedule.times, schedule.times[1:], strict=False
        )
    ]


def time_windows(schedules: dict[str, Schedule]) -> tuple[list, list]:
    """Segment and cell time windows ``(paper label, agv, t0, t1)`` of planned schedules.

    A segment is occupied from entry to exit; a cell, as in the project's
    collision check, from when the AGV starts moving into it until it arrives at
    the next cell (the last cell until every AGV has finished).
    """
    from workshop_sim.plots.derive import cell_windows

    moves = [m for agv, s in schedules.items() for m in schedule_moves(agv, s)]
    end = max(s.times[-1] for s in schedules.values())
    segments = [(paper_segment(m.src, m.dst), m.agv, m.t_depart, m.t_arrive) for m in moves]
    cells_ = []
    for row, agv, t0, t1 in cell_windows(moves, end=end):
        r, c = (int(x) for x in row.split(","))
        cells_.append((label((r, c)), agv, t0, t1))
    return segments, cells_


def conflicts(schedules: dict[str, Schedule]) -> list[dict[str, Any]]:
    """Every segment or cell two AGVs occupy at once, as JSON-ready dicts."""
    from workshop_sim.plots.time_windows import find_overlaps

    segments, cells_ = time_windows(schedules)
    out = []
    for kind, windows in (("segment", segments), ("cell", cells_)):
        for o in find_overlaps(windows):
            out.append(
                {
                    "kind": kind,
                    "where": o.row,
                    "agvs": [o.agv_a, o.agv_b],
                    "t_start": o.t_start,
                    "t_end": o.t_end,
                }
            )
    return out


def _routes_json(schedules: dict[str, Schedule]) -> dict[str, Any]:
    return {
        agv: {"path": [label(c) for c in s.path], "times": list(s.times)}
        for agv, s in schedules.items()
    }


def run_example(
    scenario_path: str | Path = PAPER_SCENARIO, planner: str = "astar", seed: int = 0
) -> dict[str, Any]:
    """Plan the example without and with load balancing and return ``example.json``'s content.

    The planned schedules
    (:class:`~workshop_sim.policies.load_balancing.balancing.Schedule`) are under the key
    ``"schedules"`` (``before``/``after`` -> AGV id -> schedule) and the grid under
    ``"grid"``; :func:`reproduce_example` drops both from the file.

    Parameters
    ----------
    scenario_path : path, optional
        A two-AGV scenario; default ``scenarios/paper_two_agvs.yaml``.  Each AGV
        drives to the dropoff of its own task; tasks are planned by priority.
    planner : str, optional
        Planner registry name (default ``"astar"``, deterministic).
    seed : int, optional
        Root seed for a stochastic planner (ACO).
    """
    from workshop_sim.scenario.load import load_scenario

    scenario = load_scenario(scenario_path)
    grid = scenario.grid
    starts = {a.id: a.start for a in scenario.agvs}
    speeds = {a.id: a.speed for a in scenario.agvs}
    order = sorted(
        (t for t in scenario.tasks if t.agv is not None), key=lambda t: (t.priority, t.release)
    )
    if len(order) != 2 or len({t.agv for t in order}) != 2:
        raise UserError(f"{scenario_path}: the example needs two tasks, each fixed to its own AGV")
    window = scenario.coordination.window
    params = scenario.planner.params if planner == scenario.planner.algorithm else {}
    graph = grid.to_graph()

    def route(agv: str, goal: Cell, weight: str) -> Schedule:
        result = plan(
            graph,
            starts[agv],
            goal,
            planner=planner,
            weight=weight,
            rng=derive_rng(seed, "example", agv, weight),
            **params,
        )
        if not result.success:
            raise UserError(f"{scenario_path}: no route for {agv} to {goal}")
        return Schedule.driven(grid, result.path, speeds[agv])

    first, second = order
    lead = route(first.agv, first.dropoff, "length")
    before = {first.agv: lead, second.agv: route(second.agv, second.dropoff, "length")}
    table = balanced_lengths(graph, {first.agv: lead}, window=window)
    apply_balanced_lengths(graph, table)
    after = {first.agv: lead, second.agv: route(second.agv, second.dropoff, "balanced_length")}

    table4 = []
    preset = {}
    for a, b, t in lead.passages():
        preset[paper_segment(a, b)] = sorted(paper_segment(*s) for s in preset_range(graph, a, b))
        seg = table[segment_key(a, b)]
        p = next(p for p in seg.passages if p.time == t)
        table4.append(
            {
                "segment": paper_segment(a, b),
                "alpha": seg.alpha,
                "P": seg.P,
                "L": seg.L,
                "M": p.M,
                "m": p.m,
                "n": p.n,
                "N": p.N,
            }
        )
    return {
        "scenario": scenario.name,
        "planner": planner,
        "window": window,
        "table4": table4,
        "preset_range": preset,
        "before": _routes_json(before),
        "after": _routes_json(after),
        "lengths": {
            "before": {a: path_length(graph, s.path) for a, s in before.items()},
            "after": {a: path_length(graph, s.path) for a, s in after.items()},
        },
        "conflicts_before": conflicts(before),
        "conflicts_after": conflicts(after),
        "schedules": {"before": before, "after": after},
        "grid": grid,
    }


def _route_text(entry: dict[str, Any]) -> tuple[str, str]:
    return "-".join(entry["path"]), "-".join(f"{t:.1f}T" for t in entry["times"])


def example_markdown(result: dict[str, Any]) -> str:
    """``example.md``: Tables 3–5 and the conflicts, as Markdown."""
    lines = [f"# Worked example ({result['scenario']}, planner {result['planner']})", ""]
    for title, key in (
        ("Table 3: routes planned in sequence, no coordination", "before"),
        ("Table 5: routes after load balancing", "after"),
    ):
        lines += [f"## {title}", "", "| AGV | path | times | length (m) |", "|---|---|---|---|"]
        for agv, entry in result[key].items():
            path, times = _route_text(entry)
            length = result["lengths"][key][agv]
            lines.append(f"| {agv} | {path} | {times} | {length:.2f} |")
        lines.append("")
        found = result[f"conflicts_{key}"]
        lines.append(f"Conflicts: {len(found)}.")
        for c in found:
            lines.append(
                f"- {c['kind']} {c['where']}: {c['agvs'][0]} and {c['agvs'][1]} "
                f"from {c['t_start']:.2f} T to {c['t_end']:.2f} T"
            )
        lines.append("")
        if key == "before":
            lines += [
                f"## Table 4: balanced segment lengths (W = {result['window']:g} T)",
                "",
                "| segment | M | m | alpha | n | N | P | L (m) |",
                "|---|---|---|---|---|---|---|---|",
            ]
            lines += [
                f"| {r['segment']} | {r['M']} | {r['m']} | {r['alpha']:.4f} | {r['n']} | "
                f"{r['N']} | {r['P']:.4f} | {r['L']:.4f} |"
                for r in result["table4"]
            ]
            lines += ["", "Preset range of each segment (M segments, m of them impassable):", ""]
            lines += [f"- {seg}: {', '.join(near)}" for seg, near in result["preset_range"].items()]
            lines.append("")
    return "\n".join(lines)


def _draw_windows(path: Path, windows: list, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from workshop_sim.plots.style import rows_figsize
    from workshop_sim.plots.time_windows import draw_time_windows, order_rows

    fig = Figure(figsize=rows_figsize(len(order_rows(windows)), width=9.0))
    ax = fig.add_subplot()
    draw_time_windows(ax, windows)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def _draw_paths(path: Path, grid: GridMap, result: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from workshop_sim.experiments.paper_layout import cell_of
    from workshop_sim.plots.style import agv_colors

    fig = Figure(figsize=(6.0, 6.0))
    ax = fig.add_subplot()
    ax.imshow(grid.blocked, cmap="Greys", vmin=0, vmax=1.4, origin="upper")
    colors = agv_colors(result["after"])
    for agv, entry in result["before"].items():
        if entry["path"] != result["after"][agv]["path"]:
            rc = [cell_of(x) for x in entry["path"]]
            ax.plot(
                [c for _, c in rc],
                [r for r, _ in rc],
                "--",
                color=colors[agv],
                alpha=0.5,
                label=f"{agv} before",
            )
    for agv, entry in result["after"].items():
        rc = [cell_of(x) for x in entry["path"]]
        ax.plot([c for _, c in rc], [r for r, _ in rc], "-o", color=colors[agv], label=agv)
    for r in range(grid.rows):
        for c in range(grid.cols):
            if r < 9 and c < 9:
                shade = "0.85" if grid.blocked[r, c] else "0.4"
                ax.text(c, r, label((r, c)), ha="center", va="center", fontsize=5, color=shade)
    ax.set_xticks(range(grid.cols))
    ax.set_yticks(range(grid.rows))
    ax.set_title("Routes after load balancing (Fig. 11)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def reproduce_example(
    out_dir: str | Path,
    scenario_path: str | Path = PAPER_SCENARIO,
    planner: str = "astar",
    seed: int = 0,
) -> dict[str, Any]:
    """Write the worked example to ``out_dir`` and return ``example.json``'s content.

    Files: ``example.json`` (``table4``, ``before``, ``after``,
    ``conflicts_before``, ``conflicts_after``, ``lengths``), ``example.md``,
    ``fig10_time_windows.png``, ``fig11_paths.png`` and
    ``fig12_time_windows.png``, written atomically.  This is what
    ``workshop-sim reproduce example --out DIR`` runs.
    """
    result = run_example(scenario_path, planner=planner, seed=seed)
    schedules = result.pop("schedules")
    grid = result.pop("grid")
    with atomic_output_dir(out_dir, kind="reproduce") as tmp:
        write_json(tmp / "example.json", result)
        (tmp / "example.md").write_text(example_markdown(result))
        for name, key, title in (
            ("fig10_time_windows.png", "before", "Time windows without coordination (Fig. 10)"),
            ("fig12_time_windows.png", "after", "Time windows after load balancing (Fig. 12)"),
        ):
            segments, _cells = time_windows(schedules[key])
            _draw_windows(tmp / name, segments, title)
        _draw_paths(tmp / "fig11_paths.png", grid, result)
    return result
