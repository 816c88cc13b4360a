"""Policy ``pibt``: a traffic controller that moves every AGV one cell per tick by PIBT.

Lifelong PIBT (:mod:`workshop_sim.policies.pibt.planner`) in the SimPy workshop.  Every tick
(one cell at the AGVs' common speed, ``cell_size / speed`` T) the controller
takes one PIBT step for the whole fleet: an AGV on a leg heads for the leg's
end, a parked AGV for the cell it parked in (so it can be pushed aside and
comes back).  Moves follow the workshop's occupancy rule (no following: a
cell is entered only when it was vacant at the start of the tick), so the
cell resources are always free when requested and nobody ever waits.

Under a vehicle model, turning and handling are actions that take whole ticks, as
rotations are in the League of Robot Runners.  With ``turn_time`` > 0 an AGV has a
heading, and a move in a new direction becomes a turn on the spot
(:meth:`~workshop_sim.sim.policy.ControlledAgv.turn_to`, its events lasting exactly
``turn_time`` per 90 degrees); an AGV loads and unloads for its seeded draw
(:meth:`~workshop_sim.sim.policy.ControlledAgv.handle`) on arrival.  While it turns
or handles, PIBT holds it on its cell (nobody enters or pushes it); it takes
part again at the first tick at or after the activity ends, so an activity of
``d`` T takes ``ceil(d / tick)`` ticks, and with ``turn_time`` equal to the tick a
90-degree turn is one tick, the League's rule.  Acceleration is not modelled:
every move takes one tick.

On a map with one-way cells (:mod:`workshop_sim.core.traffic`) every move, and every
push, goes to a successor of the directed road network, and the distance tables
that guide PIBT are measured along the lanes.  A move that a speed zone slows
takes whole ticks too: ``ceil(v / limit)`` of them (its time ``cell_size / limit``
rounded up to the tick), during which the AGV holds both cells and nobody
enters or pushes it; PIBT's distance tables count ticks, so AGVs keep out of
slow zones unless going round takes longer.

A broken-down AGV (:mod:`workshop_sim.sim.breakdown`) is a fixed obstacle: PIBT holds
it on its cell until it is repaired, as it holds a turning one.  A failure that falls
due while it moves takes effect when the tick's move arrives, one that falls due in a
turn when the turn ends.  When its task goes back to the queue, it parks where it
broke down once repaired.

With batteries (:mod:`workshop_sim.sim.charging`) a trip to a charger or its queue is a
leg.  A charging AGV is held on the charger, a fixed obstacle as a broken one is; one
waiting for the charger is gone round as one where a way round exists, else pushed aside,
and it waits on where it was pushed to.  An AGV on a job whose pushes and detours have eaten
half the reserve hands the job back after its move and goes to charge, by the reactive core's
rule (:meth:`~workshop_sim.sim.charging.Charging.low_on_the_way`).
Each leg of a job then logs a ``planned`` event (its ``reason`` and ``to``), from which
``check`` knows the loaded legs.

PIBT's distance tables ignore other AGVs.  An AGV one of whose shortest ways runs
through a fixed obstacle is led by a table of the map without the fixed obstacles'
cells, when that leaves it a way; otherwise it waits behind them.  An AGV arriving
where a parked AGV it pushed aside wants to be takes the cell: the pushed one parks
where it stands, so that the two do not push each other off the cell for ever.

Only 4-connected maps with one speed for all AGVs qualify; anything else is
refused before the run starts, as are capacity zones (the registry's
``features``).
"""

from __future__ import annotations

import math
from collections.abc import Generator
from typing import TYPE_CHECKING, Any

import numpy as np
import simpy

from workshop_sim.core.cell import Cell
from workshop_sim.core.errors import UserError
from workshop_sim.core.trace import format_detail
from workshop_sim.policies.pibt.options import PibtOptions
from workshop_sim.policies.pibt.planner import FAR, Pibt, workshop_problem
from workshop_sim.sim import breakdown
from workshop_sim.sim.breakdown import TaskHandedBack
from workshop_sim.sim.policy import ControlledAgv, MotionController
from workshop_sim.sim.tasks import leg_reason

