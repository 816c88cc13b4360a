"""The ``workshop-sim`` command line: argparse subcommands that translate arguments into calls.

Each subcommand lives in its own module ``workshop_sim.cli.<name>`` exposing
``register(subparsers)``; the handler it sets as ``func`` returns the exit code.
Command modules import heavy libraries (matplotlib, simpy, scipy) inside their
handlers, so that ``workshop-sim --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Sequence

from workshop_sim import __version__
from workshop_sim.errors import UserError

#: Subcommands in the order ``--help`` lists them.
COMMANDS = (
    "plan",
    "run",
    "check",
    "validate",
    "schema",
    "plot",
    "reproduce",
    "compare",
    "mapf",
    "sweep",
)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser, with every available subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="workshop-sim",
        description="Simulate AGVs in an assembly workshop: plan, run, check, reproduce, compare.",
    )
    parser.add_argument("--version", action="version", version=f"workshop-sim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        module_name = f"workshop_sim.cli.{name}"
        if importlib.util.find_spec(module_name) is None:
            continue
        importlib.import_module(module_name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``workshop-sim``; returns the process exit code.

    Bad input (a :class:`~workshop_sim.errors.UserError`) prints its messages
    to standard error and returns 2, with no traceback.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        for message in exc.messages:
            print(message, file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader (e.g. `head`) went away; stop quietly, as Unix tools do.
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
