"""Task release and assignment.

A release process puts each task into a ``simpy.PriorityStore`` at its
release time, keyed ``(priority, release, declaration order)`` so that lower
priority numbers come first and ties go first-in, first-out.  Whenever tasks
are released or an AGV parks, the dispatcher hands the most urgent released
tasks to idle AGVs: the nearest idle AGV (octile distance to the task's first
stop, then AGV index) wins, and a task with a fixed ``agv`` waits for that AGV
while less urgent tasks may go to others.

A policy that plans ahead (an :class:`~workshop_sim.sim.policy.ArrivalEstimates`,
``reservation``) knows when every AGV's committed work ends; then each task goes
to the AGV with the earliest estimated arrival at its first stop, busy or not
(then AGV index).  A task whose earliest AGV is busy stays queued until the
next round, and that AGV is not counted for less urgent tasks meanwhile.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Collection, Generator, Iterator, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import simpy

from workshop_sim.core.trace import format_detail
from workshop_sim.scenario.model import DISPATCH_RULES
from workshop_sim.sim.dispatch import Pairing, TaskPool, first_stop, pair
from workshop_sim.sim.policy import ArrivalEstimates
from workshop_sim.sim.task_routes import TaskRoutes

if TYPE_CHECKING:
    from workshop_sim.core.grid import Cell
    from workshop_sim.scenario.model import DispatchSpec, TaskSpec
    from workshop_sim.sim.agv import Agv
    from workshop_sim.sim.workshop import Workshop


def by_priority(heap: Sequence[simpy.PriorityItem]) -> Iterator[tuple[int, simpy.PriorityItem]]:
    """The items of the binary heap ``heap`` with their index, most urgent first, unchanged.

    A walk down the heap from its root, so that looking at the first ``k``
    items costs ``O(k log k)`` instead of sorting the whole queue (each
    assignment looks at the few most urgent tasks of a queue that may be long).

    Examples
    --------
    >>> items = []
    >>> for p in [5, 1, 4, 2, 3]:
    ...     heapq.heappush(items, simpy.PriorityItem(p, f"t{p}"))
    >>> [(i, it.item) for i, it in by_priority(items)]
    [(0, 't1'), (1, 't2'), (4, 't3'), (2, 't4'), (3, 't5')]
    """
    frontier = [(heap[0].priority, 0)] if heap else []
    while frontier:
        _priority, i = heapq.heappop(frontier)
        yield i, heap[i]
        for child in (2 * i + 1, 2 * i + 2):
            if child < len(heap):
                heapq.heappush(frontier, (heap[child].priority, child))


def remove_from_heap(heap: list[simpy.PriorityItem], i: int) -> None:
    """Remove item ``i`` of the binary heap ``heap`` in ``O(log n)``, keeping it a heap.

    Examples
    --------
    >>> items = []
    >>> for p in [5, 1, 4, 2, 3]:
    ...     heapq.heappush(items, simpy.PriorityItem(p, p))
    >>> remove_from_heap(items, 1)
    >>> [it.item for _i, it in by_priority(items)]
    [1, 3, 4, 5]
    """
    last = heap.pop()
    if i == len(heap):
        return
    heap[i] = last
    # Down to where it belongs below i, then up, if it is more urgent than its new parent.
    heapq._siftup(heap, i)
    heapq._siftdown(heap, 0, i)


def leg_reason(task: TaskSpec, visit: int) -> str:
    """The ``reason`` of the ``planned`` event of the leg to ``task``'s visit ``visit``.

    Examples
    --------
    >>> from workshop_sim.scenario.model import TaskSpec
    >>> t = TaskSpec("J", dropoff=(0, 3), pickup=(0, 1), stops=((0, 2),))
    >>> [leg_reason(t, k) for k in range(3)]
    ['pickup', 'stop', 'dropoff']
    """
    if visit == len(task.visits) - 1:
        return "dropoff"
    return "pickup" if visit == 0 and task.pickup is not None else "stop"


#: Picks the AGV for a task (given its first stop) and the extra ``assigned`` fields, or None.
Chooser = Callable[["TaskSpec", "Cell"], "tuple[Agv, dict[str, float]] | None"]


class Dispatcher:
    """Releases tasks and assigns them to parked AGVs.

    Attributes
    ----------
    store : simpy.PriorityStore
        Released tasks not yet assigned, as ``PriorityItem(key, task)``.
    done : simpy.Event
        Succeeds when every task is completed.
    completed_ids : list of str
        Task ids in completion order.
    """

    def __init__(
        self,
        workshop: Workshop,
        tasks: Sequence[TaskSpec],
        standing: Collection[str] = (),
        dispatch: DispatchSpec | None = None,
    ) -> None:
        self.ws = workshop
        # The rule and the pool of ``dispatch:`` live in sim/dispatch.py.
        self.rule = DISPATCH_RULES[0] if dispatch is None else dispatch.rule
        size = None if dispatch is None else dispatch.pool
        self.job_weight = 0.0 if dispatch is None else dispatch.job_weight
        self.end_game = dispatch is not None and dispatch.end_game
        self._all_released = False
        # The routes of the end game (sim/task_routes.py), kept from round to round.
        self.routes = TaskRoutes() if dispatch is not None and dispatch.routes else None
        self.end_game = self.end_game or self.routes is not None
        self.pool = None if size is None else TaskPool(workshop.env, size)
        self.tasks = list(tasks)
        self.store = simpy.PriorityStore(workshop.env)
        self.done = workshop.env.event()
        self.completed_ids: list[str] = []
        # Standing tasks (one-shot MAPF: reach the goal and stay there) are released
        # again whenever their AGV parks elsewhere after completing them.
        self._standing = {t.agv: t for t in self.tasks if t.id in standing and t.agv}
        self._expected = len(self.tasks)
        if not self.tasks:
            self.done.succeed()

    def start(self) -> None:
        """Start releasing tasks (after the AGVs exist, so that they park first at time 0)."""
        self.ws.env.process(self._release())

    def _release(self) -> Generator[simpy.Event, Any, None]:
        env = self.ws.env
        order = sorted(range(len(self.tasks)), key=lambda i: (self.tasks[i].release, i))
        for pos, i in enumerate(order):
            task = self.tasks[i]
            if task.release > env.now:
                yield env.timeout(task.release - env.now)
            if self.pool is not None:
                yield from self.pool.enter()
            # The priority as the scenario spells it (an int stays an int).
            self.ws.log("", task.id, "released", format_detail(priority=str(task.priority)))
            self.store.put(simpy.PriorityItem((task.priority, task.release, i), task))
            last_of_batch = (
                pos + 1 == len(order)
                or self.tasks[order[pos + 1]].release > env.now
                or self.pool is not None  # the next may wait for room
            )
            self._all_released = pos + 1 == len(order)
            if last_of_batch:
                self.assign()

    def assign(self) -> None:
        """Give the most urgent released tasks to idle AGVs (called on every change)."""
        idle = [a for a in self.ws.agvs if a.idle]
        if self._standing:
            self._release_standing(idle)
        if not idle or not self.store.items:
            return
        if self.rule != DISPATCH_RULES[0]:
            end_game = self.end_game and self._all_released
            pairs = pair(
                self.rule, self.ws, idle, self.store.items, self.job_weight, end_game, self.routes
            )
        else:
            pairs = self._in_task_order(idle)
        for _where, item, agv, why in pairs:
            task = item.item
            self.ws.log(
                agv.id,
                task.id,
                "assigned",
                format_detail(
                    **{"from": agv.cell},
                    distance=float(self.ws.grid.octile(agv.cell, first_stop(task))),
                    **why,
                ),
            )
            agv.assign(task)
        # Taken items leave the queue after the round: the rules read the heap as it was.
        for where, item, _agv, _why in pairs:
            self._take(where, item)

    def _in_task_order(self, idle: list[Agv]) -> list[Pairing]:
        """The ``task-order`` rule: the most urgent tasks first, each to its chosen AGV."""
        policy = self.ws.policy
        if isinstance(policy, ArrivalEstimates):
            choose = self._by_arrival(policy, idle)
        else:
            choose = self._nearest(idle)
        pairs: list[Pairing] = []
        for where, item in by_priority(self.store.items):
            chosen = choose(item.item, first_stop(item.item))
            if chosen is None:
                continue
            agv, why = chosen
            pairs.append((where, item, agv, why))
            idle.remove(agv)
            if not idle:
                break
        return pairs

    def _nearest(self, idle: list[Agv]) -> Chooser:
        """The nearest idle AGV by octile distance, then AGV index."""
        octile = self.ws.grid.octile

        charging = self.ws.charging

        def choose(task: TaskSpec, first: Cell) -> tuple[Agv, dict[str, float]] | None:
            candidates = idle if task.agv is None else [a for a in idle if a.id == task.agv]
            if not candidates:
                return None
            nearest = min(candidates, key=lambda a: (octile(a.cell, first), a.index))
            if charging is None or charging.feasible(nearest, task):
                return nearest, {}
            # Energy-feasible dispatch (sim/charging.py): the nearest that can do the job,
            # and when none can, the nearest charges first.
            fit = [a for a in candidates if charging.feasible(a, task)]
            if fit:
                return min(fit, key=lambda a: (octile(a.cell, first), a.index)), {}
            charging.charge_first(nearest, task)
            idle.remove(nearest)
            return None

        return choose

    def _by_arrival(self, policy: ArrivalEstimates, idle: list[Agv]) -> Chooser:
        """The AGV the policy expects at the first stop soonest, busy or not, then AGV index.

        When that AGV is busy nothing is chosen (the task stays queued), and the
        AGV is not counted for the less urgent tasks of this round.
        """
        agvs = self.ws.agvs  # in index order
        times = policy.arrival_times(self.ws, agvs)
        unclaimed = np.ones(len(agvs), dtype=bool)
        by_id = {a.id: k for k, a in enumerate(agvs)}

        def choose(task: TaskSpec, first: Cell) -> tuple[Agv, dict[str, float]] | None:
            if task.agv is None:
                candidates = unclaimed
            else:
                candidates = np.zeros(len(agvs), dtype=bool)
                candidates[by_id[task.agv]] = unclaimed[by_id[task.agv]]
            if not candidates.any():
                return None
            eta = times(first)
            earliest = None
            while True:
                # The earliest, then the lowest index (argmin's first minimum); an
                # unreachable cell (inf for all) goes to the first candidate.
                k = int(np.argmin(np.where(candidates, eta, np.inf)))
                if not candidates[k]:
                    k = int(np.flatnonzero(candidates)[0])
                charging = self.ws.charging
                if charging is None or agvs[k] not in idle or charging.feasible(agvs[k], task):
                    break
                # Energy-feasible dispatch (sim/charging.py): the next earliest that can
                # do the job, and when none can, the earliest charges first.
                earliest = agvs[k] if earliest is None else earliest
                candidates = candidates.copy()
                candidates[k] = False
                if not candidates.any():
                    charging.charge_first(earliest, task)
                    unclaimed[earliest.index] = False
                    idle.remove(earliest)
                    return None
            unclaimed[k] = False
            if agvs[k] not in idle:
                return None
            return agvs[k], {"eta": float(eta[k])}

        return choose

    def _take(self, where: int, item: simpy.PriorityItem) -> None:
        heap = self.store.items
        if where >= len(heap) or heap[where] is not item:  # moved by an earlier take
            where = next(k for k, x in enumerate(heap) if x is item)
        remove_from_heap(heap, where)

    def _release_standing(self, idle: Sequence[Agv]) -> None:
        """Release again the standing task of each idle AGV parked away from its dropoff."""
        queued = {item.item.id for item in self.store.items}
        for agv in idle:
            task = self._standing.get(agv.id)
            if task is None or task.id in queued or agv.cell == tuple(task.dropoff):
                continue
            if task.id not in self.completed_ids:
                continue  # not yet served: its first release is still to come
            self._expected += 1
            self.ws.log("", task.id, "released", format_detail(priority=str(task.priority)))
            key = (task.priority, self.ws.now, len(self.tasks) + self._expected)
            self.store.put(simpy.PriorityItem(key, task))
        self._check_done()

    def _check_done(self) -> None:
        if self.done.triggered or len(self.completed_ids) < self._expected:
            return
        for agv_id, task in self._standing.items():
            agv = self.ws.by_id[agv_id]
            if not (agv.parked and agv.cell == tuple(task.dropoff)):
                return
        self.done.succeed()

    def is_standing(self, task: TaskSpec) -> bool:
        """Whether ``task`` is standing: its AGV must end the run parked at its dropoff."""
        return self._standing.get(task.agv) is task

    def requeue(self, task: TaskSpec) -> None:
        """Put ``task``, handed back by a broken-down AGV, back in the queue, as first released.

        It keeps its place among the released tasks (its priority, release time
        and declaration order) and goes to whichever AGV the rule picks next.
        """
        i = next(k for k, t in enumerate(self.tasks) if t is task)
        self.store.put(simpy.PriorityItem((task.priority, task.release, i), task))
        self.assign()

    def completed(self, task: TaskSpec, agv: Agv) -> None:
        self.completed_ids.append(task.id)
        if self.pool is not None and not self.is_standing(task):
            self.pool.leave()
        self._check_done()