if TYPE_CHECKING:
    from workshop_sim.scenario.model import Scenario, TaskSpec
    from workshop_sim.sim.workshop import Workshop


def scenario_problems(scenario: Scenario) -> list[tuple[tuple[str, ...], str]]:
    """Why the ``pibt`` policy cannot serve ``scenario`` (its registry entry's check).

    Examples
    --------
    >>> from workshop_sim.run.testing import tiny_scenario
    >>> scenario_problems(tiny_scenario("...", [("A", (0, 0))], []))
    [(('coordination', 'policy'), 'pibt needs a 4-connected map (unit-time steps); set map.connectivity: 4')]
    """  # noqa: E501
    problem = workshop_problem(scenario.grid.connectivity, [a.speed for a in scenario.agvs])
    return [] if problem is None else [(("coordination", "policy"), problem)]


def slow_moves(graph: Any, speed: float) -> dict[tuple[Cell, Cell], int]:
    """The moves of ``graph`` that a speed zone slows below ``speed``, each with its ticks:
    ``ceil(speed / limit)``, its time rounded up to whole ticks of ``cell_size / speed``.

    Examples
    --------
    >>> import networkx as nx
    >>> g = nx.path_graph([(0, 0), (0, 1), (0, 2)])
    >>> g.edges[(0, 1), (0, 2)]["speed_limit"] = 0.3
    >>> slow_moves(g, 1.0)
    {((0, 1), (0, 2)): 4, ((0, 2), (0, 1)): 4}
    """
    out = {}
    for a, b, data in graph.edges(data=True):
        limit = data.get("speed_limit")
        if limit is not None and limit < speed:
            # A ratio a rounding error above a whole number is that number.
            ticks = max(2, math.ceil(speed / limit - 1e-9))
            out[a, b] = out[b, a] = ticks
    return out


class EndOfInstant(simpy.Event):
    """An event that fires after every ordinary event of the current instant.

    SimPy processes events of equal time by priority (``NORMAL`` is 1, and
    ``succeed`` and ``timeout`` use it); this one is scheduled with priority
    2, so it comes after those, even ones scheduled later at the same time.
    """

    def __init__(self, env: simpy.Environment) -> None:
        super().__init__(env)
        self._ok = True
        self._value = None
        env.schedule(self, priority=2)


class StartOfInstant(simpy.Event):
    """An event ``delay`` T from now that fires before every ordinary event of that instant.

    It is scheduled with SimPy's ``URGENT`` priority (0), so the fleet's moves of
    a tick have arrived before anything else at the tick's end happens (a job
    released then is assigned from where the AGVs are).
    """

    def __init__(self, env: simpy.Environment, delay: float) -> None:
        super().__init__(env)
        self._ok = True
        self._value = None
        env.schedule(self, priority=0, delay=delay)


