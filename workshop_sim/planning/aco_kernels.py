"""Compiled loops behind :func:`workshop_sim.planning.aco.colony`.

:mod:`workshop_sim.planning.aco` defines the colony (its tables, its variants,
its guards) and prepares every array that does not change while it runs; this
module only holds the loops over ants, steps and iterations, compiled with
numba, because the interpreted colony spends its time stepping a few dozen
ants one cell at a time.

Every loop performs the same floating-point operations in the same order as
an array-at-a-time implementation of the colony would (``numpy.cumsum`` of a
row, ``sum(axis=0)`` of the walked lengths, ``numpy.bincount`` of the
deposits), and draws the same uniform numbers from the same generator in the
same order (ant by ant within a step, step by step within an iteration), so
the routes are bit for bit the ones the array formulation finds.

Layout: ``nbr[c, k]`` is the neighbour of cell ``c`` in direction ``k`` (or
the sentinel cell ``n``), ``eid[c, k]`` its undirected edge id (or the
sentinel edge ``E``, whose pheromone stays 0), and a move is the flat index
``c * 8 + k``; ``8 * n`` is "no move".  Compiled code is cached beside the
module, so a machine compiles it once.
"""

from __future__ import annotations

import numba
import numpy as np

#: ``case_kind`` codes (see :func:`workshop_sim.planning.simplify.case_tables`).
NO_CASE, DROP, KINK = 0, 1, 2

#: First row capacity of the moves table; it doubles when a walk needs more.
FIRST_ROWS = 64


@numba.njit(cache=True, error_model="numpy")
def powered(t: float, alpha: float) -> float:
    """``t ** alpha`` rounded as numpy rounds an array raised to the scalar ``alpha``.

    numpy computes exponents 2, 0.5 and -1 as a square, a square root and a
    reciprocal, and the colony skips the power for ``alpha = 1``.

    Examples
    --------
    >>> powered(3.0, 2.0), powered(4.0, 0.5), powered(2.0, 1.0)
    (9.0, 2.0, 2.0)
    """
    if alpha == 1.0:
        return t
    if alpha == 2.0:
        return t * t
    if alpha == 0.5:
        return np.sqrt(t)
    if alpha == -1.0:
        return 1.0 / t
    return t**alpha


