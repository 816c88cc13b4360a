"""Argument helpers shared by several subcommands."""

from __future__ import annotations

import argparse

from workshop_sim.grid import Cell


def cell_arg(text: str) -> Cell:
    """Parse ``R,C`` into a cell; argparse turns a ValueError into a usage error (exit 2)."""
    try:
        r, c = (int(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ROW,COL, got {text!r}") from None
    return (r, c)


def add_set_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--set KEY=VALUE`` (repeatable) to a command that reads a scenario.

    The values land in ``args.overrides``, ready for
    ``workshop_sim.scenario.load.load_scenario(path, args.overrides)``.
    """
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario value, e.g. --set simulation.until=500 "
        "(value parsed as YAML; repeatable)",
    )


def window_arg(text: str) -> tuple[float, float]:
    """Parse ``T0,T1`` into a time window; argparse reports a ValueError as a usage error."""
    try:
        t0, t1 = (float(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T0,T1, got {text!r}") from None
    if not t1 > t0:
        raise argparse.ArgumentTypeError(f"window end must be after its start, got {text!r}")
    return (t0, t1)


def positive_arg(text: str) -> int:
    """Parse a positive integer (a count of maps, seeds, workers); argparse reports errors."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def add_command(
    sub: argparse._SubParsersAction, name: str, func: object, summary: str, description: str
) -> argparse.ArgumentParser:
    """Register subcommand ``name`` (one line of ``--help``, its description, its handler).

    Examples
    --------
    >>> sub = argparse.ArgumentParser(prog="x").add_subparsers()
    >>> add_command(sub, "hello", print, "say hello", "Say hello.").get_default("func")
    <built-in function print>
    """
    p = sub.add_parser(name, help=summary, description=description)
    p.set_defaults(func=func)
    return p
