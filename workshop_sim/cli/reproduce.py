"""``workshop-sim reproduce``: the paper's Tables 1 and 2 (and the worked example) from scratch."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from workshop_sim.cli.common import add_command, int_arg, out_arg, seed_arg
from workshop_sim.core.limits import MAX_ITERATIONS

TARGETS = ("table1", "table2", "example")


def _positive(high: int):
    return int_arg(1, high, "a positive integer")


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "reproduce",
        run,
        "reproduce the paper's Tables 1 and 2 or its worked example",
        (
            "Reproduce the paper's Table 1 (CACO, CACOS, CACOIS) or Table 2 (MNCTACO, "
            "MNCTACOIPVC) on random 20x20 maps with 30% obstacles, with several seeds per map "
            "and paired statistics; or the worked multi-AGV example (target 'example')."
        ),
    )
    p.add_argument("target", choices=TARGETS, help="what to reproduce")
    p.add_argument(
        "--maps", type=_positive(1000), default=15, metavar="N", help="random maps (paper: 15)"
    )
    p.add_argument(
        "--seeds", type=_positive(1000), default=10, metavar="N", help="seeds per map and variant"
    )
    p.add_argument(
        "--seed",
        type=seed_arg,
        default=0,
        metavar="ROOT",
        help="root seed of maps and ants (default 0)",
    )
    p.add_argument(
        "--out",
        type=out_arg,
        default=None,
        metavar="DIR",
        help="output folder (default results/TARGET)",
    )
    p.add_argument(
        "--corner-cutting", action="store_true", help="allow diagonal moves past blocked corners"
    )
    p.add_argument(
        "--jobs",
        type=_positive(256),
        default=1,
        metavar="N",
        help="worker processes (same results)",
    )
    p.add_argument(
        "--iterations",
        type=_positive(MAX_ITERATIONS),
        default=140,
        metavar="K",
        help="ACO iterations (paper: 140)",
    )
    p.add_argument(
        "--ablation",
        action="store_true",
        help="also compare the double-step guards (table1) or the four rho schedules (table2)",
    )


def run(args: argparse.Namespace) -> int:
    from workshop_sim.io.results import default_output, reserve_output

    out = args.out if args.out is not None else default_output(args.target)
    with reserve_output(out, kind="reproduce"):
        return _reproduce(args, out)


def _reproduce(args: argparse.Namespace, out: Path) -> int:
    if args.target == "example":
        from workshop_sim.experiments.example import reproduce_example

        reproduce_example(out)
        print(f"wrote {out}")
        return 0

    from workshop_sim.experiments.reproduce import reproduce_table, verdict

    res = reproduce_table(
        args.target,
        maps=args.maps,
        seeds=args.seeds,
        root_seed=args.seed,
        out_dir=out,
        corner_cutting=args.corner_cutting,
        jobs=args.jobs,
        iterations=args.iterations,
        ablation=args.ablation,
    )
    avg = res.rows[-1]
    n_var = len(res.spec.variants)
    ours = ", ".join(f"{v.column} {avg[v.column]:.2f}" for v in res.spec.variants)
    paper = ", ".join(
        f"{v.column} {x:g}" for v, x in zip(res.spec.variants, res.spec.paper_average, strict=False)
    )
    print(
        f"{res.spec.name}: {len(res.maps)} maps x {res.config['seeds']} seeds, "
        f"{res.total_redraws} maps redrawn, {res.elapsed_s:.1f} s"
    )
    print(f"first-best convergence, ours:  {ours}")
    print(f"first-best convergence, paper: {paper}")
    for c, paper_value in zip(res.spec.comparisons, res.spec.paper_average[n_var:], strict=True):
        red = avg[c.column]
        red_text = f"{red:.2f}%" if math.isfinite(red) else "n/a"
        print(f"{c.column}: {red_text} (paper {paper_value:g}%)")
    for c in res.spec.all_comparisons:
        print(f"  {verdict(res.statistics[c.column])}")
    print(f"wrote {out}")
    if res.errors:
        print(f"warning: {len(res.errors)} runs raised; see {out / (res.spec.name + '.md')}")
        return 1
    return 0
