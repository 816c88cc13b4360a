"""Benchmark of the result pictures on a 20-AGV, 200-job run (target: Gantt charts in <= 5 s).

The run is simulated once (A*, 20 AGVs with 200 pickup-and-dropoff jobs released
one per T on ``tests/data/warehouse-10-20-10-2-1.map``, seeded) into a temporary
results folder without pictures.  Then, from that folder, each picture is
drawn and saved (PNG, 100 dpi) ``--repeat`` times and the median reported:

* ``gantt.png`` (shared cells, at most 60 rows) and ``agv_gantt.png``: the target;
* ``layout.png``, and ``gantt.png`` with every cell (``--gantt-all``);
* the speed-up of the vectorised drawing (one ``PolyCollection`` per AGV)
  over a baseline that draws the same all-cells chart one bar at a time with
  ``Axes.barh``, run side by side in this process (ratio of CPU times,
  because other processes may share the machine).

Run from the repository root::

    python benchmarks/bench_plots.py --repeat 3 --baseline-repeat 1
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from workshop_sim.core.seeding import derive_rng
from workshop_sim.io.movingai import read_map
from workshop_sim.plots.agv_gantt import draw_agv_gantt
from workshop_sim.plots.derive import load_results
from workshop_sim.plots.gantt import draw_gantt, gantt_windows
from workshop_sim.plots.layout import draw_layout
from workshop_sim.plots.style import agv_colors, rows_figsize
from workshop_sim.plots.time_windows import order_rows
from workshop_sim.run import run_scenario
from workshop_sim.scenario.model import AgvSpec, Scenario, SimulationSpec, TaskSpec

MAP = Path(__file__).parents[1] / "tests/data/warehouse-10-20-10-2-1.map"


def big_scenario(agvs: int = 20, jobs: int = 200, seed: int = 1) -> Scenario:
    """``agvs`` AGVs and ``jobs`` pickup-and-dropoff jobs on distinct random free cells."""
    grid = read_map(MAP)
    rng = derive_rng(seed, "bench-plots")
    free = grid.free_cells()
    idx = rng.choice(len(free), size=agvs + 2 * jobs, replace=False)
    cells = [free[i] for i in idx]
    fleet = tuple(AgvSpec(f"AGV{i + 1}", cells[i]) for i in range(agvs))
    tasks = tuple(
        TaskSpec(
            f"J{j + 1}",
            pickup=cells[agvs + 2 * j],
            dropoff=cells[agvs + 2 * j + 1],
            priority=int(rng.integers(0, 3)),
            release=float(j),
        )
        for j in range(jobs)
    )
    return Scenario(
        f"bench-{agvs}x{jobs}", grid, fleet, tasks, seed=seed, simulation=SimulationSpec(until=1e5)
    )


def timed(fn, repeat: int) -> tuple[float, float, object]:
    """Median wall and CPU seconds of ``fn()`` over ``repeat`` calls, and its last result."""
    walls, cpus = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), out


def baseline_gantt_all(results, path: Path) -> None:
    """The all-cells chart drawn the obvious way: one ``barh`` rectangle per window."""
    from matplotlib.figure import Figure

    windows, waits = gantt_windows(results, "cell", gantt_all=True)
    rows = order_rows(windows + waits)
    y = {r: i for i, r in enumerate(rows)}
    colors = agv_colors(results.agvs)
    fig = Figure(figsize=rows_figsize(len(rows)), layout="constrained")
    ax = fig.add_subplot()
    for r, a, t0, t1 in windows:
        ax.barh(y[r], t1 - t0, left=t0, height=0.7, color=colors[a])
    for r, a, t0, t1 in waits:
        ax.barh(y[r] + 0.26, t1 - t0, left=t0, height=0.22, fill=False, edgecolor=colors[a])
    ax.set_ylim(len(rows) - 0.5, -0.5)
    ax.set_xlabel("time (T)")
    fig.savefig(path, dpi=100)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agvs", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline-repeat", type=int, default=1, help="the baseline is slow")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="bench-plots-"))
    t0 = time.perf_counter()
    run_scenario(big_scenario(args.agvs, args.jobs), tmp / "run", plots=False)
    sim_s = time.perf_counter() - t0
    out = tmp / "run"
    w, c, results = timed(lambda: load_results(out), args.repeat)
    print(
        f"run: {len(results.moves)} moves, {len(results.events)} events, "
        f"makespan {results.end:.1f} T, simulated in {sim_s:.1f} s"
    )
    print()
    print("| picture | median wall s | median CPU s |")
    print("|---|---:|---:|")
    print(f"| read moves.csv + events.csv | {w:.2f} | {c:.2f} |")

    def save(fig, name):
        fig.savefig(out / name, dpi=100)
        return fig

    cases = {
        "gantt.png (shared cells, <= 60 rows)": lambda: save(draw_gantt(results), "gantt.png"),
        "agv_gantt.png": lambda: save(draw_agv_gantt(results), "agv_gantt.png"),
        "layout.png": lambda: save(draw_layout(results), "layout.png"),
        "gantt.png --gantt-all": lambda: save(draw_gantt(results, gantt_all=True), "all.png"),
    }
    timing = {}
    for name, fn in cases.items():
        timing[name] = timed(fn, args.repeat)
        fig = timing[name][2]
        rows = getattr(fig.chart_artists, "rows", None)
        label = f"{name} ({len(rows)} rows)" if rows is not None else name
        print(f"| {label} | {timing[name][0]:.2f} | {timing[name][1]:.2f} |")
    gantts = [timing[k] for k in ("gantt.png (shared cells, <= 60 rows)", "agv_gantt.png")]
    print(
        f"| **both Gantt charts** | **{sum(t[0] for t in gantts):.2f}** | "
        f"{sum(t[1] for t in gantts):.2f} |"
    )
    bw, bc, _ = timed(
        lambda: baseline_gantt_all(results, out / "baseline.png"), args.baseline_repeat
    )
    print(f"| baseline: --gantt-all one barh per bar | {bw:.2f} | {bc:.2f} |")
    print()
    print(
        f"vectorised --gantt-all vs one-barh-per-bar baseline: "
        f"{bc / timing['gantt.png --gantt-all'][1]:.1f}x less CPU time"
    )


if __name__ == "__main__":
    main()
