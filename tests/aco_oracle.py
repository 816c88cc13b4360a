"""The ant colony's iterations interpreted with numpy: the oracle of the compiled colony.

:func:`search` has the signature of ``workshop_sim.planning.aco._search`` and
moves every walking ant by one step with one numpy expression, drawing one
``rng.random(size)`` per step.  ``tests/test_aco.py`` runs the colony with
either and asks for the same routes, lengths, histories and counts, bit for
bit.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from workshop_sim.planning.aco import PHEROMONE_RTOL, _Colony, _Found
from workshop_sim.planning.simplify import simplify_cells


@dataclass
class _Run:
    """The per-run buffers: ant ``a`` owns the slice ``a * (n + 1) .. a * (n + 1) + n`` of
    ``free`` (its tabu list); column ``a`` of ``moves`` lists its moves (one row per step,
    two with the double step), unused entries holding ``no_move``."""

    colony: _Colony
    free: np.ndarray
    moves: np.ndarray
    first_slot: np.ndarray
    rows_used: int = 0
    routes: dict[bytes, tuple[float, np.ndarray, list]] = field(default_factory=dict)
    history: list[float] = field(default_factory=list)
    best_len: float = math.inf
    best_route: list | None = None
    dead: int = 0
    arrived: int = 0
    double: int = 0


def search(
    colony: _Colony,
    rng: np.random.Generator,
    rhos: list[float],
    *,
    ants: int,
    alpha: float,
    q: float,
    tau0: float,
    simplify: bool,
) -> _Found:
    """The iterations: walk the ants, then evaporate and deposit (eqs. 3-5)."""
    n = colony.tables.n
    stride = n + 1
    run = _Run(
        colony,
        free=np.empty(ants * stride, dtype=bool),
        moves=np.full((2 * n + 2, ants), 8 * n, dtype=np.intp),
        first_slot=np.arange(ants) * stride,
    )
    n_edges = colony.tables.n_edges
    tau = np.full(n_edges + 1, float(tau0))
    tau[n_edges] = 0.0
    deposits = _simplified_deposits if simplify else _walked_deposits
    for rho in rhos:
        weight, jump = _weights(colony, tau, alpha)
        done_ants = _walk(run, weight, jump, rng)
        run.arrived += done_ants.size
        if not done_ants.size:
            run.history.append(math.inf)
            continue
        lengths, edge_ids, deposit = deposits(run, run.moves[: run.rows_used, done_ants], q)
        run.history.append(float(lengths.min()))
        tau *= 1.0 - rho
        tau += np.bincount(edge_ids.ravel(), weights=deposit.ravel(), minlength=n_edges + 1)
        tau[n_edges] = 0.0
    return _Found(run.history, run.best_route, run.dead, run.arrived, run.double)


def _weights(colony: _Colony, tau: np.ndarray, alpha: float):
    """This iteration's ``tau**alpha * eta**beta`` per move and, with the double step, the
    far cell each move may jump on to (``n`` where the pheromone test fails)."""
    tables = colony.tables
    weight = tau[tables.eid]
    if alpha != 1.0:
        weight **= alpha
    weight *= colony.cand_eta
    if not colony.double_step:
        return weight, None
    far, walked = tau[colony.far_eid], tau[tables.eid.ravel()]
    if colony.strict:
        passes = far > walked * (1.0 + PHEROMONE_RTOL)
    else:
        passes = far >= walked * (1.0 - PHEROMONE_RTOL)
    return weight, np.where(passes, colony.far_flat, tables.n)


def _walk(run: _Run, weight: np.ndarray, jump: np.ndarray | None, rng) -> np.ndarray:
    """Send every ant out once; the ants that arrived, in order."""
    colony = run.colony
    n, nbr, goal = colony.tables.n, colony.tables.nbr, colony.goal
    nbr_flat = nbr.ravel()
    free, moves = run.free, run.moves
    free.fill(True)
    free[run.first_slot + n] = False
    free[run.first_slot + colony.start] = False
    moves[: run.rows_used] = colony.no_move
    ants = run.first_slot.size
    act, slot, here = np.arange(ants), run.first_slot, np.full(ants, colony.start)
    arrived: list[np.ndarray] = []
    row = 0
    while act.size:
        w = weight.take(here, axis=0)
        w *= free.take(slot[:, None] + nbr.take(here, axis=0))
        cum = w.cumsum(axis=1)
        total = cum[:, -1]
        if not total.all():
            live = total > 0.0
            run.dead += act.size - int(np.count_nonzero(live))
            act, slot, here, cum, total = (
                act[live], slot[live], here[live], cum[live], total[live]
            )  # fmt: skip
            if not act.size:
                break
        u = rng.random(act.size)
        u *= total
        flat = here * 8
        flat += (cum > u[:, None]).argmax(axis=1)
        nxt = nbr_flat.take(flat)
        free[slot + nxt] = False
        moves[row, act] = flat
        if jump is not None:
            nxt = _double_step(run, jump, flat, act, slot, nxt, row + 1)
            row += 2
        else:
            row += 1
        here = nxt
        if goal in nxt:
            done = nxt == goal
            arrived.append(act[done])
            keep = ~done
            act, slot, here = act[keep], slot[keep], here[keep]
    run.rows_used = row
    return np.sort(np.concatenate(arrived)) if arrived else np.arange(ants)[:0]


def _double_step(run: _Run, jump, flat, act, slot, nxt, row) -> np.ndarray:
    """Algorithm 1's second move, for the ants whose jump is allowed; where each ant now is."""
    colony, free = run.colony, run.free
    far = jump.take(flat)
    ok = free.take(slot + far)
    if colony.lookahead and ok.any():
        idx = np.flatnonzero(ok)
        f = far[idx]
        onward = free.take(slot[idx, None] + colony.tables.nbr.take(f, axis=0)).any(axis=1)
        ok[idx] = onward | (f == colony.goal)
    if ok.any():
        twice, far_ok = act[ok], far[ok]
        free[slot[ok] + far_ok] = False
        run.moves[row, twice] = colony.again.take(flat[ok])
        nxt = np.where(ok, far, nxt)
        run.double += twice.size
    return nxt


