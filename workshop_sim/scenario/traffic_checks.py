"""The ``lanes:`` and ``zones:`` sections of a scenario, resolved into
:class:`~workshop_sim.core.traffic.TrafficRules` and checked.

Every problem is placed on the key that causes it, as the other checks of
:mod:`workshop_sim.scenario.checks` do: a lane that is not straight or not a
chain of neighbours, a cell given two opposing directions, a zone cell off the
map or blocked, a zone without free cells or with a capacity above them, more
AGVs starting in a zone than its capacity, speed zones with the acceleration
model, and more named cells than :data:`~workshop_sim.core.limits.MAX_RULE_CELLS`.

On a map with one-way cells, :func:`check_reachable` replaces the undirected
reachability check: every destination a job needs from where its AGV can be,
dropoffs an AGV parked there can leave and come back to when another job needs
them, and one strongly connected area for the AGVs and the jobs, without a
one-way exit to a cell with no way back.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from workshop_sim.core import limits
from workshop_sim.core.cell import Cell, format_cell_yaml
from workshop_sim.core.grid import GridMap
from workshop_sim.core.traffic import Direction, TrafficRules, Zone, direction_text
from workshop_sim.scenario.marks import KeyPath, Mark
from workshop_sim.scenario.model import AgvSpec, TaskSpec
from workshop_sim.scenario.schema import LaneDoc, ZoneDoc

if TYPE_CHECKING:
    from workshop_sim.scenario.checks import _Resolution

#: Where a direction of a cell came from: ``map.grid`` or a ``lanes`` item.
_GRID = "map.grid"


def step_of(a: Sequence[int], b: Sequence[int]) -> Direction:
    """The unit direction of the straight run ``a -> b`` (a row, a column or a diagonal).

    Examples
    --------
    >>> step_of((2, 0), (2, 5)), step_of((3, 3), (0, 0))
    ((0, 1), (-1, -1))
    """
    dr, dc = b[0] - a[0], b[1] - a[1]
    return ((dr > 0) - (dr < 0), (dc > 0) - (dc < 0))


def _straight(a: Cell, b: Cell) -> bool:
    dr, dc = abs(b[0] - a[0]), abs(b[1] - a[1])
    return dr == 0 or dc == 0 or dr == dc


class _Lanes:
    """Collects the directions of every cell with where each came from."""

    def __init__(self, run: _Resolution) -> None:
        self.run = run
        assert run.grid is not None
        self.grid = run.grid
        self.directions: dict[Cell, dict[Direction, str]] = {
            cell: dict.fromkeys(dirs, _GRID) for cell, dirs in self.grid.directions.items()
        }
        self.ok = True
        #: Cells the lanes and zones may still name (``limits.MAX_RULE_CELLS``).
        self.budget = limits.MAX_RULE_CELLS

    def spend(self, path: KeyPath, cells: int) -> bool:
        """Count ``cells`` more named cells; False (reported at ``path``) past the limit."""
        self.budget -= cells
        if self.budget >= 0:
            return True
        if self.budget + cells >= 0:  # report the first item past the limit only
            self.run.error(
                path,
                f"the lanes and zones name more than {limits.MAX_RULE_CELLS} cells in all "
                "(a documented limit, see docs/scenarios.md)",
            )
        self.ok = False
        return False

    def add(self, path: KeyPath, cell: Cell, d: Direction, where: str) -> None:
        have = self.directions.setdefault(cell, {})
        against = next((e for e in have if e[0] * d[0] + e[1] * d[1] < 0), None)
        if against is not None:
            self.run.error(
                path,
                f"cell {format_cell_yaml(cell)} gets direction {direction_text(d)} here and "
                f"the opposing {direction_text(against)} from {have[against]}",
            )
            self.ok = False
            return
        have.setdefault(d, where)

    def lane(self, pos: int, lane: LaneDoc) -> None:
        run = self.run
        base = run.item_path("lanes", pos)
        where = f"lanes.{run.present.index('lanes', pos)}"
        forms = [
            name
            for name, given in (
                ("from/to", lane.from_ is not None or lane.to is not None),
                ("path", lane.path is not None),
                ("cells", lane.cells is not None),
            )
            if given
        ]
        if len(forms) != 1:
            found = "none given" if not forms else f"found {' and '.join(forms)}"
            run.error(base, f"give from and to, path, or cells with direction ({found})")
            self.ok = False
            return
        if lane.direction is not None and lane.cells is None:
            run.error((*base, "direction"), "direction goes with cells; from/to and path have one")
            self.ok = False
            return
        if lane.path is not None:
            self._path(base, where, lane.path)
        elif lane.cells is not None:
            self._cells(base, where, lane)
        else:
            self._run(base, where, lane)

    def _resolve(self, path: KeyPath, ref: list[int] | str | None) -> Cell | None:
        cell = self.run.cell(path, ref)
        if cell is None:
            self.ok = False
        return cell

    def _run(self, base: KeyPath, where: str, lane: LaneDoc) -> None:
        if lane.from_ is None or lane.to is None:
            missing = "to" if lane.to is None else "from"
            self.run.error(base, f"a run needs both from and to ({missing} is missing)")
            self.ok = False
            return
        a = self._resolve((*base, "from"), lane.from_)
        b = self._resolve((*base, "to"), lane.to)
        if a is None or b is None:
            return
        if a == b:
            self.run.error((*base, "to"), "a run needs two different cells")
            self.ok = False
            return
        if not _straight(a, b):
            self.run.error(
                (*base, "to"),
                f"from {format_cell_yaml(a)} to {format_cell_yaml(b)} is not a straight "
                "row, column or diagonal",
            )
            self.ok = False
            return
        d = step_of(a, b)
        n = max(abs(b[0] - a[0]), abs(b[1] - a[1]))
        if not self.spend(base, n + 1):
            return
        cells = [(a[0] + k * d[0], a[1] + k * d[1]) for k in range(n + 1)]
        blocked = next((c for c in cells if not self.grid.is_free(c)), None)
        if blocked is not None:
            self.run.error(
                (*base, "to"), f"the run crosses the obstacle {format_cell_yaml(blocked)}"
            )
            self.ok = False
            return
        for cell in cells:
            self.add(base, cell, d, where)

    def _path(self, base: KeyPath, where: str, refs: list[list[int] | str]) -> None:
        if len(refs) < 2:
            self.run.error((*base, "path"), "a path needs at least two cells")
            self.ok = False
            return
        if not self.spend(base, len(refs)):
            return
        cells = [self._resolve((*base, "path", k), ref) for k, ref in enumerate(refs)]
        if None in cells:
            return
        steps: list[Direction] = []
        for k in range(1, len(cells)):
            a, b = cells[k - 1], cells[k]
            assert a is not None and b is not None
            d = (b[0] - a[0], b[1] - a[1])
            diagonal = d[0] and d[1]
            if max(abs(d[0]), abs(d[1])) != 1 or (diagonal and self.grid.connectivity == 4):
                self.run.error(
                    (*base, "path", k),
                    f"cell {format_cell_yaml(b)} is not next to {format_cell_yaml(a)}"
                    + (" on a 4-connected map" if diagonal and max(map(abs, d)) == 1 else ""),
                )
                self.ok = False
                return
            steps.append(d)
        for k, cell in enumerate(cells):
            assert cell is not None
            self.add((*base, "path", k), cell, steps[min(k, len(steps) - 1)], where)

    def _cells(self, base: KeyPath, where: str, lane: LaneDoc) -> None:
        if lane.direction is None:
            self.run.error(base, "cells need a direction ([dr, dc] or an arrow)")
            self.ok = False
            return
        d = (lane.direction[0], lane.direction[1])
        assert lane.cells is not None
        if not self.spend(base, len(lane.cells)):
            return
        for k, ref in enumerate(lane.cells):
            cell = self._resolve((*base, "cells", k), ref)
            if cell is not None:
                self.add((*base, "cells", k), cell, d, where)


def _zone(run: _Resolution, pos: int, doc: ZoneDoc, lanes: _Lanes) -> Zone | None:
    grid = run.grid
    assert grid is not None
    base = run.item_path("zones", pos)
    ok = True
    if (doc.cells is None) == (doc.rect is None):
        found = "found cells and rect" if doc.cells is not None else "none given"
        run.error(base, f"give cells or rect ({found})")
        ok = False
    if doc.capacity is None and doc.speed_limit is None:
        run.error(base, "give capacity, speed_limit or both")
        ok = False
    if doc.speed_limit is not None:
        problem = limits.range_problem(doc.speed_limit, *limits.SPEED_RANGE, "m/T")
        if problem is not None:
            run.error((*base, "speed_limit"), problem)
            ok = False
    if not ok:
        return None
    cells: set[Cell] = set()
    if doc.cells is not None:
        if not lanes.spend(base, len(doc.cells)):
            return None
        for k, ref in enumerate(doc.cells):
            cell = run.cell((*base, "cells", k), ref)
            if cell is None:
                ok = False
            else:
                cells.add(cell)
    else:
        assert doc.rect is not None
        corners = []
        for key, ref in (("from", doc.rect.from_), ("to", doc.rect.to)):
            cell = _on_map(run, (*base, "rect", key), ref)
            if cell is None:
                ok = False
            corners.append(cell)
        if ok:
            (r0, c0), (r1, c1) = corners  # type: ignore[misc]
            if not lanes.spend(base, (abs(r1 - r0) + 1) * (abs(c1 - c0) + 1)):
                return None
            cells = {
                (r, c)
                for r in range(min(r0, r1), max(r0, r1) + 1)
                for c in range(min(c0, c1), max(c0, c1) + 1)
                if grid.is_free((r, c))
            }
    if not ok:
        return None
    if not cells:
        run.error((*base, "rect"), "the zone has no free cell")
        return None
    if doc.capacity is not None and doc.capacity > len(cells):
        run.error(
            (*base, "capacity"),
            f"capacity {doc.capacity} is more than the zone's {len(cells)} free "
            f"cell{'s' if len(cells) > 1 else ''} (one AGV a cell)",
        )
        return None
    return Zone(doc.name, frozenset(cells), doc.capacity, doc.speed_limit)


def _on_map(run: _Resolution, path: KeyPath, ref: list[int] | str) -> Cell | None:
    """A rectangle's corner: on the map (it may be an obstacle) or a station."""
    if isinstance(ref, str):
        return run.cell(path, ref)
    cell = (ref[0], ref[1])
    return cell if run.on_map(path, cell) else None


