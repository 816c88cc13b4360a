"""``workshop-sim sweep``: one scenario over factor levels and replications, locally or on Dask."""

from __future__ import annotations

import argparse
from pathlib import Path

from workshop_sim.cli.common import add_command, int_arg
from workshop_sim.core.limits import MAX_JOBS


def scheduler_arg(text: str) -> str:
    """Check that a scheduler address looks like ``tcp://HOST:PORT``."""
    scheme, sep, rest = text.partition("://")
    host, colon, port = rest.rpartition(":")
    if not sep or not scheme or not host or not colon or not port.isdigit():
        raise argparse.ArgumentTypeError(f"expected tcp://HOST:PORT, got {text!r}")
    return text


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "sweep",
        run,
        "run a scenario over factor levels and replications (processes or Dask)",
        "Run the sweep file SWEEP: every combination of its factors, replicated, "
        "each run with its replication's seed. Writes results.csv (appended as runs finish), "
        "summary.csv (means and 95%% CIs), sweep.png and run.json into --out.",
    )
    p.add_argument("sweep", type=Path, help="sweep YAML file")
    p.add_argument("--out", type=Path, default=None, help="results folder (default sweeps/NAME)")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--dask", action="store_true", help="run on a Dask LocalCluster on this machine (loopback)"
    )
    where.add_argument(
        "--scheduler",
        type=scheduler_arg,
        default=None,
        metavar="tcp://HOST:PORT",
        help="run on the existing Dask cluster at this scheduler",
    )
    p.add_argument(
        "--jobs",
        type=int_arg(1, MAX_JOBS, "a number of workers"),
        default=None,
        metavar="N",
        help="worker processes, or LocalCluster workers with --dask (default: the cores)",
    )
    p.add_argument(
        "--resume", action="store_true", help="continue the sweep in --out, running only the rest"
    )
    p.add_argument(
        "--plot",
        default="throughput",
        metavar="METRIC",
        help="metric drawn in sweep.png (default throughput)",
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: when standard error is a terminal)",
    )


def run(args: argparse.Namespace) -> int:
    import signal
    import sys

    from workshop_sim.core.errors import UserError
    from workshop_sim.sweep.design import load_sweep
    from workshop_sim.sweep.engine import run_sweep

    if args.scheduler is not None and args.jobs is not None:
        raise UserError("--jobs: the cluster at --scheduler has its own workers")
    sweep = load_sweep(args.sweep)
    out = args.out if args.out is not None else Path("sweeps") / sweep.name
    if sweep.note:
        print(f"note: {sweep.note}", file=sys.stderr)
    outcome = run_sweep(
        sweep,
        out,
        jobs=args.jobs,
        dask=args.dask,
        scheduler=args.scheduler,
        resume=args.resume,
        plot=args.plot,
        progress=args.progress,
    )
    info = outcome.info
    print(
        f"{outcome.finished} of {outcome.total} runs finished "
        f"({outcome.ran} this time, {outcome.errors} errors) on {info.get('executor')} "
        f"with {info.get('workers')} workers; results in {out}"
    )
    for label, size in outcome.knees.items():
        print(f"knee ({label}): {size} AGVs, the smallest fleet within 5% of the best throughput")
    if outcome.interrupted:
        print(
            f"interrupted ({outcome.interrupted}): rerun with --resume to finish", file=sys.stderr
        )
        return 128 + signal.Signals[outcome.interrupted]
    if not (out / "sweep.png").exists():
        print(f"no sweep.png: no run has the metric {args.plot!r}", file=sys.stderr)
    return 1 if outcome.errors else 0
