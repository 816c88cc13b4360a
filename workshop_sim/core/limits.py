"""The documented limits on inputs, and the pattern of names and ids: one home for each.

Every limit bounds a resource (memory, time) that a hostile or mistyped input
could otherwise exhaust.  Each is well above what the shipped scenarios and
benchmarks need (the largest: 1,000 agents, 200 AGVs x 10 jobs on the
161x63 warehouse map, 64x64 random maps, generated jobs, an open 1000x1000
map); ``docs/scenarios.md`` lists them with the reasons.  Exceeding one is an
input error at its line.

Examples
--------
>>> is_identifier("AGV-1.left"), is_identifier(".."), is_identifier("a b")
(True, False, False)
>>> aco_work_problem(50, 140, 20 * 20) is None
True
>>> aco_work_problem(10_000, 100_000, 4096)  # doctest: +ELLIPSIS
'ants x iterations x cells is 4096000000000; at most 300000000 ...'
"""

from __future__ import annotations

import math
import os
import re
import stat
from pathlib import Path

#: Largest scenario file read (bytes).  Larger ones are refused before parsing.
MAX_FILE_BYTES = 4 * 2**20

#: Values in a scenario after YAML aliases are expanded (mapping keys count too).
MAX_NODES = 250_000

#: Nesting of lists and mappings, after aliases are expanded.
MAX_DEPTH = 32

#: Characters of one ``--set KEY=VALUE`` option.
MAX_SET_CHARS = 65_536

#: Largest ``moves.csv`` or ``events.csv`` read (bytes).
MAX_TRACE_BYTES = 64 * MAX_FILE_BYTES

#: Largest ``metrics.json`` read (bytes): it holds the resolved scenario, map included.
MAX_METRICS_BYTES = 16 * MAX_FILE_BYTES

#: Cells of a map (rows x cols): 1000 x 1000.  A run builds the graph as its AGVs read it
#: and numbers the whole map in arrays, and each distance table covers the map: time and
#: memory grow with the cells; ``docs/scenarios.md`` says what a run at this limit costs.
MAX_CELLS = 1000 * 1000

#: Cells of a map whose whole road network a run reads: under a policy other than ``none``
#: (the balancer's weights, reservations and PIBT read every edge), a planner other than
#: ``astar`` (the colony and networkx search the graph) or speed zones (their limits are put
#: on the edges).  The graph costs about 6 GB at 1000 x 1000 (``docs/performance.md``), so
#: these keep the 256 x 256 bound, at which a run answers within a minute and 1 GB.
MAX_GRAPH_CELLS = 256 * 256

#: Largest ``.map`` file read (bytes): every cell plus a line end per row, and a header.
MAX_MAP_FILE_BYTES = 2 * MAX_CELLS + 65_536

#: AGVs in one scenario.
MAX_AGVS = 10_000

#: Tasks in one scenario, listed and generated together: the run's time grows in proportion.
MAX_TASKS = 20_000

#: Stops of one task between its pickup and its dropoff.
MAX_STOPS = 64

#: Cells the ``lanes`` and ``zones`` sections name, counted as often as they are named (a
#: lane run and a zone rectangle count every cell in them): four 256 x 256 maps.  A few
#: lines of YAML can name a whole map, so without it a short file could take hours to
#: check; the rules are checked cell by cell (a million lane cells take about 25 s and
#: 0.9 GB), so this limit stays below the map's.
MAX_RULE_CELLS = 4 * 256 * 256

#: ACO parameters, each and their product with the map's cells (a bound on the steps the
#: ants walk); at this product a plan answers within about a minute, see ``docs/scenarios.md``.
MAX_ANTS = 10_000
MAX_ITERATIONS = 100_000
MAX_ACO_WORK = 3 * 10**8

#: ACO exponents alpha and beta: larger ones overflow the colony's float weights.
MAX_EXPONENT = 100

#: Refinement rounds of one ``reservation`` batch (``coordination.reservation.refine``).
MAX_REFINE = 100_000

#: Longest simulated time (T); ``simulation.until`` may not exceed it.
MAX_UNTIL = 10**7

#: Worker processes of one sweep or reproduction (``--jobs``).
MAX_JOBS = 256

#: Side of a cell in metres, least and most: from a 1 cm grid to a 100 m one.  Outside it,
#: lengths and times lose the precision the trace is written with (6 decimals) or overflow.
CELL_SIZE_RANGE = (0.01, 100.0)

#: AGV speed in m/T, least and most.  Real AGVs drive about 0.3-3 m/s: 0.3-3 m/T with
#: T = 1 s, 18-180 with T = 1 min.  With the cell sizes above a step takes 1e-5 to 1e5 T,
#: which the trace's 6-decimal times and :data:`MAX_UNTIL` can hold.
SPEED_RANGE = (1e-3, 1e3)

#: Latest time in a trace that a run can write (T): a move that starts by
#: :data:`MAX_UNTIL` ends within the slowest diagonal step.  Pictures refuse later times.
MAX_TRACE_TIME = MAX_UNTIL + 2 * CELL_SIZE_RANGE[1] / SPEED_RANGE[0]

#: Longest name or id.
MAX_ID_CHARS = 64

