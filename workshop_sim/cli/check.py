"""``workshop-sim check``: the collision check of a results folder's moves.csv."""

from __future__ import annotations

import argparse
from pathlib import Path

from workshop_sim.cli.common import add_command


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "check",
        run,
        "check a results folder's trace for collisions and illegal moves",
        "Check moves.csv of a results folder (map, starts and speeds from its "
        "metrics.json): cell overlaps between AGVs, diagonal crossings, contiguity, obstacles, "
        "the corner rule, finite times and no move faster than length / speed; and cross-check "
        "it against metrics.json (each AGV's moves, distance, completed tasks and final cell), "
        "so a truncated or edited trace is caught. Exit 0 when clean, 1 listing the "
        "violations, 2 when a file is missing or malformed.",
    )
    p.add_argument("results", type=Path, help="results folder written by workshop-sim run")


def run(args: argparse.Namespace) -> int:
    from workshop_sim.analysis.check import check_results_dir

    problems = check_results_dir(args.results)
    for problem in problems:
        print(problem)
    if problems:
        print(f"{len(problems)} violation(s) in {args.results / 'moves.csv'}")
        return 1
    print(f"OK {args.results / 'moves.csv'}: no violations")
    return 0