@numba.njit(cache=True)
def _block_sum(values: np.ndarray, lo: int, count: int) -> float:
    """numpy's sum of at most 128 doubles: in order below 8, else in 8 interleaved partials."""
    if count < 8:
        res = 0.0
        for i in range(lo, lo + count):
            res += values[i]
        return res
    r = np.empty(8)
    for j in range(8):
        r[j] = values[lo + j]
    i = 8
    while i < count - (count % 8):
        for j in range(8):
            r[j] += values[lo + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < count:
        res += values[lo + i]
        i += 1
    return res


@numba.njit(cache=True)
def pairwise_sum(values: np.ndarray, lo: int, count: int) -> float:
    """numpy's pairwise sum of ``values[lo : lo + count]``: how ``numpy.add.reduce`` adds a
    contiguous run of doubles (blocks of at most 128, split in halves above that).

    The halves are walked with an explicit stack (numba's cache cannot reload a
    recursive function called from another cached one).

    Examples
    --------
    >>> x = np.linspace(0.1, 3.0, 1000)
    >>> pairwise_sum(x, 0, 1000) == float(np.add.reduce(x))
    True
    >>> pairwise_sum(x, 5, 3) == float(x[5] + x[6] + x[7])
    True
    """
    # Frame f covers values[los[f] : los[f] + counts[f]]; stage 0: split, 1: right half
    # pending, 2: both halves summed on the result stack.
    los = np.empty(64, dtype=np.int64)
    counts = np.empty(64, dtype=np.int64)
    stage = np.zeros(64, dtype=np.int64)
    sums = np.empty(64)
    los[0], counts[0], top, done = lo, count, 1, 0
    while top:
        f = top - 1
        if counts[f] <= 128:
            sums[done] = _block_sum(values, los[f], counts[f])
            done += 1
            top -= 1
            continue
        half = counts[f] // 2
        half -= half % 8
        if stage[f] < 2:
            first = stage[f] == 0
            stage[f] += 1
            los[top] = los[f] if first else los[f] + half
            counts[top] = half if first else counts[f] - half
            stage[top] = 0
            top += 1
        else:
            done -= 1
            sums[done - 1] = sums[done - 1] + sums[done]
            stage[f] = 0
            top -= 1
    return sums[0]


@numba.njit(cache=True)
def simplify_route(
    path: np.ndarray,
    dirs: np.ndarray,
    size: int,
    on_path: np.ndarray,
    nbr: np.ndarray,
    elen: np.ndarray,
    case_kind: np.ndarray,
    case_dir: np.ndarray,
) -> int:
    """Algorithm 2 to its fixpoint on ``path[:size]`` in place; the new size.

    ``dirs[i]`` is the direction from ``path[i]`` to ``path[i + 1]``;
    ``on_path`` is a zeroed count per cell (``n + 1`` entries), left zeroed.
    The scan, its step back after a change and the length test are those of
    :func:`workshop_sim.planning.simplify.simplify_cells`.
    """
    n = nbr.shape[0] - 1
    for i in range(size):
        on_path[path[i]] += 1
    changed = True
    while changed:
        changed = False
        i = 0
        while i + 2 < size:
            a, b = path[i], path[i + 1]
            k1, k2 = dirs[i], dirs[i + 1]
            kind, k = case_kind[k1, k2], case_dir[k1, k2]
            before = elen[a, k1] + elen[b, k2]
            if kind == DROP and nbr[a, k] != n and elen[a, k] < before:
                on_path[b] -= 1
                for j in range(i + 1, size - 1):  # drop path[i + 1]
                    path[j] = path[j + 1]
                dirs[i] = k
                for j in range(i + 1, size - 2):
                    dirs[j] = dirs[j + 1]
                size -= 1
            elif kind == KINK and on_path[nbr[a, k]] == 0 and nbr[a, k] != n:
                m = nbr[a, k]
                if nbr[m, k] == n or not elen[a, k] + elen[m, k] < before:
                    i += 1
                    continue
                on_path[b] -= 1
                on_path[m] += 1
                path[i + 1] = m
                dirs[i] = k
                dirs[i + 1] = k
            else:
                i += 1
                continue
            changed = True
            i = max(i - 1, 0)
    for i in range(size):
        on_path[path[i]] -= 1
    return size


@numba.njit(cache=True)
def _grown(moves: np.ndarray, no_move: int) -> np.ndarray:
    """``moves`` with twice the rows, the new ones holding ``no_move``."""
    out = np.full((moves.shape[0], 2 * moves.shape[1]), no_move, dtype=moves.dtype)
    for a in range(moves.shape[0]):
        for r in range(moves.shape[1]):
            out[a, r] = moves[a, r]
    return out


@numba.njit(cache=True, error_model="numpy")
def _walk(
    nbr, eid, cand_eta, tau, alpha, far_flat, far_eid, again, double_step, strict, lookahead,
    up, down, start, goal, rng, free, moves, here, active, arrived, counts,
):  # fmt: skip
    """Send every ant out once; ``(moves, rows used)``.

    ``arrived[a]`` says whether ant ``a`` reached the goal; ``counts`` adds the
    dead ants and the double steps.  The ants move in lockstep: one step of
    every walking ant (in ant order, each drawing one uniform number), then the
    next step.
    """
    n = nbr.shape[0] - 1
    ants = free.shape[0]
    cum = np.empty(8)
    walking = ants
    for a in range(ants):
        active[a] = a
        here[a] = start
        arrived[a] = False
    row = 0
    while walking:
        if row + 2 > moves.shape[1]:
            moves = _grown(moves, 8 * n)
        live = kept = 0
        for i in range(walking):
            a = active[i]
            c = here[a]
            total = 0.0
            for k in range(8):
                w = powered(tau[eid[c, k]], alpha) * cand_eta[c, k]
                total += w * (1.0 if free[a, nbr[c, k]] else 0.0)
                cum[k] = total
            if not total > 0.0:
                counts[0] += 1  # no unvisited neighbour: the ant dies
                continue
            live += 1
            u = rng.random() * total
            k = 0
            while k < 8 and not cum[k] > u:
                k += 1
            k = k % 8  # only reached without a draw below the total
            flat = c * 8 + k
            nxt = nbr[c, k]
            free[a, nxt] = False
            moves[a, row] = flat
            if double_step:
                far = far_flat[flat]
                if far != n:
                    ahead, walked = tau[far_eid[flat]], tau[eid[c, k]]
                    if not (ahead > walked * up if strict else ahead >= walked * down):
                        far = n
                ok = free[a, far]
                if ok and lookahead:
                    # The middle cell is taken already, so a free neighbour is a way on.
                    ok = far == goal
                    for j in range(8):
                        ok = ok or free[a, nbr[far, j]]
                if ok:
                    free[a, far] = False
                    moves[a, row + 1] = again[flat]
                    nxt = far
                    counts[1] += 1
            here[a] = nxt
            if nxt == goal:
                arrived[a] = True
            else:
                active[kept] = a
                kept += 1
        if not live:
            break
        row += 2 if double_step else 1
        walking = kept
    return moves, row


@numba.njit(cache=True)
def _same_walk(moves: np.ndarray, a: int, b: int, rows: int) -> bool:
    """Whether ants ``a`` and ``b`` made the same moves in the first ``rows`` rows."""
    for r in range(rows):  # noqa: SIM110 (a loop compiles; a generator does not)
        if moves[a, r] != moves[b, r]:
            return False
    return True


@numba.njit(cache=True, error_model="numpy")
def _walked_update(moves, rows, arrived, start, nbr_flat, eid_flat, move_len, q, dep, best, path):
    """Deposits of the routes as walked into ``dep``; ``(least length, best size)``.

    A walk shorter than ``best`` is written to ``path`` and its size returned
    (-1 when none is).  An ant's length is numpy's pairwise sum of its move
    lengths, padding included, as ``sum(axis=0)`` adds a table whose columns
    (one per ant) are contiguous.
    """
    ants = moves.shape[0]
    no_move = move_len.size - 8
    lengths = np.empty(ants)
    least, least_ant = np.inf, -1
    scratch = np.empty(rows)
    for a in range(ants):
        if not arrived[a]:
            continue
        for r in range(rows):
            scratch[r] = move_len[moves[a, r]]
        lengths[a] = pairwise_sum(scratch, 0, rows)
        if lengths[a] < least:
            least, least_ant = lengths[a], a
    for r in range(rows):  # row by row, as numpy.bincount reads the flattened table
        for a in range(ants):
            if arrived[a]:
                dep[eid_flat[moves[a, r]]] += q / max(lengths[a], 1e-12)
    if not least < best:
        return least, -1
    path[0] = start
    size = 1
    for r in range(rows):
        if moves[least_ant, r] != no_move:
            path[size] = nbr_flat[moves[least_ant, r]]
            size += 1
    return least, size


@numba.njit(cache=True, error_model="numpy")
def _simplified_update(
    moves, rows, arrived, start, nbr, nbr_flat, eid, elen, case_kind, case_dir, q, dep, best,
    best_path, on_path, path, dirs,
):  # fmt: skip
    """Deposits of the simplified routes into ``dep``; ``(least length, best size)``.

    Ants that walked the same moves form one group (in order of their first
    ant), simplified once and deposited once with ``count * Q / L``.  A route
    shorter than ``best`` (and than the groups before it) is written to
    ``best_path`` and its size returned (-1 when none is).
    """
    ants = moves.shape[0]
    no_move = 8 * (nbr.shape[0] - 1)
    first = np.empty(ants, dtype=np.int64)
    count = np.zeros(ants, dtype=np.int64)
    groups = 0
    for a in range(ants):
        if not arrived[a]:
            continue
        for g in range(groups):
            if _same_walk(moves, first[g], a, rows):
                count[g] += 1
                break
        else:
            first[groups] = a
            count[groups] = 1
            groups += 1
    least = np.inf
    best_size = -1
    for g in range(groups):
        a = first[g]
        path[0] = start
        size = 1
        for r in range(rows):
            move = moves[a, r]
            if move != no_move:
                path[size] = nbr_flat[move]
                dirs[size - 1] = move % 8
                size += 1
        size = simplify_route(path, dirs, size, on_path, nbr, elen, case_kind, case_dir)
        length = 0.0
        for i in range(size - 1):
            length += elen[path[i], dirs[i]]
        if length < best:
            best, best_size = length, size
            for i in range(size):
                best_path[i] = path[i]
        least = min(least, length)
        deposit = count[g] * q / max(length, 1e-12)
        for i in range(size - 1):
            dep[eid[path[i], dirs[i]]] += deposit
    return least, best_size


@numba.njit(cache=True, error_model="numpy")
def run_colony(
    nbr, nbr_flat, eid, eid_flat, n_edges, elen, cand_eta, move_len, far_flat, far_eid, again,
    start, goal, ants, rhos, alpha, q, tau0, simplify, double_step, strict, lookahead, up, down,
    case_kind, case_dir, rng,
):  # fmt: skip
    """The iterations of one colony: walk the ants, then evaporate and deposit (eqs. 3-5).

    ``nbr_flat`` and ``eid_flat`` are the tables flattened, ``n_edges`` the
    sentinel edge id.  Returns ``(history, best route as cell indices, dead
    ants, arrived ants, double steps)``; the route is empty when no ant ever
    arrived.  An iteration in which no ant arrives changes no pheromone.
    """
    n = nbr.shape[0] - 1
    no_move = 8 * n
    tau = np.full(n_edges + 1, tau0)
    tau[n_edges] = 0.0
    dep = np.zeros(n_edges + 1)
    free = np.ones((ants, n + 1), dtype=np.bool_)
    for a in range(ants):
        free[a, n] = False  # the sentinel cell is never free
    moves = np.full((ants, min(FIRST_ROWS, 2 * n + 2)), no_move, dtype=np.int64)
    here = np.empty(ants, dtype=np.int64)
    active = np.empty(ants, dtype=np.int64)
    arrived = np.zeros(ants, dtype=np.bool_)
    counts = np.zeros(2, dtype=np.int64)  # dead ants, double steps
    history = np.empty(len(rhos))
    best, best_size, n_arrived = np.inf, 0, 0
    best_path = np.empty(n + 1, dtype=np.int64)
    on_path = np.zeros(n + 1, dtype=np.int64)
    path = np.empty(n + 1, dtype=np.int64)
    dirs = np.empty(n + 1, dtype=np.int64)
    rows = 0
    for t in range(len(rhos)):
        # Free again what the last walk took, so a large map costs what the ants walk.
        for a in range(ants):
            for r in range(rows):
                if moves[a, r] != no_move:
                    free[a, nbr_flat[moves[a, r]]] = True
                    moves[a, r] = no_move
            free[a, start] = False
        moves, rows = _walk(
            nbr, eid, cand_eta, tau, alpha, far_flat, far_eid, again, double_step, strict,
            lookahead, up, down, start, goal, rng, free, moves, here, active, arrived, counts,
        )  # fmt: skip
        done = 0
        for a in range(ants):
            done += arrived[a]
        n_arrived += done
        if not done:
            # No arrival, no update: evaporating anyway would wear the initial pheromone
            # down until the first route found dwarfed everything else.
            history[t] = np.inf
            continue
        if simplify:
            least, size = _simplified_update(
                moves, rows, arrived, start, nbr, nbr_flat, eid, elen, case_kind, case_dir, q,
                dep, best, best_path, on_path, path, dirs,
            )  # fmt: skip
        else:
            least, size = _walked_update(
                moves, rows, arrived, start, nbr_flat, eid_flat, move_len, q, dep, best, best_path
            )
        history[t] = least
        if size >= 0:  # the new best is this iteration's least length
            best, best_size = least, size
        keep = 1.0 - rhos[t]
        for e in range(n_edges + 1):
            tau[e] = tau[e] * keep + dep[e]
            dep[e] = 0.0
        tau[n_edges] = 0.0
    return history, best_path[:best_size].copy(), counts[0], n_arrived, counts[1]