#: Names and ids: a letter or digit, then letters, digits, ``_``, ``.`` or ``-``.
ID_PATTERN = r"[A-Za-z0-9][A-Za-z0-9_.-]*"

_ID = re.compile(ID_PATTERN)

#: ACO double-step guards: ``paper``, or guards joined by ``+``.
STEP_GUARD_PATTERN = r"paper|(reinforced|lookahead|closer)(\+(reinforced|lookahead|closer))*"

#: How :data:`ID_PATTERN` is explained in messages.
ID_RULE = (
    f"must be an identifier: a letter or digit, then letters, digits, '_', '.' or '-', "
    f"at most {MAX_ID_CHARS} characters"
)


def is_identifier(text: str) -> bool:
    """Whether ``text`` may be a scenario name, an AGV, task or station id."""
    return len(text) <= MAX_ID_CHARS and _ID.fullmatch(text) is not None


def window_problem(t0: float, t1: float) -> str | None:
    """Why ``(t0, t1)`` is not a time window a chart can zoom on, or ``None`` if it is.

    A window is finite, ``0 <= t0 < t1``, and ends by :data:`MAX_UNTIL`, the
    longest a run may last: a window beyond it can hold no data, and chart
    ticks over a span near the float range overflow.

    Examples
    --------
    >>> window_problem(0.0, 10.0) is None
    True
    >>> window_problem(1e308, 1.7e308)
    'expected finite times 0 <= T0 < T1 <= 10000000 (the longest run), got 1e+308,1.7e+308'
    """
    if math.isfinite(t0) and math.isfinite(t1) and 0 <= t0 < t1 <= MAX_UNTIL:
        return None
    return f"expected finite times 0 <= T0 < T1 <= {MAX_UNTIL} (the longest run), got {t0:g},{t1:g}"


def aco_work_problem(ants: int, iterations: int, cells: int) -> str | None:
    """Why ``ants x iterations x cells`` is too much ACO work, or ``None`` if it is not."""
    work = int(ants) * int(iterations) * int(cells)
    if work <= MAX_ACO_WORK:
        return None
    return (
        f"ants x iterations x cells is {work}; at most {MAX_ACO_WORK} "
        f"(a documented limit, see docs/scenarios.md)"
    )


def regular_file_problem(path: str | Path, limit: int, what: str = "file") -> str | None:
    """Why ``path`` may not be read as a ``what`` of at most ``limit`` bytes, or ``None``.

    Only the file's status is looked at (it is not opened), so a FIFO or a
    device such as ``/dev/zero`` is refused without blocking or reading forever.

    Raises
    ------
    OSError
        The status cannot be read (no such file, no permission).

    Examples
    --------
    >>> regular_file_problem("/dev/zero", 100)
    'not a regular file (a device, FIFO or socket); give a file'
    >>> regular_file_problem("/", 100)
    'is a folder; give a file'
    """
    info = os.stat(path)
    if stat.S_ISDIR(info.st_mode):
        return f"is a folder; give a {what}"
    if not stat.S_ISREG(info.st_mode):
        return f"not a regular file (a device, FIFO or socket); give a {what}"
    if info.st_size > limit:
        return _too_big(what, limit)
    return None


def _too_big(what: str, limit: int) -> str:
    return f"the {what} has more than {limit} bytes (a documented limit, see docs/scenarios.md)"


def range_problem(value: float, low: float, high: float, unit: str) -> str | None:
    """Why ``value`` is outside the documented range ``[low, high]``, or ``None``.

    Examples
    --------
    >>> range_problem(1e-7, *CELL_SIZE_RANGE, "m") is None
    False
    >>> range_problem(0.5, *CELL_SIZE_RANGE, "m") is None
    True
    >>> range_problem(1e300, *SPEED_RANGE, "m/T")
    '1e+300 m/T is outside 0.001 to 1000 m/T (a documented limit, see docs/scenarios.md)'
    >>> range_problem(1e-320, *CELL_SIZE_RANGE, "m")  # doctest: +ELLIPSIS
    '1e-320 m is outside 0.01 to 100 m ...'
    """
    if low <= value <= high:
        return None
    return (
        f"{value!r} {unit} is outside {low:g} to {high:g} {unit} "
        "(a documented limit, see docs/scenarios.md)"
    )


def read_bounded(path: str | Path, limit: int, what: str = "file") -> str:
    """The UTF-8 text of the regular file ``path``, refusing anything over ``limit`` bytes.

    Folders, FIFOs, devices (``/dev/zero``) and sockets are refused without
    being opened, so nothing blocks or reads forever.

    Raises
    ------
    OSError
        A file that cannot be read, with its reason as ``strerror``.
    ValueError
        A file that is not regular, too large or not UTF-8 (the message says which).

    Examples
    --------
    >>> read_bounded("/dev/zero", 100)
    Traceback (most recent call last):
    ...
    ValueError: not a regular file (a device, FIFO or socket); give a file
    """
    problem = regular_file_problem(path, limit, what)
    if problem:
        raise ValueError(problem)
    with open(path, "rb") as fh:
        data = fh.read(limit + 1)  # a file growing meanwhile still stops at the limit
    if len(data) > limit:
        raise ValueError(_too_big(what, limit))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"not UTF-8 text (byte {exc.start + 1})") from None
