"""Growth of CPU per simulated move from a small to a large fleet, measured in interleaved rounds.

The target is a ratio: under ``reservation``, CPU per move at 200 AGVs over CPU per
move at 25 (``fleet_scenario(N, 5, seed)``, seeds 1-3) at most 1.5.  On a shared machine a
ratio of two runs taken minutes apart measures the load as much as the code, so each round
runs, for every seed, the small fleet and then the large one back to back (each a capped
child process of ``benchmarks/bench_scale.py``, CPU being the child's own process time), and
the rounds are repeated.  Reported: every run with the 1-minute load average when it
started, the growth per round and seed, and per seed the median and the spread (min-max)
over the rounds; CPU per job too, since a change in how far the AGVs drive changes the
number of moves.

With ``--baseline DIR`` (the root of another checkout, for example an exported older
commit) every run is also made with that tree's code right after this one's, so the two
are compared under the same load.

Run from the repository root::

    python benchmarks/bench_growth.py                      # reservation, 25 vs 200, seeds 1-3
    python benchmarks/bench_growth.py --rounds 5 --seeds 1
    python benchmarks/bench_growth.py --baseline /tmp/old  # old code side by side
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))

from bench_scale import run_capped  # noqa: E402


def growth_rows(runs: list[dict]) -> list[str]:
    """Per code, seed and round: CPU per move large / small, then the median and spread.

    Examples
    --------
    >>> runs = [
    ...     dict(code="this", seed=1, round=r, agvs=n, status="ok", cpu_per_move_ms=ms)
    ...     for r, (a, b) in enumerate([(0.1, 0.12), (0.1, 0.13)])
    ...     for n, ms in ((25, a), (200, b))
    ... ]
    >>> print("\\n".join(growth_rows(runs)[2:]))
    | this | 1 | 1.20× 1.30× | 1.25× | 1.20–1.30× |
    """
    lines = [
        "| code | seed | growth per round | median | spread |",
        "|---|---:|---|---:|---|",
    ]
    for code in dict.fromkeys(r["code"] for r in runs):
        for seed in sorted({r["seed"] for r in runs if r["code"] == code}):
            ratios = []
            for rnd in sorted({r["round"] for r in runs}):
                pair = sorted(
                    (r for r in runs if (r["code"], r["seed"], r["round"]) == (code, seed, rnd)),
                    key=lambda r: r["agvs"],
                )
                if len(pair) == 2 and all(r["status"] == "ok" for r in pair):
                    ratios.append(pair[1]["cpu_per_move_ms"] / pair[0]["cpu_per_move_ms"])
            if not ratios:
                lines.append(f"| {code} | {seed} | not measured | – | – |")
                continue
            each = " ".join(f"{g:.2f}×" for g in ratios)
            lines.append(
                f"| {code} | {seed} | {each} | {statistics.median(ratios):.2f}× | "
                f"{min(ratios):.2f}–{max(ratios):.2f}× |"
            )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--fleets", type=int, nargs=2, default=[25, 200], metavar=("SMALL", "LARGE")
    )
    parser.add_argument("--jobs", type=int, default=5)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    from workshop_sim.policies.reservation.policy import ReservationPolicy

    parser.add_argument("--policy", default=ReservationPolicy.name)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--cpu-cap", type=float, default=120.0)
    parser.add_argument("--baseline", type=Path, help="root of another checkout to run too")
    args = parser.parse_args()
    codes: list[tuple[str, Path | None]] = [("this", None)]
    if args.baseline is not None:
        codes.append(("baseline", args.baseline.resolve()))
    print(
        "| code | round | seed | AGVs | load avg | status | jobs done | makespan T | "
        "conflict wait T | check | moves | CPU s | CPU ms/move | CPU ms/job |"
    )
    print("|---|---:|---:|---:|---:|---|---:|---:|---:|---|---:|---:|---:|---:|", flush=True)
    runs = []
    for rnd in range(1, args.rounds + 1):
        for seed in args.seeds:
            for agvs in args.fleets:
                for name, code in codes:
                    load = os.getloadavg()[0]
                    r = run_capped(args.policy, agvs, args.jobs, seed, args.cpu_cap, code)
                    r.update(code=name, round=rnd, load=load)
                    runs.append(r)
                    ok = r["status"] == "ok"
                    print(
                        f"| {name} | {rnd} | {seed} | {agvs} | {load:.1f} | {r['status']} | "
                        + (
                            f"{r['completed']}/{r['total']} | {r['makespan']:.1f} | "
                            f"{r['conflict_wait']:.1f} | {r['check']} | {r['moves']} | "
                            f"{r['cpu_s']:.2f} | {r['cpu_per_move_ms']:.4f} | "
                            f"{1e3 * r['cpu_s'] / r['total']:.2f} |"
                            if ok
                            else "– | – | – | – | – | – | – | – |"
                        ),
                        flush=True,
                    )
    print()
    print("\n".join(growth_rows(runs)))


if __name__ == "__main__":
    main()
