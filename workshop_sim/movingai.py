"""Reading and writing the MovingAI benchmark formats (``.map`` and ``.scen``).

MovingAI gives ``x`` = column and ``y`` = row; this module converts to ``(row, col)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workshop_sim.grid import Cell, GridMap

FREE_CHARS = frozenset(".G")
BLOCKED_CHARS = frozenset("@OTSW")


class MapFormatError(ValueError):
    """A ``.map`` or ``.scen`` file that cannot be read; the message names the file and line."""


def read_map(path: str | Path, **kwargs: object) -> GridMap:
    """Read a MovingAI ``.map`` file into a :class:`GridMap`.

    ``.`` and ``G`` are free; ``@ O T S W`` are blocked.  Extra keyword
    arguments go to :class:`GridMap`.

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "t.map")
    >>> _ = open(p, "w").write("type octile\\nheight 2\\nwidth 3\\nmap\\n..@\\nT..\\n")
    >>> read_map(p).blocked.astype(int).tolist()
    [[0, 0, 1], [1, 0, 0]]
    """
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise MapFormatError(f"{path}: cannot read map: {exc}") from None
    header: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].strip().lower() != "map":
        parts = lines[i].split()
        if len(parts) == 2:
            header[parts[0].lower()] = parts[1]
        elif lines[i].strip():
            raise MapFormatError(f"{path}:{i + 1}: bad header line {lines[i]!r}")
        i += 1
    if i == len(lines):
        raise MapFormatError(f"{path}: no 'map' line")
    try:
        height, width = int(header["height"]), int(header["width"])
    except (KeyError, ValueError):
        raise MapFormatError(f"{path}: header needs integer 'height' and 'width'") from None
    rows = lines[i + 1 : i + 1 + height]
    if len(rows) != height:
        raise MapFormatError(f"{path}: expected {height} rows, found {len(rows)}")
    arr = np.zeros((height, width), dtype=bool)
    for r, row in enumerate(rows):
        row = row.rstrip("\r\n")
        if len(row) != width:
            raise MapFormatError(f"{path}:{i + 2 + r}: row has {len(row)} cells, expected {width}")
        for c, ch in enumerate(row):
            if ch in BLOCKED_CHARS:
                arr[r, c] = True
            elif ch not in FREE_CHARS:
                raise MapFormatError(f"{path}:{i + 2 + r}:{c + 1}: unknown terrain {ch!r}")
    return GridMap(arr, **kwargs)  # type: ignore[arg-type]


def write_map(grid: GridMap, path: str | Path) -> None:
    """Write ``grid`` as a MovingAI ``.map`` file (``.`` free, ``@`` blocked)."""
    Path(path).write_text(
        f"type octile\nheight {grid.rows}\nwidth {grid.cols}\nmap\n{grid.to_text()}\n"
    )


@dataclass(frozen=True)
class ScenarioRow:
    """One ``.scen`` instance, with cells already converted to ``(row, col)``."""

    bucket: int
    map: str
    width: int
    height: int
    start: Cell
    goal: Cell
    optimal_length: float
    #: Line number in the ``.scen`` file (1-based), for messages.
    line: int = 0


def read_scen(path: str | Path) -> list[ScenarioRow]:
    """Read a MovingAI ``.scen`` file (``version 1``, tab-separated).

    Columns are bucket, map, width, height, start x, start y, goal x, goal y,
    optimal length, with x = col and y = row.
    """
    path = Path(path)
    out = []
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip() or line.lower().startswith("version"):
            continue
        parts = line.split("\t")
        if len(parts) != 9:
            raise MapFormatError(f"{path}:{n}: expected 9 tab-separated columns, got {len(parts)}")
        b, m, w, h, sx, sy, gx, gy, opt = parts
        out.append(
            ScenarioRow(
                int(b), m, int(w), int(h), (int(sy), int(sx)), (int(gy), int(gx)), float(opt), n
            )
        )
    return out


def write_scen(path: str | Path, rows: list[ScenarioRow]) -> None:
    """Write ``rows`` as a MovingAI ``.scen`` file (``version 1``; x = col, y = row).

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "t.scen")
    >>> write_scen(p, [ScenarioRow(0, "t.map", 3, 2, (0, 1), (1, 2), 1.41421356)])
    >>> [(r.start, r.goal, r.line) for r in read_scen(p)]
    [((0, 1), (1, 2), 2)]
    """
    lines = ["version 1"]
    for r in rows:
        fields = (r.bucket, r.map, r.width, r.height, r.start[1], r.start[0], r.goal[1], r.goal[0])
        lines.append("\t".join(map(str, fields)) + f"\t{r.optimal_length:.8f}")
    Path(path).write_text("\n".join(lines) + "\n")
