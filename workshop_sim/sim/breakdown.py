"""Breakdowns: when an AGV fails, how it stands while it is repaired, and what its task does.

An AGV with ``failures`` (:class:`~workshop_sim.vehicle.battery.Failures`) has a
:class:`FailureClock`.  Its k-th failure falls due once ``up`` T have been
counted since the previous repair (or since 0), ``up`` and the repair time
being the k-th draw of :func:`~workshop_sim.vehicle.battery.failure_draws`
(its own seeded stream, whatever else the run draws).  What is counted is the
``clock`` of its failures:

``operating``
    only the time the AGV works: moves (departure to arrival), turns and
    loading or unloading; standing, waiting and being parked do not wear it.
``clock``
    all the time it is not broken, parked or not.

A failure that falls due takes effect at the AGV's next cell boundary: the
arrival of the move it fell due in, or the end of the turn or the handling.
Under the ``clock`` clock it also falls due while the AGV stands: a parked AGV
breaks at once (it is woken for it), one waiting for a cell when the wait ends
(before it moves again), one standing out a reservation's planned wait when it
would set off.

A broken AGV stands on its cell and holds it (an obstacle for everyone) for
its repair time, between the events ``breakdown`` and ``repaired`` (detail
``at=R,C``; state ``broken`` in the state log).  Nobody can ask it to move
aside, and it is never assigned a task.  With ``on_failure: requeue`` a task not
yet loaded goes back to the queue at the breakdown (event ``requeued``, detail
``task=ID``): any AGV may take it, from its first stop; the broken AGV parks
where it stands once repaired.  A loaded AGV keeps its load and carries on
after the repair, as every AGV does with ``resume`` (the default).  So a job
always gets nearer to done: the AGV nearest to it takes it, and once loaded it
is delivered by the AGV that carries it.

A motion controller hears of both ends (``on_breakdown`` and ``on_repaired`` of
:class:`~workshop_sim.sim.policy.MotionController`): ``reservation`` withdraws the
broken AGV's bookings, ``pibt`` holds it as a fixed obstacle.

Examples
--------
>>> from workshop_sim.vehicle.battery import Failures
>>> from workshop_sim.vehicle.durations import Duration
>>> clock = FailureClock(1, "A", Failures(Duration.constant(5), Duration.constant(2)))
>>> clock.count(3.0); clock.due(10.0)
False
>>> clock.count(2.0); clock.due(10.0), clock.repair
(True, 2.0)
>>> clock.repaired(12.0); clock.due(12.0), clock.k
(False, 1)
"""

from __future__ import annotations

from collections.abc import Generator
from typing import TYPE_CHECKING, Any

import simpy

from workshop_sim.core.trace import format_detail, is_charge_task
from workshop_sim.sim.agv_state import AgvState
from workshop_sim.sim.messages import BreakdownDue
from workshop_sim.sim.policy import MotionController
from workshop_sim.vehicle.battery import failure_draws

if TYPE_CHECKING:
    from collections.abc import Sequence

    from workshop_sim.scenario.model import AgvSpec, TaskSpec
    from workshop_sim.sim.agv import Agv
    from workshop_sim.sim.workshop import Workshop
    from workshop_sim.vehicle.battery import Failures


#: T within which a failure counts as due (far below the trace's 6 decimals).
TOLERANCE = 1e-9


class TaskHandedBack(Exception):  # noqa: N818 (a control-flow signal, not an error)
    """Raised in an AGV's process after the repair when its task went back to the queue.

    It unwinds the task's driving, whoever drives it, up to the AGV's main loop,
    which parks it.
    """


class FailureClock:
    """When one AGV's next failure falls due, and its repair time.

    Parameters
    ----------
    seed : int
        The run's root seed.
    agv_id : str
    failures : Failures

    Attributes
    ----------
    k : int
        How many failures came before the next one.
    up, repair : float
        T to count until the next failure, and its repair time.
    since : float
        When the previous repair ended (0 at first).
    """

    def __init__(self, seed: int, agv_id: str, failures: Failures) -> None:
        self.seed = seed
        self.agv_id = agv_id
        self.failures = failures
        self.operating = failures.clock == "operating"
        self.k = 0
        self.since = 0.0
        self.worked = 0.0
        self.up, self.repair = failure_draws(seed, agv_id, 0, failures)
        self.repaired_event: simpy.Event | None = None
        self.broken = False

    @property
    def requeue(self) -> bool:
        """Whether a failure hands the AGV's task back to the queue."""
        return self.failures.on_failure == "requeue"

    def count(self, duration: float) -> None:
        """Count ``duration`` T of work (moves, turns, handling) towards the operating clock."""
        self.worked += duration

    def counted(self, now: float) -> float:
        """T counted since the previous repair."""
        return self.worked if self.operating else now - self.since

    def due(self, now: float) -> bool:
        """Whether the next failure has fallen due at ``now``.

        Some time must have been counted: a draw of 0 T does not break an AGV
        again at the instant of its repair.  None is due while it is broken.
        """
        if self.broken:
            return False
        counted = self.counted(now)
        # Sums of move times and ``since + up - now`` timeouts land within rounding of ``up``.
        return counted > 0 and counted >= self.up - TOLERANCE

    def due_at(self) -> float:
        """When the next failure falls due under the ``clock`` clock."""
        return self.since + self.up

    def repaired(self, now: float) -> None:
        """The repair ended at ``now``: draw the next failure."""
        self.k += 1
        self.since = now
        self.worked = 0.0
        self.up, self.repair = failure_draws(self.seed, self.agv_id, self.k, self.failures)