def build_traffic(run: _Resolution, agvs: Sequence[AgvSpec]) -> TrafficRules | None:
    """The traffic rules of the document (the grid's arrows, ``lanes``, ``zones``), or None
    when they have a problem (reported on ``run``).

    On success the resolution's grid takes the directions of the ``lanes``, and its
    ``traffic`` the rules.
    """
    if run.grid is None:
        return None
    doc = run.doc
    lanes = _Lanes(run)
    for pos, lane in enumerate(doc.lanes):
        lanes.lane(pos, lane)
    run.unique("zones", "name", [z.name for z in doc.zones], "zone name")
    zones = []
    starts = {a.start: (k, a.id) for k, a in enumerate(agvs)}
    for pos, zdoc in enumerate(doc.zones):
        zone = _zone(run, pos, zdoc, lanes)
        if zone is None:
            continue
        zones.append(zone)
        _check_starts(run, pos, zone, starts)
        if zone.speed_limit is not None and (
            doc.vehicle.acceleration is not None or doc.vehicle.deceleration is not None
        ):
            run.error(
                run.item_path("zones", pos, "speed_limit"),
                "speed zones with acceleration are not modelled (the motion model has one "
                "cruise speed); leave out vehicle.acceleration and vehicle.deceleration",
            )
            lanes.ok = False
    if not lanes.ok or len(zones) < len(doc.zones):
        return None
    directions = {cell: list(dirs) for cell, dirs in lanes.directions.items() if dirs}
    if doc.lanes:
        run.grid = run.grid.with_directions(directions)
    run.traffic = TrafficRules(directions, tuple(zones))
    return run.traffic