class PibtTraffic(MotionController):
    """The ``pibt`` policy: the controller owns all motion; AGVs only say where to go.

    Examples
    --------
    >>> from workshop_sim.run.simulation import simulate
    >>> from workshop_sim.run.testing import move_lines, tiny_scenario
    >>> s = tiny_scenario("...\\n#.#", [("A", (0, 0)), ("B", (0, 1))],
    ...                   [dict(id="J", dropoff=(0, 2), agv="A")], connectivity=4)
    >>> move_lines(simulate(s, policy=PibtTraffic()))
    ['B 0,1->1,1 0-1', 'A 0,0->0,1 1-2', 'A 0,1->0,2 2-3']
    """

    name = "pibt"

    def __init__(self, options: PibtOptions | None = None) -> None:
        self.options = PibtOptions() if options is None else options

    def start(self, workshop: Workshop, seed: int) -> None:
        grid = workshop.grid
        problem = workshop_problem(grid.connectivity, [a.speed for a in workshop.agvs])
        if problem:
            raise UserError(f"coordination.policy: {problem}")
        speeds = {a.speed for a in workshop.agvs}
        speed = speeds.pop() if speeds else 1.0
        self.ws = workshop
        self.tick = grid.cell_size / speed
        cells = [a.cell for a in workshop.agvs]
        headings = [a.heading for a in workshop.agvs] if workshop.vehicle.turning else None
        slow = slow_moves(workshop.graph, speed)
        self.pibt = Pibt(
            grid,
            cells,
            cells,
            following=False,
            seed=seed,
            headings=headings,
            slow=slow,
            highways=self.options.highways,
        )
        #: The moves under way: AGV index -> (the AGV, its cell to be, the cell's request,
        #: departure time, ticks left).
        self._landing: dict[int, tuple[ControlledAgv, Cell, simpy.Event, float, int]] = {}
        self._arrival: dict[int, simpy.Event] = {}
        # Held on their cells: AGVs turning, and AGVs at a leg's end until their next leg.
        self._turning: set[int] = set()
        self._standing: set[int] = set()
        # Broken down: held on their cells until repaired.
        self._broken: set[int] = set()
        # Charging: held on the charger until charged.
        self._charging: set[int] = set()
        # Waiting for a charger: parked where they stand, not held.
        self._waiting: set[int] = set()
        #: Where AGVs stand for long (broken, charging), and the tables to goals round them.
        self._fixed: frozenset[Cell] = frozenset()
        self._round: dict[Cell, np.ndarray] = {}
        #: Per AGV led round the cells held for long or not: (those cells, its goal, its steps
        #: left) when last decided.
        self._led: dict[int, tuple[frozenset[Cell], Cell, int]] = {}
        workshop.env.process(self._run())

    def serve(self, agv: ControlledAgv, task: TaskSpec) -> Generator[simpy.Event, Any, None]:
        """The core's pickup and dropoff legs, each driven by :meth:`drive`.

        The AGV loads and unloads (if it has handling) standing, held, between them.
        """
        visits = [tuple(v) for v in task.visits]
        done = 0  # the visits before this one were reached

        def drive(agv: ControlledAgv, goal: Cell) -> Generator[simpy.Event, Any, None]:
            nonlocal done
            # A visit where the AGV already stands is no leg: the next one to ``goal`` is.
            leg = visits.index(tuple(goal), done)
            done = leg + 1
            if self.ws.charging is not None:
                # The energy check reads the loaded legs from these (docs/energy.md).
                self.ws.log(
                    agv.id, task.id, "planned", format_detail(reason=leg_reason(task, leg), to=goal)
                )
            yield from self.drive(agv, goal)

        try:
            yield from agv.serve(task, drive if self.ws.charging is not None else self.drive)
        finally:
            self._standing.discard(agv.index)

    def drive(self, agv: ControlledAgv, goal: Cell) -> Generator[simpy.Event, Any, None]:
        """One leg: ``goal`` becomes the AGV's PIBT goal; returns once the fleet got it there.

        The AGV then stands held on ``goal`` until its next leg or the end of its task.
        """
        self._standing.discard(agv.index)
        self.pibt.set_goal(agv.index, goal)
        arrived = self._arrival[agv.index] = self.ws.env.event()
        handed_back = yield arrived
        if handed_back:
            # Its task went back to the queue: broken down on the way and repaired, or low
            # on charge.
            raise TaskHandedBack
        self._standing.add(agv.index)

    def _arrive(self, i: int) -> None:
        """Tell AGV ``i``'s leg it is done if it stands at its goal and is not turning."""
        agv = self.ws.agvs[i]
        arrived = self._arrival.get(i)
        if (
            arrived is not None
            and agv.cell == agv.goal
            and i not in self._turning
            and i not in self._broken
        ):
            del self._arrival[i]
            # Parked again, it keeps the cell it arrived at as its goal.
            self._give_up_goal_of(i)
            arrived.succeed()

    def _give_up_goal_of(self, i: int) -> None:
        """Make every parked AGV that wants the cell AGV ``i`` arrived at park where it stands.

        It was pushed off the cell on ``i``'s way there; were both to keep the cell as
        their goal, they would push each other off it and back for ever.
        """
        goals = self.pibt.goals
        agvs = self.ws.agvs
        for j in np.flatnonzero(goals == goals[i]).tolist():
            if j != i and j not in self._arrival:
                self.pibt.set_goal(j, agvs[j].cell)

    def _turn(self, agv: ControlledAgv, heading: int) -> Generator[simpy.Event, Any, None]:
        """AGV turns to ``heading`` on the spot, held; its leg may end once it has."""
        yield from agv.turn_to(heading)
        self._turning.discard(agv.index)
        self._break_if_due(agv)
        self._arrive(agv.index)

    # -- trips and holds (batteries) ------------------------------------------------------
    def drive_to(self, agv: ControlledAgv, goal: Cell) -> Generator[simpy.Event, Any, None]:
        """A trip to ``goal`` that is no task (a charger, its queue): one leg, then held there."""
        if agv.cell != goal:
            yield from self.drive(agv, goal)

    def hold(self, agv: ControlledAgv) -> None:
        """Hold a charging ``agv`` on its charger, a fixed obstacle, until it is charged."""
        self._charging.add(agv.index)

    def stand_by(
        self, agv: ControlledAgv, granted: simpy.Event
    ) -> Generator[simpy.Event, Any, None]:
        """``agv`` waits for a charger parked where it stands, not held.

        The others are led round it as round a fixed obstacle where a way round
        exists; where none does, PIBT pushes it aside (off the way to the charger
        it waits for, say), and it waits on where it was pushed to: coming back
        each time, a waiter on a busy aisle would drive its battery empty.
        """
        self.release(agv)
        self._waiting.add(agv.index)
        try:
            yield granted
        finally:
            self._waiting.discard(agv.index)

    def release(self, agv: ControlledAgv) -> None:
        """Let ``agv`` be pushed again; parked, it keeps its cell as its goal."""
        self._charging.discard(agv.index)
        self._standing.discard(agv.index)  # held at the end of its trip
        self.pibt.set_goal(agv.index, agv.cell)

    def _hand_back_if_low(self, agv: ControlledAgv) -> None:
        """After a move on a job: hand the job back and go to charge if pushes and detours
        have eaten half the reserve (:meth:`~workshop_sim.sim.charging.Charging.low_on_the_way`).

        PIBT's ways are longer than the shortest ones that the dispatcher counts, and
        nothing is booked, so it is watched move by move, as the reactive core does.
        """
        charging = self.ws.charging
        arrived = self._arrival.get(agv.index)
        if charging is None or arrived is None or not charging.low_on_the_way(agv):
            return
        charging.hand_back(agv)
        del self._arrival[agv.index]
        self.pibt.set_goal(agv.index, agv.cell)
        arrived.succeed(True)

    # -- breakdowns --------------------------------------------------------------------
    def on_breakdown(self, agv: ControlledAgv) -> None:
        """Hold ``agv`` on its cell, a fixed obstacle, until it is repaired."""
        self._broken.add(agv.index)

    def on_repaired(self, agv: ControlledAgv) -> None:
        """Let ``agv`` move again (parked, it keeps its cell as its goal)."""
        self._broken.discard(agv.index)
        if agv.task is None and agv.index not in self._arrival:
            self.pibt.set_goal(agv.index, agv.cell)

    def _break_if_due(self, agv: ControlledAgv) -> None:
        """After a move or a turn the controller timed: break ``agv`` down if a failure is due."""
        if agv.failure is not None and agv.failure.due(self.ws.now):
            self.ws.env.process(self._repair(agv, breakdown.begin(agv)))

    def _repair(
        self, agv: ControlledAgv, handed_back: TaskSpec | None
    ) -> Generator[simpy.Event, Any, None]:
        """``agv`` stands its repair, then takes up its leg (or gives it up, ``handed_back``)."""
        yield self.ws.env.timeout(agv.failure.repair)
        breakdown.end(agv, handed_back is not None)
        arrived = self._arrival.get(agv.index)
        if handed_back is not None and arrived is not None:
            del self._arrival[agv.index]
            self.pibt.set_goal(agv.index, agv.cell)
            arrived.succeed(True)
        else:
            self._arrive(agv.index)

    # -- fixed obstacles ------------------------------------------------------------------
    def _lead_round_fixed(self) -> None:
        """Lead every AGV whose way runs through a cell held for long (a broken or a
        charging AGV's) round it, when there is a way round.

        The distance tables ignore other AGVs, so without this an AGV would wait
        behind the obstacle, its next cell being the obstacle's, until the
        obstacle moves.  An AGV is led round only when a fixed cell lies on one of
        its shortest ways (its steps to the cell and the cell's to its goal make its
        own): the others keep their goal's shared table.  The decision stands while
        the AGV gets nearer its goal and the fixed cells stay.
        """
        agvs, pibt = self.ws.agvs, self.pibt
        fixed = frozenset(agvs[i].cell for i in self._broken | self._charging | self._waiting)
        if fixed != self._fixed:
            self._fixed, self._round = fixed, {}
        if not fixed and not self._led:
            return
        config, goals, cells = pibt.config, pibt.goals, pibt.distances.cells
        for i in range(len(agvs)):
            if i in self._broken or i in self._charging:
                continue
            if i in self._waiting:
                pibt.set_goal(i, agvs[i].cell)  # it waits on where it was pushed to
                continue
            if config[i] == goals[i]:
                self._led.pop(i, None)  # decided afresh once pushed off it
                continue
            goal = cells[goals[i]]
            led = self._led.get(i)
            if led is not None and led[:2] == (fixed, goal) and pibt.distance(i) < led[2]:
                continue
            pibt.set_goal(i, goal)  # its goal's own table
            if self._on_way(config[i], goal):
                table = self._round.get(goal)
                if table is None:
                    table = self._round[goal] = pibt.table(goal, fixed - {goal})
                if table[config[i]] != FAR:  # else it waits for the way through
                    pibt.guide(i, table)
            if fixed:
                self._led[i] = (fixed, goal, pibt.distance(i))
            else:
                self._led.pop(i, None)

    def _on_way(self, u: int, goal: Cell) -> bool:
        """Whether a fixed cell (but ``goal``) lies on a shortest way from node ``u`` to it."""
        pibt = self.pibt
        own = pibt.table(goal)
        here = int(own[u])
        if here == FAR:
            return False
        index = pibt.distances.index
        return any(
            c != goal and int(pibt.table(c)[u]) + int(own[index[c]]) == here for c in self._fixed
        )

    def _run(self) -> Generator[simpy.Event, Any, None]:
        env, agvs = self.ws.env, self.ws.agvs
        while True:
            # Step only once the instant's assignments have set their goals.
            yield EndOfInstant(env)
            self._lead_round_fixed()
            held = self._turning | self._standing | self._broken | self._charging
            there = self.pibt.step(sorted(held))
            for i, _, heading in self.pibt.turned:
                self._turning.add(i)
                env.process(self._turn(agvs[i], heading))
            landing = self._landing
            for i, ticks in self.pibt.started:
                agv, cell = agvs[i], there[i]
                landing[i] = (agv, cell, agv.request_vacant(cell), agv.depart(cell), ticks)
            yield StartOfInstant(env, self.tick)
            for i, (agv, cell, req, t_depart, ticks) in list(landing.items()):
                if ticks > 1:
                    landing[i] = (agv, cell, req, t_depart, ticks - 1)
                else:
                    del landing[i]
                    agv.arrive(cell, req, t_depart)
                    self._break_if_due(agv)
                    self._hand_back_if_low(agv)
            for i in list(self._arrival):
                self._arrive(i)
