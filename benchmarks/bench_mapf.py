"""MAPF benchmark: every coordination policy on MovingAI instances, as ``workshop-sim mapf``.

Instances (one-shot, unit speed, the first N rows of a scen file):

* ``random-32-32-10`` with ``random-32-32-10-random-1.scen`` at N = 25, 50, 100, 200, 400;
* ``warehouse-10-20-10-2-1`` with ``warehouse-10-20-10-2-1-random-1.scen`` (1,000 rows
  drawn from free cells by :func:`workshop_sim.mapf.instance.random_scen_rows`, seed 1) at
  N = 50, 100, 200, 1000.

Policies: every registered policy with ``mapf`` support, from the policy registry.  A
step-synchronous one (``pibt``) runs with the workshop's rule (no following) and with
``--following`` (the MAPF rule, for the anchor; its trace cannot be written), on
tie-breaking seeds 0, 1, 2; the workshop policies (``none``, ``load-balancing``,
``reservation``) run 4-connected, and also 8-connected on random-32-32-10 at N = 100.

Every run is a separate ``workshop-sim mapf ... --json`` process with a wall-clock cap
(``--cap``, default 300 s) and the simulated-time cap ``--until`` (default 1000 T), so the
benchmark always terminates; a run over the cap is reported as such.  ``runtime`` is the
solve time the command reports (wall seconds, excluding start-up and file reading).

Run from the repository root::

    python benchmarks/bench_mapf.py                 # everything (the figures of docs/benchmarks.md)
    python benchmarks/bench_mapf.py --quick         # N <= 100, pibt and the baseline only
    python benchmarks/bench_mapf.py --json out.json # also keep the raw figures
    python benchmarks/bench_mapf.py --policies reservation --maps random  # some rows only
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"
RANDOM = ("random-32-32-10.map", "random-32-32-10-random-1.scen", (25, 50, 100, 200, 400))
WAREHOUSE = (
    "warehouse-10-20-10-2-1.map",
    "warehouse-10-20-10-2-1-random-1.scen",
    (50, 100, 200, 1000),
)
#: The reference Python PIBT: N -> (makespan, SoC, time in s).
ANCHOR = {
    50: (58, 1376, 0.07),
    100: (62, 3220, 0.19),
    200: (53, 6916, 0.35),
    400: (None, 18864, 0.74),
}


def mapf_entries() -> tuple[list[str], list[str]]:
    """The registered policies ``mapf`` runs: step-synchronous ones, and workshop ones.

    Both in registry order (the first workshop policy is the reactive baseline).
    """
    from workshop_sim.policies.registry import POLICIES

    supported = [e for e in POLICIES.values() if e.mapf is not None]
    stepped = [e.name for e in supported if e.mapf.one_shot is not None]
    workshop = [e.name for e in supported if e.mapf.one_shot is None]
    return stepped, workshop


def connectivities(policy: str) -> tuple[int, ...]:
    """The map connectivities ``policy`` runs on under ``mapf``."""
    from workshop_sim.policies.registry import POLICIES

    return POLICIES[policy].mapf.connectivity


def run(
    map_name: str,
    scen: str,
    n: int,
    policy: str,
    connectivity: int,
    cap: float,
    until: float,
    seed: int = 0,
    following: bool = False,
) -> dict:
    """One ``workshop-sim mapf --json`` run in its own process; ``status`` says how it ended."""
    argv = [sys.executable, "-m", "workshop_sim", "mapf", str(DATA / map_name), str(DATA / scen)]
    argv += ["--agents", str(n), "--policy", policy, "--connectivity", str(connectivity)]
    argv += ["--until", str(until), "--seed", str(seed), "--json"]
    if following:
        argv.append("--following")
    row = {"map": map_name, "agents": n, "policy": policy, "connectivity": connectivity}
    row.update(seed=seed, following=following)
    try:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=cap, check=False)
    except subprocess.TimeoutExpired:
        return {**row, "status": f"over the {cap:g} s cap"}
    if done.returncode not in (0, 1):
        return {**row, "status": f"error: {done.stderr.strip().splitlines()[-1:]}"}
    return {**row, **json.loads(done.stdout), "status": "ok"}


def ratio(value: float | None, bound: float | None) -> str:
    return "-" if value is None or not bound else f"{value / bound:.3f}"


def table(rows: list[dict]) -> str:
    """Markdown: one line per run."""
    out = [
        "| map | N | conn | policy | success | SoC | SoC / LB | makespan | makespan / LB "
        "| runtime (s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        name = r["policy"] + (" (following)" if r["following"] else "")
        if r["status"] != "ok":
            cells = [r["status"], "", "", "", "", ""]
        else:
            cells = [
                str(r["success"]),
                f"{r['soc']:.0f}",
                ratio(r["soc"], r["soc_lb"]),
                f"{r['makespan']:.0f}",
                ratio(r["makespan"], r["makespan_lb"]),
                f"{r['runtime_s']:.2f}",
            ]
        out.append(
            f"| {r['map'].removesuffix('.map')} | {r['agents']} | {r['connectivity']} | {name} | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(out)


def following_table(rows: list[dict]) -> str:
    """Markdown: PIBT with and without following, per N, over the tie-breaking seeds.

    The cost of the rule is the mean SoC ratio over the seeds where both succeeded.
    """
    out = [
        "| map | N | anchor SoC | SoC following, per seed | SoC no following, per seed "
        "| cost of the rule (both succeeded) |",
        "|---|---|---|---|---|---|",
    ]
    for map_name, n in sorted({(r["map"], r["agents"]) for r in rows}):
        group = [r for r in rows if (r["map"], r["agents"]) == (map_name, n)]
        by = {(r["seed"], r["following"]): r for r in group if r["status"] == "ok"}
        seeds = sorted({r["seed"] for r in group})

        def cell(seed: int, fol: bool, by=by) -> str:
            r = by.get((seed, fol))
            return "-" if r is None else f"{r['soc']:.0f}" + ("" if r["success"] else " (failed)")

        both = [
            by[(s, False)]["soc"] / by[(s, True)]["soc"]
            for s in seeds
            if (s, False) in by
            and (s, True) in by
            and by[(s, False)]["success"]
            and by[(s, True)]["success"]
        ]
        anchor = ANCHOR.get(n, (None, None, None))[1] if map_name.startswith("random") else None
        cost = f"{sum(both) / len(both):.3f} x over {len(both)}" if both else "-"
        out.append(
            f"| {map_name.removesuffix('.map')} | {n} | {anchor or '-'} "
            f"| {', '.join(cell(s, True) for s in seeds)} "
            f"| {', '.join(cell(s, False) for s in seeds)} | {cost} |"
        )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cap", type=float, default=300.0, help="wall seconds per run")
    ap.add_argument("--until", type=float, default=1000.0, help="simulated-time cap (T)")
    ap.add_argument("--quick", action="store_true", help="N <= 100, pibt and the baseline only")
    ap.add_argument("--json", type=Path, default=None, help="also write the raw rows here")
    ap.add_argument(
        "--policies", nargs="+", default=None, help="only these policies (pibt: both rules)"
    )
    ap.add_argument("--maps", nargs="+", choices=("random", "warehouse"), default=None)
    args = ap.parse_args(argv)
    stepped, workshop = mapf_entries()
    chosen = set(args.policies or [*stepped, *workshop])
    stepped = [p for p in stepped if p in chosen]
    workshop = workshop[:1] if args.quick else [p for p in workshop if p in chosen]
    maps = [
        m
        for m, key in ((RANDOM, "random"), (WAREHOUSE, "warehouse"))
        if args.maps is None or key in args.maps
    ]
    rows, following = [], []
    for map_name, scen, sizes in maps:
        for n in sizes:
            if args.quick and n > 100:
                continue
            for policy in stepped:
                for seed in (0, 1, 2):
                    for fol in (False, True):
                        r = run(map_name, scen, n, policy, 4, args.cap, args.until, seed, fol)
                        following.append(r)
                        if seed == 0:
                            rows.append(r)
            for policy in workshop:
                rows.append(run(map_name, scen, n, policy, 4, args.cap, args.until))
                if map_name == RANDOM[0] and n == 100 and 8 in connectivities(policy):
                    rows.append(run(map_name, scen, n, policy, 8, args.cap, args.until))
            print(f"done {map_name} N={n}", file=sys.stderr, flush=True)
    print("## Every policy\n")
    print(table(rows))
    if following:
        print("\n## The following rule: PIBT with and without it\n")
        print(following_table(following))
    if args.json is not None:
        args.json.write_text(json.dumps({"rows": rows, "following": following}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