def _check_starts(
    run: _Resolution, pos: int, zone: Zone, starts: dict[Cell, tuple[int, str]]
) -> None:
    """No more AGVs start in ``zone`` than its capacity (``starts``: cell -> (order, AGV id)).

    Looking the zone's cells up, not the AGVs, keeps many zones and many AGVs cheap: the
    cells of all zones are bounded by :data:`~workshop_sim.core.limits.MAX_RULE_CELLS`.
    """
    if zone.capacity is None or not run.fleet_complete():
        return
    inside = [agv for _k, agv in sorted(starts[c] for c in zone.cells if c in starts)]
    if len(inside) > zone.capacity:
        shown = ", ".join(inside[:5]) + (", ..." if len(inside) > 5 else "")
        run.error(
            run.item_path("zones", pos, "capacity"),
            f"{len(inside)} AGVs start inside zone {zone.name!r} ({shown}), "
            f"more than its capacity {zone.capacity}",
        )


def feature_paths(run: _Resolution) -> dict[str, KeyPath]:
    """Where the document switches on each traffic feature it uses (for the policy's refusal)."""
    rules = run.traffic
    if rules is None:
        return {}
    doc = run.doc
    out: dict[str, KeyPath] = {}
    if rules.directions:
        out["lanes"] = run.item_path("lanes", 0) if doc.lanes else ("map", "grid")
    for feature, key in (("capacity-zones", "capacity"), ("speed-zones", "speed_limit")):
        pos = next((k for k, z in enumerate(doc.zones) if getattr(z, key) is not None), None)
        if pos is not None:
            out[feature] = run.item_path("zones", pos, key)
    return out


