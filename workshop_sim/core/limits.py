"""The documented limits on inputs, and the pattern of names and ids: one home for each.

Every limit bounds a resource (memory, time) that a hostile or mistyped input
could otherwise exhaust.  Each is well above what the shipped scenarios and
benchmarks need (the largest: 1,000 agents, 200 AGVs x 10 jobs on the
161x63 warehouse map, 64x64 random maps, generated jobs); ``docs/scenarios.md``
lists them with the reasons.  Exceeding one is an input error at its line.

Examples
--------
>>> is_identifier("AGV-1.left"), is_identifier(".."), is_identifier("a b")
(True, False, False)
>>> aco_work_problem(50, 140, 20 * 20) is None
True
>>> aco_work_problem(10_000, 100_000, 4096)  # doctest: +ELLIPSIS
'ants x iterations x cells is 4096000000000; at most 10000000000 ...'
"""

from __future__ import annotations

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

#: Cells of a map (rows x cols): 1024 x 1024, the largest MovingAI maps.
MAX_CELLS = 1024 * 1024

#: Largest ``.map`` file read (bytes): every cell plus a line end per row, and a header.
MAX_MAP_FILE_BYTES = 2 * MAX_CELLS + 65_536

#: AGVs in one scenario.
MAX_AGVS = 10_000

#: Tasks in one scenario, listed and generated together.
MAX_TASKS = 100_000

#: ACO parameters, each and their product with the map's cells.
MAX_ANTS = 10_000
MAX_ITERATIONS = 100_000
MAX_ACO_WORK = 10**10

#: ACO exponents alpha and beta: larger ones overflow the colony's float weights.
MAX_EXPONENT = 100

#: Refinement rounds of one batch of the ``reservation`` policy (``coordination.refine``).
MAX_REFINE = 100_000

#: Longest simulated time (T); ``simulation.until`` may not exceed it.
MAX_UNTIL = 10**7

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


def aco_work_problem(ants: int, iterations: int, cells: int) -> str | None:
    """Why ``ants x iterations x cells`` is too much ACO work, or ``None`` if it is not."""
    work = int(ants) * int(iterations) * int(cells)
    if work <= MAX_ACO_WORK:
        return None
    return (
        f"ants x iterations x cells is {work}; at most {MAX_ACO_WORK} "
        f"(a documented limit, see docs/scenarios.md)"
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
    info = os.stat(path)
    if stat.S_ISDIR(info.st_mode):
        raise ValueError(f"is a folder; give a {what}")
    if not stat.S_ISREG(info.st_mode):
        raise ValueError(f"not a regular file (a device, FIFO or socket); give a {what}")
    too_big = f"the {what} has more than {limit} bytes (a documented limit, see docs/scenarios.md)"
    if info.st_size > limit:
        raise ValueError(too_big)
    with open(path, "rb") as fh:
        data = fh.read(limit + 1)  # a file growing meanwhile still stops at the limit
    if len(data) > limit:
        raise ValueError(too_big)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"not UTF-8 text (byte {exc.start + 1})") from None
