"""An AGV as a SimPy process: park, take a task, drive cell by cell, give way.

Motion follows the hold-request-release rule.  The AGV holds the cell it
stands on; to move it requests the next cell (priority key ``(task priority,
AGV index)``, lower first), holds both cells while it moves for
``length / speed`` T, and releases the cell it left on arrival.  A request that
cannot be granted at once is a conflict: the AGV waits until it is granted,
until ``replan_after`` T have passed (it then re-plans around the cells held by
others), or until the deadlock resolver tells it to give way.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Generator, Sequence
from typing import TYPE_CHECKING, Any

import simpy

from workshop_sim.errors import UserError
from workshop_sim.grid import Cell, diagonal_block
from workshop_sim.planning import PlanResult, path_length
from workshop_sim.sim.workshop import fmt_cell
from workshop_sim.trace import Move

if TYPE_CHECKING:
    from workshop_sim.scenario.model import AgvSpec, TaskSpec
    from workshop_sim.sim.workshop import Workshop

#: What a failed step returns: ("timeout", None), ("replan", path) or
#: ("backoff", (path, others, reason)); the resolver also uses ("ask", (waiter, avoid)).
Outcome = tuple[str, Any] | None

#: Cells a parked AGV explores at most when looking for a place to move aside to.
ASIDE_SEARCH_LIMIT = 4000

#: How often a boxed-in parked AGV tries to move aside, ``backoff_delay`` apart.
ASIDE_ATTEMPTS = 5


class Agv:
    """One vehicle and its process.

    Attributes
    ----------
    cell : cell
        Where it stands (or the cell it is leaving while moving).
    held : list of cells
        Cells it holds: one when standing, two while moving.
    state : {"idle", "busy", "pausing", "yielding"}
        Parked, serving a task, pausing after a deadlock back-off, or moving
        aside for another AGV while parked.
    waiting_for : cell or None
        The cell it has requested and is waiting for.
    route : list of cells
        Its remaining route, starting at ``cell``.
    goal : cell or None
        Where the current leg ends.
    """

    def __init__(self, workshop: Workshop, spec: AgvSpec, index: int) -> None:
        self.ws = workshop
        self.id = spec.id
        self.index = index
        self.speed = spec.speed
        self.cell: Cell = tuple(spec.start)  # type: ignore[assignment]
        self.held: list[Cell] = [self.cell]
        self.task: TaskSpec | None = None
        self.state = "idle"
        self.waiting_for: Cell | None = None
        self.route: list[Cell] = [self.cell]
        self.goal: Cell | None = None
        self.yield_key: tuple[float, int] | None = None
        self._hold = workshop.cells[self.cell].request(priority=self.key)
        self._hold.agv = self
        if not self._hold.triggered:
            other = workshop.holder(self.cell)
            raise UserError(
                f"agvs: {self.id} and {other.id if other else '?'} both start in cell "
                f"{fmt_cell(self.cell)}"
            )
        self.wake = workshop.env.event()
        self._pause = workshop.env.event()
        self._wait_req: simpy.Event | None = None
        self._patience: float | None = None
        self._interrupted = False
        self.process = workshop.env.process(self.run())

    def __repr__(self) -> str:
        return f"Agv({self.id!r} at {self.cell}, {self.state})"

    @property
    def key(self) -> tuple[float, int]:
        """Request priority: (task priority, AGV index); parked AGVs come last."""
        if self.yield_key is not None:
            return self.yield_key
        return (self.task.priority if self.task else math.inf, self.index)

    @property
    def task_id(self) -> str:
        return self.task.id if self.task else ""

    # -- the process -------------------------------------------------------------
    def run(self) -> Generator[simpy.Event, Any, None]:
        """Park until the dispatcher assigns a task or someone needs this cell."""
        while True:
            self.state = "idle"
            self.route = [self.cell]
            self.goal = None
            self.ws.dispatcher.assign()
            kind, arg = yield self.wake
            self.wake = self.ws.env.event()
            if kind == "task":
                self.state = "busy"
                self.task = arg
                yield from self.serve(arg)
                self.task = None
            else:
                self.state = "yielding"
                yield from self.move_aside(*arg)

    def serve(self, task: TaskSpec) -> Generator[simpy.Event, Any, None]:
        """Drive to the pickup (if any), then to the dropoff; completed on arrival."""
        if task.pickup is not None:
            yield from self.drive(tuple(task.pickup), "pickup")
        yield from self.drive(tuple(task.dropoff), "dropoff")
        self.ws.log(self.id, task.id, "completed", f"at={fmt_cell(self.cell)}")
        self.ws.dispatcher.completed(task, self)

    @property
    def giving_way(self) -> bool:
        """Whether this AGV has been told to abandon its wait and has not yet done so."""
        return self._interrupted

    def interrupt_wait(self, action: Outcome) -> bool:
        """Make this AGV abandon its pending cell request and do ``action``.

        Only a wait that is still pending is interrupted (never a move), and
        at most one interrupt is in flight; returns whether it was sent.
        """
        req = self._wait_req
        if req is None or req.triggered or self._interrupted:
            return False
        self._interrupted = True
        self.process.interrupt(action)
        return True

    def ask_to_yield(self, waiter: Agv, avoid: set[Cell] | None = None) -> bool:
        """Ask a parked AGV to move out of ``waiter``'s way; returns whether it was asked.

        It moves to a cell outside ``avoid``, by default ``waiter``'s remaining
        route.  An AGV pausing after a back-off ends its pause instead; any
        other AGV ignores the request.
        """
        if self.state == "idle" and not self.wake.triggered:
            if avoid is None:
                avoid = set(waiter.route) | set(waiter.held)
            self.wake.succeed(("yield", (waiter, avoid)))
            return True
        if self.state == "pausing" and not self._pause.triggered:
            self._pause.succeed()
            return True
        return False

    # -- planning ---------------------------------------------------------------------
    def propose(self, goal: Cell, blocked: set[Cell] | Sequence[Cell] = ()) -> PlanResult:
        """Ask the planner service for a route to ``goal`` (not yet adopted)."""
        weight = self.ws.policy.plan_weight(self.ws, self.id, self.ws.now)
        return self.ws.planner.plan(self.id, self.cell, goal, weight=weight, blocked=blocked)

    def adopt(self, path: list[Cell], event: str, reason: str) -> list[Cell]:
        """Take ``path`` as the route: log it and tell the policy the planned times."""
        graph = self.ws.graph
        times = [self.ws.now]
        for a, b in itertools.pairwise(path):
            times.append(times[-1] + graph.edges[a, b]["length"] / self.speed)
        self.ws.schedules[self.id] = list(zip(path, times, strict=True))
        self.ws.policy.on_planned(self.ws, self.id, path, times)
        self.route = path
        self.ws.log(
            self.id,
            self.task_id,
            event,
            f"reason={reason} to={fmt_cell(path[-1])} cells={len(path)} "
            f"length={times[-1] - times[0]:.6f}",
        )
        return path

    def plan_route(
        self, goal: Cell, event: str, reason: str, avoid_others: bool = False
    ) -> list[Cell]:
        """Plan and adopt a route to ``goal``; with ``avoid_others``, around held cells first."""
        if avoid_others:
            result = self.propose(goal, self.ws.cells_held_by_others(self))
            if result.success and len(result.path) > 1:
                return self.adopt(result.path, event, reason + "-around")
        result = self.propose(goal)
        if not result.success:
            self.ws.log(self.id, self.task_id, event, f"reason={reason} to={fmt_cell(goal)} none")
            return []
        return self.adopt(result.path, event, reason)

    # -- driving ---------------------------------------------------------------------
    def drive(self, goal: Cell, leg: str) -> Generator[simpy.Event, Any, None]:
        """Drive to ``goal`` whatever happens on the way (the time cap ends hopeless runs)."""
        self.goal = goal
        if self.cell == goal:
            return
        path = self.plan_route(goal, "planned", leg)
        while self.cell != goal:
            if len(path) < 2:
                yield self.ws.env.timeout(self.ws.replan_after)
                path = self.plan_route(goal, "replanned", "retry", avoid_others=True)
                continue
            outcome = yield from self.step(path[1])
            if outcome is None:
                path = path[1:]
                self.route = path
                continue
            kind, arg = outcome
            if kind == "replan":
                path = self.adopt(arg, "replanned", "deadlock")
            elif kind == "backoff":
                yield from self.back_off(*arg)
                path = self.plan_route(goal, "replanned", "backoff")
            else:
                path = self.replan_after_timeout(goal, path)

    def replan_after_timeout(self, goal: Cell, path: list[Cell]) -> list[Cell]:
        """Re-plan around the cells held by others, if the detour is worth it.

        A detour is taken only when it is at most ``replan_after * speed``
        metres longer than the route being waited on (about what another wait
        would cost); otherwise the AGV re-plans on the free map, which usually
        means it keeps waiting for the same cell.  Without this rule two AGVs
        can chase each other around a pillar for ever, each detouring in turn.
        """
        around = self.propose(goal, self.ws.cells_held_by_others(self))
        if around.success and len(around.path) > 1:
            extra = path_length(self.ws.graph, around.path) - path_length(self.ws.graph, path)
            if extra <= self.ws.replan_after * self.speed:
                return self.adopt(around.path, "replanned", "timeout-around")
        return self.plan_route(goal, "replanned", "timeout")

    def _way_out(
        self, strict: set[Cell], parked: set[Cell], queued: dict[Cell, Agv]
    ) -> list[Cell] | None:
        """A way out through parked and queued AGVs whose queued ones were told to back off.

        Each first step is tried in turn (a way out may exist on one side
        only).  Parked AGVs on a way out are asked to move aside in any case.
        """
        ws = self.ws
        first_steps = list(ws.graph.neighbors(self.cell))
        for first in first_steps:
            others = set(first_steps) - {first}
            exit_path = retreat_route(
                ws, self, strict, busy_routes(ws, self), True, parked | set(queued), others
            )
            if len(exit_path) < 2:
                continue
            self.route = exit_path
            for cell in exit_path[1:]:
                holder = ws.holder(cell)
                if holder is not None and cell not in queued:
                    holder.ask_to_yield(self, strict | set(exit_path))
            # AGVs queued on the way out back off, the farthest first.
            blockers = list(dict.fromkeys(queued[c] for c in exit_path[:0:-1] if c in queued))
            if blockers and self._let_out(blockers, exit_path):
                return exit_path
        return None

    def _let_out(self, blockers: list[Agv], exit_path: list[Cell]) -> bool:
        """Tell the waiting ``blockers`` (farthest out first) to back off ``exit_path``.

        Each gets a retreat off the way out to a distinct cell, through cells
        that are vacant or held by blockers farther out (they move first).
        Nobody is told anything unless every blocker has such a retreat.
        """
        ws = self.ws
        exit_cells = set(exit_path)
        reserved: set[Cell] = set()
        ahead: set[Cell] = set()
        plans = []
        for blocker in blockers:
            route = retreat_route(
                ws,
                blocker,
                exit_cells | reserved,
                busy_routes(ws, blocker),
                True,
                passable=ahead - reserved,
                closed=reserved,
            )
            if not route:
                return False
            reserved.add(route[-1])
            ahead.update(blocker.held)
            plans.append((blocker, route))
        sent = False
        for blocker, route in plans:
            action = ("backoff", (route, [self], f"let-out-{self.id}"))
            sent = blocker.interrupt_wait(action) or sent
        if sent:
            # Wait for the way out as long as the slowest retreat takes, and then some.
            self._patience = ws.replan_after + max(
                path_length(ws.graph, route) / blocker.speed for blocker, route in plans
            )
        return sent

    def step(self, nxt: Cell) -> Generator[simpy.Event, Any, Outcome]:
        """Move one segment to the neighbouring cell ``nxt``; None on success."""
        ws = self.ws
        env = ws.env
        req = ws.cells[nxt].request(priority=self.key)
        req.agv = self
        if not req.triggered:
            outcome = yield from self._wait(req, nxt)
            if outcome is not None:
                return outcome
        self.held.append(nxt)
        src = self.cell
        block = block_req = None
        if src[0] != nxt[0] and src[1] != nxt[1]:
            # Holders of a block are moving, so this wait is always short.
            block = ws.block(src, nxt)
            block_req = block.request(priority=self.key)
            block_req.agv = self
            if not block_req.triggered:
                yield from self._wait_block(block_req, src, nxt)
        t_depart = env.now
        ws.record_points.record(src, nxt, self.id, t_depart)
        yield env.timeout(ws.graph.edges[src, nxt]["length"] / self.speed)
        if block is not None:
            block.release(block_req)
        ws.cells[src].release(self._hold)
        self.held.remove(src)
        self._hold = req
        self.cell = nxt
        ws.moves.append(Move(self.id, self.task_id, src, nxt, t_depart, env.now))
        return None

    def _wait(self, req: simpy.Resource, nxt: Cell) -> Generator[simpy.Event, Any, Outcome]:
        ws = self.ws
        env = ws.env
        holder = ws.holder(nxt)
        self.waiting_for = nxt
        t0 = env.now
        ws.log(
            self.id,
            self.task_id,
            "wait_start",
            f"cell={fmt_cell(nxt)} holder={holder.id if holder else ''}",
        )
        if holder is not None:
            holder.ask_to_yield(self)
        self._wait_req = req
        action = ws.deadlocks.on_wait(self)
        if action is None:
            try:
                yield req | env.timeout(self._patience or ws.replan_after)
            except simpy.Interrupt as interrupt:
                action = interrupt.cause
            self._interrupted = False
        self._wait_req = None
        self.waiting_for = None
        if req.triggered:
            outcome = "granted"
            action = None
        else:
            req.cancel()
            action = action or ("timeout", None)
            outcome = action[0]
        ws.log(
            self.id,
            self.task_id,
            "wait_end",
            f"cell={fmt_cell(nxt)} waited={env.now - t0:.6f} outcome={outcome}",
        )
        return action

    def _wait_block(
        self, req: simpy.Resource, src: Cell, nxt: Cell
    ) -> Generator[simpy.Event, Any, None]:
        # Only AGVs in motion hold a block, so this wait cannot deadlock.
        ws = self.ws
        t0 = ws.now
        user = ws.block(src, nxt).users[0]
        block = fmt_cell(diagonal_block(src, nxt))
        ws.log(self.id, self.task_id, "wait_start", f"block={block} holder={user.agv.id}")
        yield req
        ws.log(
            self.id,
            self.task_id,
            "wait_end",
            f"block={block} waited={ws.now - t0:.6f} outcome=granted",
        )

    def back_off(
        self, path: list[Cell], others: Sequence[Agv], reason: str
    ) -> Generator[simpy.Event, Any, None]:
        """Retreat along ``path`` (to break a deadlock, or to let a parked AGV out), then pause.

        The pause lasts ``backoff_delay`` T and then goes on, in steps of
        ``backoff_delay``, while one of the ``others`` still has a cell this AGV
        left on its remaining route, up to ``4 * replan_after`` in total.  It
        ends early when another AGV waits for this AGV's cell.
        """
        ws = self.ws
        ws.log(
            self.id,
            self.task_id,
            "yielded",
            f"reason={reason} from={fmt_cell(self.cell)} to={fmt_cell(path[-1])}",
        )
        vacated = set(self.held)
        self.route = path
        for nxt in path[1:]:
            if (yield from self.step(nxt)) is not None:
                break
            self.route = self.route[1:]
        vacated.difference_update(self.held)
        waited = 0.0
        while waited < 4 * ws.replan_after:
            self.state = "pausing"
            self._pause = ws.env.event()
            yield self._pause | ws.env.timeout(ws.backoff_delay)
            self.state = "busy"
            waited += ws.backoff_delay
            if self._pause.triggered:
                break
            if not any(c in o.route for o in others if o.state != "idle" for c in vacated):
                break

    def move_aside(self, waiter: Agv, avoid: set[Cell]) -> Generator[simpy.Event, Any, None]:
        """Leave this parking cell for a nearby vacant cell outside ``avoid``.

        A cell off every busy AGV's route is preferred.  When the way out is
        blocked (a parked AGV at the end of a dead end), the blockers make
        room: parked AGVs on the way out move aside too, and AGVs queued on it
        (the waiter, and those behind it) back off, the farthest first, while
        this AGV queues for the first cell out ahead of everyone.  After
        :data:`ASIDE_ATTEMPTS` tries, ``backoff_delay`` apart, it gives up (the
        waiter re-plans after ``replan_after``).
        """
        ws = self.ws
        strict = set(avoid)
        path: list[Cell] = []
        key = waiter.key
        for attempt in range(ASIDE_ATTEMPTS):
            if attempt:
                yield ws.env.timeout(ws.backoff_delay)
            path = retreat_route(ws, self, strict, busy_routes(ws, self), fallback=True)
            if len(path) >= 2:
                break
            parked = {c for a in ws.agvs if a is not self and a.state == "idle" for c in a.held}
            queued = {
                c: a
                for a in ws.agvs
                if a is not self and a.waiting_for is not None and not a.giving_way
                for c in a.held
            }
            exit_path = self._way_out(strict, parked, queued)
            if exit_path is not None:
                # Queue for the first cell out at once, ahead of everyone, so
                # that nobody else slips into the gap the blockers leave.
                path = exit_path
                key = (-math.inf, self.index)
                break
        else:
            self.route = [self.cell]
            self._patience = None
            return
        ws.log(
            self.id,
            "",
            "yielded",
            f"reason=parked for={waiter.id} from={fmt_cell(self.cell)} to={fmt_cell(path[-1])}",
        )
        self.yield_key = key
        self.goal = path[-1]
        self.route = path
        try:
            for nxt in path[1:]:
                if (yield from self.step(nxt)) is not None:
                    break
                self.route = self.route[1:]
        finally:
            self.yield_key = None
            self._patience = None


def busy_routes(ws: Workshop, agv: Agv) -> set[Cell]:
    """Cells on the remaining routes (and held) of every non-idle AGV except ``agv``."""
    cells: set[Cell] = set()
    for other in ws.agvs:
        if other is not agv and other.state != "idle":
            cells.update(other.route)
            cells.update(other.held)
    return cells


def retreat_route(
    ws: Workshop,
    agv: Agv,
    strict: set[Cell],
    soft: set[Cell],
    fallback: bool,
    passable: set[Cell] | frozenset[Cell] = frozenset(),
    closed: set[Cell] | frozenset[Cell] = frozenset(),
) -> list[Cell]:
    """Shortest route (in moves) through vacant cells to a cell not in ``strict``.

    A target outside ``soft`` as well is preferred; without one, the nearest
    cell outside ``strict`` is taken only when ``fallback`` is true.  Cells in
    ``passable`` count as vacant and cells in ``closed`` are never entered.
    Returns ``[]`` when there is no such cell within :data:`ASIDE_SEARCH_LIMIT`
    cells.
    """
    parent: dict[Cell, Cell | None] = {agv.cell: None}
    queue = deque([agv.cell])
    second = None
    target = None
    while queue and len(parent) < ASIDE_SEARCH_LIMIT:
        cell = queue.popleft()
        if cell != agv.cell and cell not in strict:
            if cell not in soft:
                target = cell
                break
            if second is None:
                second = cell
        for n in ws.graph.neighbors(cell):
            if n not in parent and n not in closed and (n in passable or ws.holder(n) is None):
                parent[n] = cell
                queue.append(n)
    if target is None and fallback:
        target = second
    if target is None:
        return []
    path = [target]
    while parent[path[-1]] is not None:
        path.append(parent[path[-1]])
    return path[::-1]
