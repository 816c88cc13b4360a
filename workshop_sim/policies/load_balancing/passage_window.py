"""Compiled loops behind the balancer's counts of passages within a window (eqs. 7–8).

:func:`workshop_sim.policies.load_balancing.balancing.count_passages` is the entry point and defines
what is counted; this module only holds the loops, compiled with numba,
because counting one plan's traffic walks about 100 000 (passage, segment)
pairs of a 200-AGV fleet and interpreted or array code spends most of its
time on bookkeeping there (see ``docs/dependencies.md``).

Every loop decides ``t <= x < t + W`` on the exact floats, as
:func:`bisect.bisect_left` does, so the counts do not depend on the order of
passages with equal times.  Compiled code is cached beside the module, so a
process compiles it once per machine, not once per run.
"""

from __future__ import annotations

import numba
import numpy as np

#: Longer groups out of time order are sorted with a merge sort instead (an AGV's
#: passages, given in time order, are only checked).
_INSERTION_LIMIT = 32
#: Markers of :func:`blocked_counts`: no holder, several holders.
_NOBODY = -(2**62)
_SEVERAL = _NOBODY + 1


@numba.njit(cache=True)
def group_by(keys: np.ndarray, size: int, time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Passage indices grouped by ``keys`` (``0 <= key < size``), each group in time order.

    Group ``k`` is ``order[start[k]:start[k + 1]]``.

    Examples
    --------
    >>> import numpy as np
    >>> order, start = group_by(np.array([1, 0, 1]), 2, np.array([5.0, 1.0, 2.0]))
    >>> order.tolist(), start.tolist()
    ([1, 2, 0], [0, 1, 3])
    """
    n = len(keys)
    start = np.zeros(size + 1, np.int64)
    for i in range(n):
        start[keys[i] + 1] += 1
    for k in range(size):
        start[k + 1] += start[k]
    fill = start[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        k = keys[i]
        order[fill[k]] = i
        fill[k] += 1
    for k in range(size):
        a, b = start[k], start[k + 1]
        if b - a > _INSERTION_LIMIT:
            for j in range(a + 1, b):
                if time[order[j]] < time[order[j - 1]]:
                    sub = order[a:b].copy()
                    order[a:b] = sub[np.argsort(time[sub], kind="mergesort")]
                    break
            continue
        # Groups are short (a segment's few entries) or already in time order
        # (an AGV's passages), where an insertion sort is one pass.
        for j in range(a + 1, b):
            x = order[j]
            tx = time[x]
            i = j - 1
            while i >= a and time[order[i]] > tx:
                order[i + 1] = order[i]
                i -= 1
            order[i + 1] = x
    return order, start


@numba.njit(cache=True)
def own_counts(
    agv: np.ndarray,
    segment: np.ndarray,
    time: np.ndarray,
    window: float,
    agv_count: int,
    n_out: np.ndarray,
    big_n_out: np.ndarray,
) -> None:
    """Eq. 8's counts: the passage's own AGV's passages within ``[t, t + W)``.

    ``big_n_out[i]`` counts them all, ``n_out[i]`` those of passage ``i``'s segment.
    """
    order, start = group_by(agv, agv_count, time)
    for g in range(agv_count):
        lo = start[g]
        end = start[g + 1]
        for k in range(start[g], end):
            i = order[k]
            t = time[i]
            while time[order[lo]] < t:
                lo += 1
            top = t + window
            s = segment[i]
            total = 0
            same = 0
            j = lo
            while j < end and time[order[j]] < top:
                total += 1
                if segment[order[j]] == s:
                    same += 1
                j += 1
            big_n_out[i] = total
            n_out[i] = same


@numba.njit(cache=True)
def blocked_counts(
    agv: np.ndarray,
    segment: np.ndarray,
    time: np.ndarray,
    window: float,
    near_start: np.ndarray,
    near_count: np.ndarray,
    near: np.ndarray,
    held_segment: np.ndarray,
    held_by: np.ndarray,
    m_out: np.ndarray,
) -> None:
    """Eq. 7's ``m``: the segments of each passage's preset range that are impassable.

    A segment is impassable for passage ``i`` when another AGV enters it within
    ``[t, t + W)``, or it touches a cell held by someone other than passage
    ``i``'s AGV (``held_segment[k]`` is held by ``held_by[k]``; several
    holders of one segment block everybody).
    """
    size = len(near_count)
    order, start = group_by(segment, size, time)
    entry_time = time[order]
    entry_agv = agv[order]
    # Per segment: who holds a cell of it, _NOBODY, or _SEVERAL (holder codes may be
    # negative, AGV codes are not).
    holder = np.full(size, _NOBODY, np.int64)
    for k in range(len(held_segment)):
        s = held_segment[k]
        h = held_by[k]
        if holder[s] == _NOBODY:
            holder[s] = h
        elif holder[s] != h:
            holder[s] = _SEVERAL
    for i in range(len(agv)):
        a = agv[i]
        t = time[i]
        top = t + window
        s0 = segment[i]
        m = 0
        for k in range(near_start[s0], near_start[s0] + near_count[s0]):
            s = near[k]
            h = holder[s]
            if h != _NOBODY and h != a:
                m += 1
                continue
            lo = start[s]
            end = start[s + 1]
            hi = end
            while lo < hi:  # the first entry at or after t
                mid = (lo + hi) >> 1
                if entry_time[mid] < t:
                    lo = mid + 1
                else:
                    hi = mid
            while lo < end and entry_time[lo] < top:
                if entry_agv[lo] != a:
                    m += 1
                    break
                lo += 1
        m_out[i] = m