class DirectedReach:
    """Which free cells reach which under the one-way lanes: strongly connected components,
    and the components reachable from each (computed once per source component, on demand).

    Examples
    --------
    >>> from workshop_sim.core.grid import GridMap
    >>> reach = DirectedReach(GridMap.from_text(">>>", connectivity=4))
    >>> reach.reaches((0, 0), (0, 2)), reach.reaches((0, 2), (0, 0))
    (True, False)
    """

    def __init__(self, grid: GridMap) -> None:
        import numpy as np
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import connected_components

        # Node k is the k-th free cell in row-major order; the moves come as arrays, so
        # that the largest maps are checked without a Python step per cell.
        self._codes = grid.node_codes()
        self._free = np.flatnonzero(self._codes.ravel() >= 0)
        self._cols = grid.cols
        src, dst = grid.arcs()
        n = len(self._free)
        self._matrix = csr_matrix((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(n, n))
        _count, self._labels = connected_components(
            self._matrix, directed=True, connection="strong"
        )
        self._sizes = np.bincount(self._labels)
        self._reached: dict[int, Any] = {}

    def _node(self, cell: Cell) -> int:
        node = int(self._codes[cell[0], cell[1]])
        if node < 0:
            raise KeyError(cell)
        return node

    def closure(self, cell: Cell) -> list[Cell]:
        """Every cell reachable from ``cell`` (itself included), in row-major order."""
        import numpy as np
        from scipy.sparse.csgraph import breadth_first_order

        order = breadth_first_order(self._matrix, self._node(cell), return_predecessors=False)
        rows, cols = np.divmod(self._free[np.sort(order)], self._cols)
        return list(zip(rows.tolist(), cols.tolist(), strict=True))

    def round_trip(self, cell: Cell) -> bool:
        """Whether an AGV at ``cell`` can leave it and come back (its component has more
        cells than ``cell``): otherwise one parked there can never make room.

        Examples
        --------
        >>> from workshop_sim.core.grid import GridMap
        >>> reach = DirectedReach(GridMap.from_text("..#.<\\n...#.\\n.....", connectivity=4))
        >>> reach.round_trip((0, 3)), reach.round_trip((0, 0))
        (False, True)
        """
        return bool(self._sizes[self.component(cell)] > 1)

    def component(self, cell: Cell) -> int:
        """The strongly connected component of ``cell`` (a free cell)."""
        return int(self._labels[self._node(cell)])

    def reaches(self, a: Cell, b: Cell) -> bool:
        """Whether some sequence of legal moves leads from ``a`` to ``b``."""
        return self.reaches_component(a, self.component(b))

    def reaches_component(self, a: Cell, cb: int) -> bool:
        """Whether some sequence of legal moves leads from ``a`` into component ``cb``."""
        ca = self.component(a)
        if ca == cb:
            return True
        reached = self._reached.get(ca)
        if reached is None:
            from scipy.sparse.csgraph import breadth_first_order

            order = breadth_first_order(self._matrix, self._node(a), return_predecessors=False)
            reached = frozenset(self._labels[order].tolist())
            self._reached[ca] = reached
        return cb in reached


#: The words that end a message about a destination the lanes cut off.
_UNDER = "under the one-way lanes"


class _Needs:
    """The destinations the jobs need, checked against a :class:`DirectedReach`."""

    def __init__(self, run: _Resolution, agvs: Sequence[AgvSpec], tasks: Sequence[TaskSpec]):
        assert run.grid is not None
        self.run = run
        self.reach = DirectedReach(run.grid)
        self.agvs = agvs
        self.explicit = {t.id: pos for pos, t in enumerate(run.doc.tasks)}
        self.listed = [t for t in tasks if t.id in self.explicit]

    def key_of(self, task: TaskSpec, k: int) -> tuple[KeyPath, str]:
        """The key and the name of the ``k``-th visit of a listed job."""
        pos = self.explicit[task.id]
        if k == 0 and task.pickup is not None:
            return self.run.item_path("tasks", pos, "pickup"), "pickup"
        if k == len(task.visits) - 1:
            return self.run.item_path("tasks", pos, "dropoff"), "dropoff"
        stop = k - (task.pickup is not None)
        return self.run.item_path("tasks", pos, "stops", stop), f"stop {stop}"

    def start_path(self, k: int) -> KeyPath:
        """Where the ``k``-th AGV's start is written."""
        doc = self.run.doc
        if doc.agvs is not None:
            return self.run.item_path("agvs", k, "start")
        if doc.fleet is not None and doc.fleet.homes is not None:
            return ("fleet", "homes", k)
        return ("fleet",)

    def starts(self) -> None:
        """From every AGV's start, the first cell of every job it may take (all but those
        fixed to another AGV) and every first choice of the generated jobs; one message per
        AGV.  Any AGV may be given any such job, and the dispatcher does not ask whether it
        can get there."""
        reach = self.reach
        wanted: dict[int, list[tuple[str | None, str]]] = {}
        for t in self.listed:
            what = self.key_of(t, 0)[1]
            text = f"the {what} {format_cell_yaml(t.visits[0])} of job {t.id}"
            wanted.setdefault(reach.component(t.visits[0]), []).append((t.agv, text))
        for _path, cell, what in self.generated_firsts():
            text = f"the {what} {format_cell_yaml(cell)}"
            wanted.setdefault(reach.component(cell), []).append((None, text))
        cut_off: dict[int, list[int]] = {}
        for k, agv in enumerate(self.agvs):
            here = reach.component(agv.start)
            if here not in cut_off:
                cut_off[here] = [c for c in wanted if not reach.reaches_component(agv.start, c)]
            text = next(
                (
                    text
                    for c in cut_off[here]
                    for fixed, text in wanted[c]
                    if fixed is None or fixed == agv.id
                ),
                None,
            )
            if text is not None:
                self.run.error(
                    self.start_path(k),
                    f"from {agv.id}'s start {format_cell_yaml(agv.start)} {text} cannot be "
                    f"reached {_UNDER}",
                )

    def within(self, task: TaskSpec) -> None:
        """Each further cell of the job from the one before."""
        visits = task.visits
        for k in range(1, len(visits)):
            if not self.reach.reaches(visits[k - 1], visits[k]):
                path, what = self.key_of(task, k - 1)
                self.run.error(
                    path,
                    f"from the {what} {format_cell_yaml(visits[k - 1])} the "
                    f"{self.key_of(task, k)[1]} {format_cell_yaml(visits[k])} cannot be "
                    f"reached {_UNDER}",
                )
                return

    def shared_dropoffs(self) -> None:
        """A dropoff that another job also needs must let the AGV parked there after its job
        make room: it must be able to leave the cell and come back."""
        visited: dict[Cell, list[TaskSpec]] = {}
        for t in self.listed:
            for cell in dict.fromkeys(t.visits):
                visited.setdefault(cell, []).append(t)
        for t in self.listed:
            last = t.visits[-1]
            other = next((o for o in visited[last] if o is not t), None)
            if other is not None and not self.reach.round_trip(last):
                path, _what = self.key_of(t, len(t.visits) - 1)
                self.run.error(
                    path,
                    f"an AGV parked at the dropoff {format_cell_yaml(last)} after job {t.id} "
                    f"can never leave it and come back {_UNDER}, and job {other.id} needs the "
                    "cell too",
                )

    def one_area(self) -> None:
        """The AGVs' starts and the jobs' cells lie in one strongly connected area, and no
        move leads out of it to a cell without a way back (where an AGV that moved aside
        or backed off would be lost).  Only asked when the checks of single destinations
        found nothing, so that one cause gives one message."""
        if not self.listed and self.run.doc.generated_tasks is None:
            return  # without jobs no AGV moves
        reach = self.reach
        needed: list[tuple[KeyPath, Cell, str]] = [
            (self.start_path(k), a.start, f"{a.id}'s start") for k, a in enumerate(self.agvs)
        ]
        for t in self.listed:
            for k, cell in enumerate(t.visits):
                path, what = self.key_of(t, k)
                needed.append((path, cell, f"the {what} of job {t.id}"))
        pickups, dropoffs = self.generated_choices()
        needed += [(p, c, "a pickup choice") for p, c in pickups]
        needed += [(p, c, "a dropoff choice") for p, c in dropoffs]
        if not needed:
            return
        counts: dict[int, int] = {}
        for _p, cell, _w in needed:
            counts[reach.component(cell)] = counts.get(reach.component(cell), 0) + 1
        area = max(counts, key=lambda c: counts[c])  # the first of the largest on a tie
        anchor = next((c, w) for _p, c, w in needed if reach.component(c) == area)
        for path, cell, what in needed:
            if reach.component(cell) == area:
                continue
            if not reach.reaches_component(cell, area):
                self.run.error(
                    path,
                    f"from {what} {format_cell_yaml(cell)} no way leads back to "
                    f"{anchor[1]} {format_cell_yaml(anchor[0])} {_UNDER}",
                )
            else:
                self.run.error(
                    path,
                    f"{what} {format_cell_yaml(cell)} cannot be reached from "
                    f"{anchor[1]} {format_cell_yaml(anchor[0])} {_UNDER}",
                )
            return
        trap = next((c for c in reach.closure(anchor[0]) if reach.component(c) != area), None)
        if trap is not None:
            message = (
                f"cell {format_cell_yaml(trap)} can be entered from the AGVs' area but no way "
                f"leads back from it {_UNDER}; an AGV that moved aside into it would be lost"
            )
            mark = grid_cell_mark(self.run, trap)
            if mark is not None:
                self.run.problems.append(mark.diagnostic(("map", "grid"), message))
            else:
                self.run.error(("lanes",) if self.run.doc.lanes else ("map",), message)

    def chains(self) -> None:
        """From each job's dropoff (where its AGV parks) every other job's first cell that
        the same AGV may take next; one message per job.  Jobs are grouped by the strongly
        connected component of their first cell, so a layout whose job cells share one
        component costs one look-up per job."""
        if len(self.listed) < 2:
            return
        reach = self.reach
        by_component: dict[int, list[TaskSpec]] = {}
        for t in self.listed:
            by_component.setdefault(reach.component(t.visits[0]), []).append(t)
        cut_off: dict[int, list[int]] = {}
        for task in self.listed:
            last = task.visits[-1]
            here = reach.component(last)
            if here not in cut_off:
                cut_off[here] = [c for c in by_component if not reach.reaches_component(last, c)]
            other = next(
                (
                    o
                    for c in cut_off[here]
                    for o in by_component[c]
                    if o is not task and (task.agv is None or o.agv in (None, task.agv))
                ),
                None,
            )
            if other is not None:
                path, _what = self.key_of(task, len(task.visits) - 1)
                self.run.error(
                    path,
                    f"from the dropoff {format_cell_yaml(last)}, where its AGV parks, the "
                    f"{self.key_of(other, 0)[1]} {format_cell_yaml(other.visits[0])} of job "
                    f"{other.id} cannot be reached {_UNDER}",
                )

    def generated_choices(self) -> tuple[list[tuple[KeyPath, Cell]], list[tuple[KeyPath, Cell]]]:
        """The generated jobs' pickup and dropoff choices that are free cells, with their keys."""
        g = self.run.doc.generated_tasks
        if g is None:
            return [], []
        quiet = self.run._quiet_cell
        out = []
        for key, refs in (("from", g.from_ or []), ("to", g.to)):
            found = [(("generated_tasks", key, k), quiet(r)) for k, r in enumerate(refs)]
            out.append([(p, c) for p, c in found if c is not None])
        return out[0], out[1]

    def generated_firsts(self) -> list[tuple[KeyPath, Cell, str]]:
        """The cells a generated job starts at: its pickup choices, or its dropoff choices."""
        g = self.run.doc.generated_tasks
        pickups, dropoffs = self.generated_choices()
        if g is not None and g.from_:
            return [(p, c, "pickup choice") for p, c in pickups]
        return [(p, c, "dropoff choice") for p, c in dropoffs]

    def generated(self) -> None:
        """The generated jobs' choices: each dropoff choice from each pickup choice, and each
        first choice from each dropoff choice (where the AGV of the job before parks)."""
        if self.run.doc.generated_tasks is None:
            return
        pickups, dropoffs = self.generated_choices()
        firsts = [(p, c) for p, c, _what in self.generated_firsts()]
        what = self.generated_firsts()[0][2] if firsts else ""
        if g_count(self.run.doc.generated_tasks) > 1:
            for path, cell in dropoffs:
                if not self.reach.round_trip(cell):
                    self.run.error(
                        path,
                        f"an AGV parked at the dropoff choice {format_cell_yaml(cell)} can never "
                        f"leave it and come back {_UNDER}, and later jobs may need the cell",
                    )
        pairs = [(pickups, dropoffs, "dropoff choice")] if pickups else []
        pairs.append((dropoffs, firsts, what))
        for sources, targets, target_what in pairs:
            for path, cell in sources:
                bad = next((t for _p, t in targets if not self.reach.reaches(cell, t)), None)
                if bad is not None:
                    self.run.error(
                        path,
                        f"from {format_cell_yaml(cell)} the {target_what} "
                        f"{format_cell_yaml(bad)} cannot be reached {_UNDER}",
                    )


def grid_cell_mark(run: _Resolution, cell: Cell) -> Mark | None:
    """Where ``cell`` is written in a literal ``map.grid`` block, or None (no grid text, or
    no row marks)."""
    path: KeyPath = ("map", "grid")
    first_row = run.marked.first_row.get(path)
    text = run.doc.map.grid
    if first_row is None or text is None:
        return None
    rows = [(i, line) for i, line in enumerate(text.split("\n")) if line.strip()]
    if not 0 <= cell[0] < len(rows):
        return None
    i, _line = rows[cell[0]]
    source = run.marked.source_line(first_row + i)
    indent = len(source) - len(source.lstrip()) if source is not None else 0
    return Mark(run.marked.value_mark(path).file, first_row + i, indent + 1 + cell[1])


def g_count(g: Any) -> float:
    """How many jobs ``generated_tasks`` may make (``inf`` for a horizon)."""
    return math.inf if g.count is None else g.count


def check_reachable(run: _Resolution, agvs: Sequence[AgvSpec], tasks: Sequence[TaskSpec]) -> None:
    """Every destination a job needs can be reached under the one-way lanes from where the
    AGV doing it can be: the job's first cell from every AGV start (its own AGV's, if fixed),
    each further cell of the job from the one before, every other job's first cell from its
    dropoff (where its AGV parks; not needed when it is the only job), and the same over the
    ``from``/``to`` choices of generated jobs.

    Each problem is placed on the cell *from* which the destination cannot be reached, and
    names the destination.
    """
    before = len(run.problems)
    needs = _Needs(run, agvs, tasks)
    needs.starts()
    for task in needs.listed:
        needs.within(task)
    needs.shared_dropoffs()
    needs.chains()
    needs.generated()
    if len(run.problems) == before:
        needs.one_area()
