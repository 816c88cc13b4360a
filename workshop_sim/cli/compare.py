"""``workshop-sim compare``: coordination policies side by side on one scenario."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from workshop_sim.cli.common import add_command, add_set_option, int_arg, out_arg


def policies_arg(text: str) -> list[str]:
    """Parse ``a,b,c`` into policy names, in order; an empty or repeated name is refused.

    Examples
    --------
    >>> policies_arg("none, load-balancing")
    ['none', 'load-balancing']
    >>> policies_arg("none,,none")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: expected distinct policy names ...; name 2 is empty, ...
    """
    from workshop_sim.experiments.compare import policy_list_problem

    names = [p.strip() for p in text.split(",")]
    problem = policy_list_problem(names)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return names


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "compare",
        run,
        "run a scenario under several coordination policies and seeds",
        "Run SCENARIO under each policy with the same seeds. Prints the means over "
        "seeds; with --out writes compare.csv, runs.csv, compare.json and compare.png.",
    )
    p.add_argument("scenario", type=Path, help="scenario YAML file")
    p.add_argument(
        "--policies",
        type=policies_arg,
        default=None,
        help="comma-separated policies, the first is the baseline (default none,load-balancing)",
    )
    p.add_argument(
        "--seeds",
        type=int_arg(1, 10_000),
        default=10,
        help="number of seeds from the scenario's (default 10)",
    )
    p.add_argument(
        "--out",
        type=out_arg,
        default=None,
        help="results folder; replaces only an earlier results folder",
    )
    add_set_option(p)


def run(args: argparse.Namespace) -> int:
    from contextlib import nullcontext

    from workshop_sim.experiments.compare import compare_policies, format_table, relative_change
    from workshop_sim.io.results import reserve_output

    reserved = (
        nullcontext() if args.out is None else reserve_output(args.out, [args.scenario], "compare")
    )
    with reserved:
        rows = compare_policies(
            args.scenario,
            args.policies,
            seeds=args.seeds,
            out_dir=args.out,
            overrides=args.overrides,
        )
    if rows and rows[0]["note"]:
        print(f"note: {rows[0]['note']}")
    print(format_table(rows))
    baseline = rows[0]["policy"]
    for policy, change in relative_change(rows, baseline).items():
        parts = [
            f"{k} {round(v, 1) + 0.0:+.1f}%"
            for k, v in change.items()
            if k in ("makespan", "total_wait_time", "conflicts", "total_distance")
            and not math.isnan(v)
        ]
        print(f"{policy} vs {baseline}: " + ", ".join(parts))
    for row in rows:
        for r in row["runs_detail"]:
            if r["error"]:
                print(f"{r['policy']} seed {r['seed']}: {r['error']}")
    if args.out is not None:
        print(f"written to {args.out}")
    return 1 if any(row["errors"] for row in rows) else 0
