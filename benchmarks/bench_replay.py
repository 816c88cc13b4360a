"""Benchmark of replay.html on the 20-AGV, 200-job runs of bench_plots.py (about 30k moves).

Targets: the page is at most 5 MB and ready (trace parsed, first
frame drawn: ``data-ready="true"``) within 2 s in headless Chromium.

For each instance seed, the run is simulated once into a temporary folder
without pictures, then ``replay.html`` is written (median of ``--repeat``) and
opened ``--launches`` times in headless Chromium with ``--dump-dom``.  Reported
per seed:

* the page size and the time to write it;
* ``ready ms``: ``performance.now()`` when the page set ``data-ready`` (time
  since navigation start, as the page measures it; median over launches);
* the wall time of a whole Chromium launch on the page, and as a ratio to a
  baseline launch on an empty page run side by side (same flags, alternated),
  which is what starting the browser costs anyway.

Run from the repository root::

    python benchmarks/bench_replay.py --seeds 1 2 3 --launches 3
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from bench_plots import big_scenario

from workshop_sim.replay import write_replay
from workshop_sim.replay.browser import body_attributes, dump_dom, page_url
from workshop_sim.run import run_scenario

SIZE_LIMIT_MB = 5.0
READY_LIMIT_MS = 2000.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agvs", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=200)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--repeat", type=int, default=3, help="writes of replay.html per seed")
    ap.add_argument("--launches", type=int, default=3, help="Chromium launches per page")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="bench-replay-"))
    empty = tmp / "empty.html"
    empty.write_text("<!DOCTYPE html><html><body data-ready=true></body></html>")
    print(
        "| seed | moves | AGVs | t_end T | replay.html MB | write s | ready ms (median, max) "
        "| launch wall s | empty-page launch s | ratio |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    worst_size = worst_ready = 0.0
    for seed in args.seeds:
        out = tmp / f"run-{seed}"
        run_scenario(big_scenario(args.agvs, args.jobs, seed=seed), out, plots=False)
        writes = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            page = write_replay(out)
            writes.append(time.perf_counter() - t0)
        size_mb = page.stat().st_size / 1e6
        ready, walls, base = [], [], []
        body: dict[str, str] = {}
        for _ in range(args.launches):
            base.append(dump_dom(page_url(empty), budget_ms=None).wall_s)
            launch = dump_dom(page_url(page, "t=0"), budget_ms=None)
            body = body_attributes(launch.stdout)
            if body.get("data-ready") != "true" or launch.console:
                raise SystemExit(f"seed {seed}: page not ready or console output: {launch.console}")
            ready.append(float(body["data-ready-ms"]))
            walls.append(launch.wall_s)
        worst_size = max(worst_size, size_mb)
        worst_ready = max(worst_ready, max(ready))
        wall, b = statistics.median(walls), statistics.median(base)
        print(
            f"| {seed} | {body['data-moves']} | {body['data-agvs']} "
            f"| {float(body['data-t-end']):.1f} "
            f"| {size_mb:.2f} | {statistics.median(writes):.2f} "
            f"| {statistics.median(ready):.0f}, {max(ready):.0f} | {wall:.2f} | {b:.2f} "
            f"| {wall / b:.2f} |"
        )
    print()
    print(
        f"largest page {worst_size:.2f} MB (limit {SIZE_LIMIT_MB:.0f} MB), slowest ready "
        f"{worst_ready:.0f} ms (limit {READY_LIMIT_MS:.0f} ms)"
    )


if __name__ == "__main__":
    main()