def _walked_deposits(run: _Run, walked: np.ndarray, q: float):
    """(lengths, edge ids, deposits) of the walked routes, as walked; updates the best."""
    colony = run.colony
    lengths = colony.move_len[walked].sum(axis=0)
    edge_ids = colony.tables.eid.ravel()[walked]
    best = int(lengths.argmin())
    if lengths[best] < run.best_len:
        run.best_len = float(lengths[best])
        run.best_route = _cells(colony, walked[:, best])
    deposit = np.broadcast_to(q / np.maximum(lengths, 1e-12), edge_ids.shape)
    return lengths, edge_ids, deposit


def _simplified_deposits(run: _Run, walked: np.ndarray, q: float):
    """(lengths, edge ids, deposits) of the walked routes once simplified; updates the best."""
    colony = run.colony
    walked = np.ascontiguousarray(walked.T)
    size = walked.shape[1] * walked.itemsize
    flat_bytes = walked.tobytes()
    ants_on: dict[bytes, int] = {}
    for i in range(0, len(flat_bytes), size):
        key = flat_bytes[i : i + size]
        ants_on[key] = ants_on.get(key, 0) + 1
    lengths, edge_ids, deposit = [], [], []
    for key, count in ants_on.items():
        route = run.routes.get(key)
        if route is None:
            column = np.frombuffer(key, dtype=walked.dtype)
            cells = simplify_cells(_cells(colony, column), colony.tables.segment_length)
            segs = [colony.tables.segments[ab] for ab in itertools.pairwise(cells)]
            route = run.routes[key] = (
                sum(w for _, w in segs), np.array([e for e, _ in segs], dtype=np.intp), cells
            )  # fmt: skip
        if route[0] < run.best_len:
            run.best_len, run.best_route = route[0], route[2]
        lengths.append(route[0])
        edge_ids.append(route[1])
        deposit.append(np.full(route[1].size, count * q / max(route[0], 1e-12)))
    return np.array(lengths), np.concatenate(edge_ids), np.concatenate(deposit)


def _cells(colony: _Colony, moves: np.ndarray) -> list:
    """The cells of the route that leaves the start with ``moves``."""
    tables = colony.tables
    reached = tables.nbr.ravel()[moves[moves != colony.no_move]]
    return [tables.cells[colony.start], *(tables.cells[i] for i in reached.tolist())]
