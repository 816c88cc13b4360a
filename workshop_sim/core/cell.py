"""Cells of the workshop floor, and how they are written as text.

A cell is ``(row, col)``, 0-based, with ``(0, 0)`` in the upper-left corner
(MovingAI ``x`` is the column).  Two spellings exist, each with one function:

* the **trace form** ``"r,c"`` (:func:`format_cell`, :func:`parse_cell`), used
  in ``events.csv`` details, plot labels, the collision check's messages and
  the simulator's messages;
* the **scenario form** ``"[r, c]"`` (:func:`format_cell_yaml`), the way a cell
  is written in a scenario file, used in messages about scenario files so that
  the user can search the file for what the message quotes.

>>> format_cell((2, 5)), format_cell_yaml((2, 5))
('2,5', '[2, 5]')
"""

from __future__ import annotations

from collections.abc import Sequence

Cell = tuple[int, int]


def format_cell(cell: Sequence[int]) -> str:
    """A cell in the trace form ``"r,c"``.

    Examples
    --------
    >>> format_cell((2, 5))
    '2,5'
    """
    return f"{cell[0]},{cell[1]}"


def parse_cell(text: str) -> Cell:
    """The cell written ``"r,c"`` (spaces around the comma are allowed).

    Raises
    ------
    ValueError
        ``text`` is not two integers separated by a comma.

    Examples
    --------
    >>> parse_cell("2,5")
    (2, 5)
    >>> parse_cell(format_cell((-1, 3)))
    (-1, 3)
    >>> parse_cell("2")
    Traceback (most recent call last):
    ...
    ValueError: not a cell 'r,c': '2'
    """
    parts = text.split(",")
    if len(parts) != 2:
        raise ValueError(f"not a cell 'r,c': {text!r}")
    try:
        return (int(parts[0]), int(parts[1]))
    except ValueError:
        raise ValueError(f"not a cell 'r,c': {text!r}") from None


def format_cell_yaml(cell: Sequence[int]) -> str:
    """A cell as a scenario file writes it, ``"[r, c]"`` (for messages about scenarios)."""
    return f"[{cell[0]}, {cell[1]}]"
