"""Road segments: the undirected link between two neighbouring cells.

The load balancer, the record points and the plots all count passages per
segment whatever the direction of travel, so a segment has one canonical key
(:func:`segment_key`, smaller cell first) and one text form
(:func:`format_segment`, ``"r,c-r,c"``).
"""

from __future__ import annotations

from collections.abc import Sequence

from workshop_sim.core.cell import Cell, format_cell

Segment = tuple[Cell, Cell]


def segment_key(a: Cell, b: Cell) -> Segment:
    """The undirected key of the segment between ``a`` and ``b``.

    Examples
    --------
    >>> segment_key((0, 1), (0, 0))
    ((0, 0), (0, 1))
    """
    return (a, b) if a <= b else (b, a)


def format_segment(a: Sequence[int], b: Sequence[int]) -> str:
    """The segment between two cells as ``"r,c-r,c"``, smaller cell first.

    Examples
    --------
    >>> format_segment((2, 3), (1, 3)) == format_segment((1, 3), (2, 3)) == "1,3-2,3"
    True
    """
    lo, hi = segment_key(tuple(a), tuple(b))  # type: ignore[arg-type]
    return f"{format_cell(lo)}-{format_cell(hi)}"
