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
