"""``workshop-sim replay``: write the interactive ``replay.html`` of a results folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from workshop_sim.cli.common import add_command


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "replay",
        run,
        "write replay.html, an interactive replay of a results folder",
        "Write replay.html into a results folder (or --out): one self-contained page "
        "with the trace embedded that replays the run in any browser, offline. Open it with "
        "?t=T to start at time T.",
    )
    p.add_argument("results", type=Path, metavar="DIR", help="results folder written by run")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="FILE",
        help="page to write (default: DIR/replay.html)",
    )


def run(args: argparse.Namespace) -> int:
    from contextlib import nullcontext

    from workshop_sim.io.results import lock_folder
    from workshop_sim.replay import write_replay

    # Writing into the folder changes its marker: no writer may replace the folder meanwhile.
    page = args.out if args.out is not None else args.results / "replay.html"
    into_folder = args.results.is_dir() and page.parent.resolve() == args.results.resolve()
    with lock_folder(args.results) if into_folder else nullcontext():
        print(write_replay(args.results, args.out))
    return 0
