"""Record points: who entered which road segment, and when.

The paper's load balancer counts, for a segment ``i`` entered at ``t_i``, the
passages made within the preset time range ``W``.  The window is half-open on
entry times, ``[t, t + W)``, so a segment entered at exactly ``t + W`` belongs
to the next window (this gives the paper's Table 4 with ``W = 2 T``).
"""

from __future__ import annotations

import bisect
from collections import defaultdict

from workshop_sim.core.grid import Cell
from workshop_sim.core.segment import Segment, segment_key


class RecordPoints:
    """A passage log per undirected segment.

    Parameters
    ----------
    window : float, optional
        Default window ``W`` in T (``coordination.window``, 2 T in the paper).

    Examples
    --------
    >>> rp = RecordPoints(window=2.0)
    >>> rp.record((0, 0), (0, 1), "AGV1", 0.0)
    >>> rp.record((0, 1), (0, 0), "AGV2", 2.0)
    >>> rp.passages((0, 0), (0, 1), 0.0)
    [('AGV1', 0.0)]
    >>> rp.count((0, 0), (0, 1), 0.0, window=2.5)
    2
    """

    def __init__(self, window: float = 2.0) -> None:
        self.window = float(window)
        # Entries stay sorted by time because the simulation clock never goes back.
        self._times: dict[Segment, list[float]] = defaultdict(list)
        self._agvs: dict[Segment, list[str]] = defaultdict(list)

    def record(self, a: Cell, b: Cell, agv: str, t: float) -> None:
        """Log that ``agv`` entered segment ``a``-``b`` at time ``t``."""
        key = segment_key(a, b)
        times = self._times[key]
        i = bisect.bisect_right(times, t)
        times.insert(i, t)
        self._agvs[key].insert(i, agv)

    def passages(
        self, a: Cell, b: Cell, t: float, window: float | None = None
    ) -> list[tuple[str, float]]:
        """Passages ``(agv, entry time)`` of segment ``a``-``b`` entered in ``[t, t + W)``."""
        key = segment_key(a, b)
        times = self._times.get(key, [])
        w = self.window if window is None else window
        lo = bisect.bisect_left(times, t)
        hi = bisect.bisect_left(times, t + w)
        return list(zip(self._agvs[key][lo:hi], times[lo:hi], strict=True))

    def count(self, a: Cell, b: Cell, t: float, window: float | None = None) -> int:
        """Number of passages of segment ``a``-``b`` entered in ``[t, t + W)``."""
        return len(self.passages(a, b, t, window))

    def segments(self) -> list[Segment]:
        """Every segment passed at least once, in sorted order."""
        return sorted(k for k, v in self._times.items() if v)

    def log(self, a: Cell, b: Cell) -> list[tuple[str, float]]:
        """The full passage log ``(agv, entry time)`` of segment ``a``-``b``."""
        key = segment_key(a, b)
        return list(zip(self._agvs.get(key, []), self._times.get(key, []), strict=True))

    def latest(self, a: Cell, b: Cell, agv: str) -> float | None:
        """When ``agv`` last entered segment ``a``-``b`` (None: never), scanning from the newest.

        Examples
        --------
        >>> rp = RecordPoints()
        >>> rp.record((0, 0), (0, 1), "A", 1.0); rp.record((0, 1), (0, 0), "B", 2.0)
        >>> rp.latest((0, 0), (0, 1), "A"), rp.latest((0, 0), (0, 1), "C")
        (1.0, None)
        """
        key = segment_key(a, b)
        agvs = self._agvs.get(key, [])
        for k in range(len(agvs) - 1, -1, -1):
            if agvs[k] == agv:
                return self._times[key][k]
        return None
