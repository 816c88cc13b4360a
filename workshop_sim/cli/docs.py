"""Generate ``docs/cli.md`` from the argparse help, so the CLI reference cannot drift.

Regenerate after changing any subcommand (a test compares the file with this
output)::

    python -m workshop_sim.cli.docs docs/cli.md
"""

from __future__ import annotations

import argparse
import functools
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

#: Help is wrapped at this width whatever the terminal, so the text is reproducible.
WIDTH = 100

HEADER = """\
# Command-line reference

Generated from the argparse help by `python -m workshop_sim.cli.docs docs/cli.md`;
do not edit by hand (`tests/test_cli_docs.py` checks that it is current).
Every command is also a documented Python function. Exit codes: 0 success; 1 a negative
finding (violations found by `check`, failed runs); 2 bad input or a refused output folder,
with one line per problem and never a traceback, before any long work; 3 an internal error
(a bug: one line `internal error: TYPE: MESSAGE` and where to report it; `--debug` shows the
traceback); 130, 143 and 129 after SIGINT, SIGTERM and SIGHUP (from the first moment a
command runs), leaving nothing half-written.
"""


def _subcommands(parser: argparse.ArgumentParser) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def _walk(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    # The parser itself, then each subcommand's parser depth first, in declaration order.
    yield parser
    for _name, sub in _subcommands(parser):
        yield from _walk(sub)


def _help(parser: argparse.ArgumentParser, width: int) -> str:
    old = parser.formatter_class
    parser.formatter_class = functools.partial(argparse.HelpFormatter, width=width)
    try:
        return parser.format_help().rstrip() + "\n"
    finally:
        parser.formatter_class = old


def cli_markdown(parser: argparse.ArgumentParser | None = None, width: int = WIDTH) -> str:
    """The Markdown reference of every command: one section with its ``--help`` each.

    Examples
    --------
    >>> text = cli_markdown()
    >>> text.startswith("# Command-line reference")
    True
    >>> "## `workshop-sim plan`" in text
    True
    """
    if parser is None:
        from workshop_sim.cli import build_parser

        parser = build_parser()
    parts = [HEADER]
    for p in _walk(parser):
        parts.append(f"\n## `{p.prog}`\n\n```text\n{_help(p, width)}```\n")
    return "".join(parts)


def main(argv: Sequence[str] | None = None) -> int:
    """Write the reference to the given file, or print it; ``--check`` only compares."""
    ap = argparse.ArgumentParser(prog="python -m workshop_sim.cli.docs", description=__doc__)
    ap.add_argument("out", nargs="?", type=Path, help="file to write (default: print)")
    ap.add_argument("--check", action="store_true", help="exit 1 if OUT is not current")
    args = ap.parse_args(argv)
    text = cli_markdown()
    if args.out is None:
        sys.stdout.write(text)
        return 0
    if args.check:
        current = args.out.read_text() if args.out.is_file() else ""
        if current != text:
            print(f"{args.out} is out of date: run python -m workshop_sim.cli.docs {args.out}")
            return 1
        return 0
    args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