def attach_failures(workshop: Workshop, specs: Sequence[AgvSpec], seed: int) -> None:
    """Give every AGV of ``workshop`` whose spec has ``failures`` its clock (and watcher).

    Under the ``clock`` clock a watcher process breaks the AGV when its failure
    falls due while it is parked.

    Examples
    --------
    >>> from workshop_sim.run.simulation import build_simulation
    >>> from workshop_sim.run.testing import tiny_scenario
    >>> sim = build_simulation(tiny_scenario("...", [("A", (0, 0))], []))
    >>> sim.workshop.agvs[0].failure is None
    True
    """
    for agv, spec in zip(workshop.agvs, specs, strict=True):
        if spec.failures is None:
            continue
        agv.failure = FailureClock(seed, agv.id, spec.failures)
        if not agv.failure.operating:
            workshop.env.process(_watch(agv))


def _watch(agv: Agv) -> Generator[simpy.Event, Any, None]:
    """Wake ``agv`` when a failure falls due while it stands parked (``clock`` clock)."""
    ws = agv.ws
    clock = agv.failure
    assert clock is not None
    while True:
        wait = clock.due_at() - ws.now
        if not clock.broken and wait > TOLERANCE:
            yield ws.env.timeout(wait)
            continue
        if clock.due(ws.now) and agv.idle and len(agv.held) == 1:
            agv.wake.succeed(BreakdownDue())
        # It breaks now or at its next cell boundary (or is broken): look again once repaired.
        clock.repaired_event = ws.env.event()
        yield clock.repaired_event


def begin(agv: Agv) -> TaskSpec | None:
    """``agv`` breaks down on its cell now; the task it hands back to the queue, if any.

    Logs ``breakdown`` (and ``requeued``), makes it ``broken`` and tells a
    motion controller.
    """
    ws = agv.ws
    clock = agv.failure
    assert clock is not None
    # Passing its cell at speed, it stops unforeseen (an emergency stop): it brakes there.
    agv.halt()
    clock.broken = True
    ws.log(agv.id, agv.task_id, "breakdown", format_detail(at=agv.cell))
    agv.broken_from = agv.state
    agv.become(AgvState.BROKEN, "breakdown")
    ws.broken[agv.id] = agv.cell
    if agv.energy is not None:
        agv.energy.switch_off(ws.now)  # a broken AGV drains nothing
    task = None
    # A trip to a charger is no job to hand back, nor a loaded job: they go on after the repair.
    if (
        clock.requeue
        and agv.task is not None
        and not agv.carrying
        and not is_charge_task(agv.task.id)
    ):
        task = agv.task
        ws.log(agv.id, task.id, "requeued", format_detail(task=task.id))
        agv.task = None
        if agv.energy is not None:
            agv.energy.loaded = False
    policy = ws.policy
    if isinstance(policy, MotionController):
        policy.on_breakdown(agv)
    if task is not None:
        agv.dispatcher.requeue(task)
    return task


def end(agv: Agv, handed_back: bool) -> None:
    """``agv``'s repair ends now: it takes up what it was doing (or parks, ``handed_back``)."""
    ws = agv.ws
    clock = agv.failure
    assert clock is not None
    ws.log(agv.id, agv.task_id, "repaired", format_detail(at=agv.cell))
    clock.broken = False
    clock.repaired(ws.now)
    del ws.broken[agv.id]
    if agv.energy is not None:
        agv.energy.switch_on(ws.now)
    if clock.repaired_event is not None:
        clock.repaired_event.succeed()
        clock.repaired_event = None
    back = AgvState.PARKED if handed_back else agv.broken_from
    agv.become(back, "repaired")
    policy = ws.policy
    if isinstance(policy, MotionController):
        policy.on_repaired(agv)
    if back is AgvState.PARKED and not handed_back:
        # Broken while parked: it may take a task again (its process parks it on unwinding
        # from a handed-back task, and asks the dispatcher then).
        agv.dispatcher.assign()


def break_down(agv: Agv) -> Generator[simpy.Event, Any, bool]:
    """``agv`` breaks down now and stands its repair time; whether its task was handed back."""
    task = begin(agv)
    yield agv.ws.env.timeout(agv.failure.repair)
    end(agv, task is not None)
    return task is not None
