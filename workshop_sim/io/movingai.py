"""Reading and writing the MovingAI benchmark formats (``.map`` and ``.scen``).

MovingAI gives ``x`` = column and ``y`` = row; this module converts to ``(row, col)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workshop_sim.core.grid import Cell, GridMap

FREE_CHARS = frozenset(".G")
BLOCKED_CHARS = frozenset("@OTSW")


class MapFormatError(ValueError):
    """A ``.map`` or ``.scen`` file that cannot be read; the message names the file and line."""


#: Header keys of a ``.map`` file, all required, each once.
HEADER_KEYS = ("type", "height", "width")


def _header(path: Path, lines: list[str]) -> tuple[dict[str, tuple[str, int]], int]:
    """The header values with their 1-based line numbers, and the index of the ``map`` line."""
    header: dict[str, tuple[str, int]] = {}
    for i, line in enumerate(lines):
        if line.strip().lower() == "map":
            return header, i
        parts = line.split()
        if not parts:
            continue
        key = parts[0].lower()
        if len(parts) != 2 or key not in HEADER_KEYS:
            raise MapFormatError(
                f"{path}:{i + 1}: bad header line {line!r}; expected 'type octile', "
                "'height N', 'width N', then 'map'"
            )
        if key in header:
            first = header[key][1]
            raise MapFormatError(f"{path}:{i + 1}: {key} given twice (first on line {first})")
        header[key] = (parts[1], i + 1)
    raise MapFormatError(f"{path}:{len(lines) + 1}: no 'map' line after the header")


def _size(path: Path, header: dict[str, tuple[str, int]], key: str, map_line: int) -> int:
    if key not in header:
        raise MapFormatError(f"{path}:{map_line}: the header has no '{key}' line")
    text, line = header[key]
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise MapFormatError(f"{path}:{line}: {key} must be a positive integer, got {text!r}")
    return value


def read_map(
    path: str | Path,
    *,
    free: frozenset[str] = FREE_CHARS,
    blocked: frozenset[str] = BLOCKED_CHARS,
    **kwargs: object,
) -> GridMap:
    """Read a MovingAI ``.map`` file into a :class:`GridMap`, strictly.

    ``.`` and ``G`` are free; ``@ O T S W`` are blocked (other benchmarks
    give their own ``free`` and ``blocked`` characters).  The header must give
    ``type octile``, a positive ``height`` and ``width`` (at most
    :data:`~workshop_sim.core.limits.MAX_CELLS` cells) and exactly that many rows
    must follow ``map``; anything else is a :class:`MapFormatError` naming the
    line.  Extra keyword arguments go to :class:`GridMap`.

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "t.map")
    >>> _ = open(p, "w").write("type octile\\nheight 2\\nwidth 3\\nmap\\n..@\\nT..\\n")
    >>> read_map(p).blocked.astype(int).tolist()
    [[0, 0, 1], [1, 0, 0]]
    >>> _ = open(p, "w").write("type octile\\nheight 1\\nwidth 3\\nmap\\n..@\\nT..\\n")
    >>> read_map(p)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    workshop_sim.io.movingai.MapFormatError: ...t.map:6: the header says height 1, but more rows ...
    """
    from workshop_sim.core.limits import MAX_CELLS, MAX_MAP_FILE_BYTES, read_bounded

    path = Path(path)
    try:
        lines = read_bounded(path, MAX_MAP_FILE_BYTES, "map file").splitlines()
    except OSError as exc:
        raise MapFormatError(f"{path}: cannot read map: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise MapFormatError(f"{path}: {exc}") from None
    header, i = _header(path, lines)
    if "type" not in header:
        raise MapFormatError(f"{path}:{i + 1}: the header has no 'type octile' line")
    kind, kind_line = header["type"]
    if kind.lower() != "octile":
        raise MapFormatError(f"{path}:{kind_line}: map type {kind!r} is not supported; use octile")
    height = _size(path, header, "height", i + 1)
    width = _size(path, header, "width", i + 1)
    if height * width > MAX_CELLS:
        raise MapFormatError(
            f"{path}:{header['height'][1]}: a {height}x{width} map has {height * width} cells; "
            f"at most {MAX_CELLS} (a documented limit, see docs/scenarios.md)"
        )
    rows = lines[i + 1 : i + 1 + height]
    if len(rows) != height:
        raise MapFormatError(
            f"{path}:{len(lines) + 1}: the header says height {height}, but {len(rows)} rows follow"
        )
    extra = next((n for n, row in enumerate(lines[i + 1 + height :]) if row.strip()), None)
    if extra is not None:
        raise MapFormatError(
            f"{path}:{i + 2 + height + extra}: the header says height {height}, "
            "but more rows follow"
        )
    # Whole rows as arrays of code points, so that a million cells read in one pass.  The
    # first problem in reading order is reported: a row of the wrong width, or an unknown
    # character in a row before it.
    ragged = next((r for r, row in enumerate(rows) if len(row) != width), len(rows))
    chars = np.frombuffer("".join(rows[:ragged]).encode("utf-32-le"), dtype="<u4")
    chars = chars.reshape(ragged, width)
    arr = np.zeros((height, width), dtype=bool)
    arr[:ragged] = np.isin(chars, _code_points(blocked))
    unknown = ~(arr[:ragged] | np.isin(chars, _code_points(free)))
    if unknown.any():
        r, c = (int(k) for k in np.argwhere(unknown)[0])
        raise MapFormatError(f"{path}:{i + 2 + r}:{c + 1}: unknown terrain {rows[r][c]!r}")
    if ragged < len(rows):
        raise MapFormatError(
            f"{path}:{i + 2 + ragged}: row has {len(rows[ragged])} cells, "
            f"but the header says width {width}"
        )
    return GridMap(arr, **kwargs)  # type: ignore[arg-type]


def _code_points(chars: frozenset[str]) -> np.ndarray:
    """The code points of the one-character strings of ``chars``."""
    return np.array(sorted(ord(ch) for ch in chars if len(ch) == 1), dtype="<u4")


def map_text(grid: GridMap) -> str:
    """``grid`` as the text of a MovingAI ``.map`` file (``.`` free, ``@`` blocked).

    Examples
    --------
    >>> print(map_text(GridMap.from_text(".@")), end="")
    type octile
    height 1
    width 2
    map
    .@
    """
    return f"type octile\nheight {grid.rows}\nwidth {grid.cols}\nmap\n{grid.to_text()}\n"


def write_map(grid: GridMap, path: str | Path) -> None:
    """Write ``grid`` as a MovingAI ``.map`` file (``.`` free, ``@`` blocked)."""
    Path(path).write_text(map_text(grid))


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


#: The first line of a ``.scen`` file that is read, split into words.
SCEN_VERSIONS = (["version", "1"], ["version", "1.0"])


def read_scen(path: str | Path) -> list[ScenarioRow]:
    """Read a MovingAI ``.scen`` file (``version 1``, tab-separated), strictly.

    The first line that is not blank is ``version 1``; every other line that
    is not blank has 9 tab-separated columns: bucket, map, width, height,
    start x, start y, goal x, goal y, optimal length, with x = col and y = row.

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "t.scen")
    >>> _ = open(p, "w").write("version 99\\n0\\tt.map\\t3\\t2\\t0\\t0\\t1\\t1\\t1.4\\n")
    >>> read_scen(p)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    workshop_sim.io.movingai.MapFormatError: ...t.scen:1: expected the line 'version 1' first, ...
    """
    from workshop_sim.core.limits import MAX_MAP_FILE_BYTES, read_bounded

    path = Path(path)
    try:
        # Bounded like a map: /dev/zero or a FIFO must not be read forever.
        text = read_bounded(path, MAX_MAP_FILE_BYTES, "scen file")
    except OSError as exc:
        raise MapFormatError(f"{path}: cannot read scen: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise MapFormatError(f"{path}: {exc}") from None
    lines = text.splitlines()
    first = next((n for n, line in enumerate(lines, start=1) if line.strip()), None)
    if first is None or lines[first - 1].split() not in SCEN_VERSIONS:
        got = repr(lines[first - 1].strip()[:40]) if first else "an empty file"
        raise MapFormatError(
            f"{path}:{first or 1}: expected the line 'version 1' first, got {got}"
            " (only version 1 of the scen format is read)"
        )
    out = []
    for n, line in enumerate(lines[first:], start=first + 1):
        if not line.strip():
            continue
        parts = line.split("\t")
        if len(parts) != 9:
            raise MapFormatError(f"{path}:{n}: expected 9 tab-separated columns, got {len(parts)}")
        b, m, w, h, sx, sy, gx, gy, opt = parts
        try:
            row = ScenarioRow(
                int(b), m, int(w), int(h), (int(sy), int(sx)), (int(gy), int(gx)), float(opt), n
            )
        except ValueError as exc:
            raise MapFormatError(f"{path}:{n}: {exc}") from None
        if not (math.isfinite(row.optimal_length) and row.optimal_length >= 0):
            raise MapFormatError(f"{path}:{n}: the optimal length must be finite and >= 0")
        out.append(row)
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
