"""Semantic checks of a scenario document, in one pass that also resolves it.

After the schema (:mod:`workshop_sim.scenario.schema`) has checked types and
keys, :func:`resolve` builds the map, resolves station names to cells, expands
a ``fleet`` and generated tasks, and checks everything that needs more than one
value at a time: cells on the map and free, duplicate ids and station names, a
task for an unknown AGV, reachability of pickups and dropoffs from the AGV
starts, and the planner and policy names.  Every problem becomes a
:class:`~workshop_sim.core.errors.Diagnostic` placed on the offending key; the pass
never stops at the first one.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from workshop_sim.core import limits
from workshop_sim.core.cell import format_cell_yaml
from workshop_sim.core.errors import Diagnostic, UserError
from workshop_sim.core.grid import Cell, GridMap, random_grid
from workshop_sim.core.seeding import derive_rng
from workshop_sim.core.traffic import ARROWS, NO_RULES, TrafficRules
from workshop_sim.io.movingai import BLOCKED_CHARS, FREE_CHARS, MapFormatError, read_map
from workshop_sim.scenario import energy_checks, traffic_checks
from workshop_sim.scenario.generate import MAX_GENERATED, generate_tasks
from workshop_sim.scenario.marks import KeyPath, Mark, MarkedDocument
from workshop_sim.scenario.model import (
    DISPATCH_RULES,
    AgvSpec,
    CoordinationSpec,
    DispatchSpec,
    PlannerSpec,
    Scenario,
    SimulationSpec,
    Station,
    TaskSpec,
)
from workshop_sim.scenario.schema import CellRef, ScenarioDoc
from workshop_sim.vehicle.durations import Duration
from workshop_sim.vehicle.heading import is_diagonal, parse_heading
from workshop_sim.vehicle.model import VehicleModel

#: Characters of an inline ``map.grid``: the MovingAI ones plus ``#`` for blocked.
GRID_FREE = FREE_CHARS
GRID_BLOCKED = BLOCKED_CHARS | {"#"}
#: The arrows of free one-way cells (:mod:`workshop_sim.core.traffic`).
GRID_ARROWS = frozenset(ARROWS)


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """A hint for a misspelt ``word``: the closest choice, or the list of choices.

    Examples
    --------
    >>> did_you_mean("spped", ["id", "start", "speed"])
    "; did you mean 'speed'?"
    >>> did_you_mean("xyz", ["none", "load-balancing"])
    '; choose from: none, load-balancing'
    """
    choices = [str(c) for c in choices]
    close = difflib.get_close_matches(str(word), choices, n=1, cutoff=0.6)
    if close:
        return f"; did you mean {close[0]!r}?"
    if not choices:
        return ""
    shown = ", ".join(choices[:12]) + (", ..." if len(choices) > 12 else "")
    return f"; choose from: {shown}"


def free_components(grid: GridMap) -> np.ndarray:
    """The connected component of every cell (0 for obstacles), by legal moves on ``grid``.

    Without corner cutting a diagonal move needs both orthogonal neighbours
    free, so it connects nothing that orthogonal moves do not: 4-neighbour
    labelling is exact; with corner cutting on an 8-connected grid, 8-neighbour
    labelling is.  Labelling the array is linear and fast on the largest maps,
    where building the networkx graph would take seconds.

    Examples
    --------
    >>> g = GridMap.from_text(".#.\\n#..")
    >>> free_components(g).tolist()
    [[1, 0, 2], [0, 2, 2]]
    """
    from scipy import ndimage

    eight = grid.connectivity == 8 and grid.corner_cutting
    structure = np.ones((3, 3), dtype=bool) if eight else ndimage.generate_binary_structure(2, 1)
    labels, _count = ndimage.label(~grid.blocked, structure=structure)
    return labels


@dataclass
class Present:
    """Which parts of the document passed the schema (for a partial check after schema errors).

    ``items[name]`` lists the original indices of the valid items of list
    section ``name``; ``failed`` names the top-level sections replaced by their
    defaults; ``map_ok`` says whether ``map`` can be built at all and
    ``map_exact`` whether it is built exactly as written (no key was dropped).
    Checks whose answer depends on a missing part are skipped rather than
    reported, so that one mistake gives one message.
    """

    items: dict[str, list[int]] = field(default_factory=dict)
    failed: set[str] = field(default_factory=set)
    map_ok: bool = True
    map_exact: bool = True
    dropped: bool = False

    @property
    def complete(self) -> bool:
        """Whether the whole document passed the schema."""
        return self.map_ok and self.map_exact and not (self.items or self.failed or self.dropped)

    def incomplete(self, section: str) -> bool:
        """Whether some of ``section`` was left out."""
        return section in self.failed or section in self.items

    def index(self, section: str, position: int) -> int:
        kept = self.items.get(section)
        return position if kept is None else kept[position]


class _Resolution:
    """One resolution of a schema-valid document: builds its parts and collects every problem."""

    def __init__(
        self, doc: ScenarioDoc, marked: MarkedDocument, present: Present, base_dir: Path
    ) -> None:
        self.doc = doc
        self.marked = marked
        self.present = present
        self.base_dir = base_dir
        self.problems: list[Diagnostic] = []
        self.grid: GridMap | None = None
        self.stations: dict[str, Station] = {}
        self.agv_ids: list[str] = []
        #: The resolved ``lanes``/``zones`` (None until resolved, or when they have a problem).
        self.traffic: TrafficRules | None = None

    # -- helpers -------------------------------------------------------------
    def error(self, path: KeyPath, message: str, *, on_key: bool = False) -> None:
        self.problems.append(self.marked.at(path, message, on_key=on_key))

    def item_path(self, section: str, position: int, *rest: str | int) -> KeyPath:
        return (section, self.present.index(section, position), *rest)

    def cell(self, path: KeyPath, ref: CellRef | None) -> Cell | None:
        """Resolve a ``[row, col]`` or station name, and check it is a free cell on the map."""
        if ref is None:
            return None
        if isinstance(ref, str):
            station = self.stations.get(ref)
            if station is None:
                # A station declared with a bad cell was reported already.
                declared = {st.name for st in self.doc.stations}
                if ref not in declared and not self.present.incomplete("stations"):
                    self.error(path, f"unknown station {ref!r}" + did_you_mean(ref, self.stations))
                return None
            cell = station.cell
        else:
            cell = (ref[0], ref[1])
        if self.grid is not None and not self._on_free_cell(path, cell):
            return None
        return cell

    def on_map(self, path: KeyPath, cell: Cell) -> bool:
        """Whether ``cell`` lies on the map (reported at ``path`` if not)."""
        grid = self.grid
        assert grid is not None
        if not grid.in_bounds(cell):
            self.error(
                path,
                f"cell {format_cell_yaml(cell)} is off the {grid.rows}x{grid.cols} map "
                f"(rows 0..{grid.rows - 1}, cols 0..{grid.cols - 1})",
            )
            return False
        return True

    def _on_free_cell(self, path: KeyPath, cell: Cell) -> bool:
        grid = self.grid
        assert grid is not None
        if not self.on_map(path, cell):
            return False
        if not grid.is_free(cell):
            self.error(path, f"cell {format_cell_yaml(cell)} is an obstacle")
            return False
        return True

    def fleet_complete(self) -> bool:
        return not (self.present.incomplete("agvs") or self.present.incomplete("fleet"))

    def unique(self, section: str, key: str, values: Sequence[str], what: str) -> None:
        first: dict[str, int] = {}
        for pos, value in enumerate(values):
            if value in first:
                line = self.marked.value_mark(self.item_path(section, first[value], key)).line
                self.error(
                    self.item_path(section, pos, key),
                    f"duplicate {what} {value!r} (first used on line {line})",
                )
            else:
                first[value] = pos

    # -- the map -------------------------------------------------------------
    def build_map(self, keep_free: list[Cell]) -> None:
        m = self.doc.map
        given = [k for k in ("grid", "file", "random") if getattr(m, k) is not None]
        if len(given) != 1:
            detail = "none given" if not given else f"found {' and '.join(given)}"
            self.error(("map",), f"give exactly one of grid, file or random ({detail})")
            return
        kwargs: dict[str, Any] = {
            "cell_size": m.cell_size,
            "connectivity": m.connectivity,
            "corner_cutting": m.corner_cutting,
        }
        if m.grid is not None:
            if self._cells_ok(("map", "grid"), m.grid) and self._grid_text_ok(m.grid):
                self.grid = GridMap.from_text(m.grid, **kwargs)
        elif m.file is not None:
            path = Path(m.file).expanduser()
            if not path.is_absolute():
                path = self.base_dir / path
            if not path.exists():  # read_map says why anything else that is there is refused
                self.error(("map", "file"), f"map file {m.file!r} not found (looked for {path})")
                return
            try:
                self.grid = read_map(path, **kwargs)
            except MapFormatError as exc:
                self.error(("map", "file"), str(exc))
        else:
            r = m.random
            assert r is not None
            if r.rows * r.cols > limits.MAX_CELLS:
                self.error(("map", "random"), self._too_many_cells(r.rows, r.cols))
                return
            seed = self.doc.seed if r.seed is None else r.seed
            keep = [c for c in keep_free if 0 <= c[0] < r.rows and 0 <= c[1] < r.cols]
            self.grid = random_grid(
                r.rows, r.cols, r.obstacle_density, derive_rng(seed, "map"), keep, **kwargs
            )

    @staticmethod
    def _too_many_cells(rows: int, cols: int) -> str:
        return (
            f"a {rows}x{cols} map has {rows * cols} cells; at most {limits.MAX_CELLS} "
            "(a documented limit, see docs/scenarios.md)"
        )

    def _cells_ok(self, path: KeyPath, text: str) -> bool:
        rows = [r.strip() for r in text.split("\n") if r.strip()]
        if rows and len(rows) * max(map(len, rows)) > limits.MAX_CELLS:
            self.error(path, self._too_many_cells(len(rows), max(map(len, rows))))
            return False
        return True

    def _grid_text_ok(self, text: str) -> bool:
        path: KeyPath = ("map", "grid")
        mark = self.marked.value_mark(path)
        first_row = self.marked.first_row.get(path)
        rows: list[tuple[str, Mark]] = []
        for i, line in enumerate(text.split("\n")):
            row = line.strip()
            if not row:
                continue
            if first_row is not None:
                source = self.marked.source_line(first_row + i)
                indent = len(source) - len(source.lstrip()) if source is not None else 0
                where = Mark(mark.file, first_row + i, indent + 1)
            else:
                where = mark
            rows.append((row, where))
        if not rows:
            self.error(path, "the grid has no rows")
            return False
        ok = True
        width = len(rows[0][0])
        for n, (row, where) in enumerate(rows, start=1):
            if len(row) != width:
                self.problems.append(
                    where.diagnostic(
                        path, f"row {n} has {len(row)} cells, expected {width} like row 1"
                    )
                )
                ok = False
            known = GRID_FREE | GRID_BLOCKED | GRID_ARROWS
            bad = [(c, ch) for c, ch in enumerate(row) if ch not in known]
            if bad:
                c, ch = bad[0]
                at = where if first_row is None else Mark(where.file, where.line, where.col + c)
                self.problems.append(
                    at.diagnostic(
                        path,
                        f"unknown cell character {ch!r} in row {n}; "
                        "use '.' for free, '#' or '@' for blocked and '>', '<', '^', 'v' "
                        "for one-way",
                    )
                )
                ok = False
        return ok

    # -- sections ------------------------------------------------------------
    def literal_cells(self) -> list[Cell]:
        """Every cell written as ``[row, col]``; a random map keeps them free."""
        d = self.doc
        refs: list[CellRef | None] = [s.cell for s in d.stations]
        refs += [c for s in d.stations for c in s.queue or ()]
        refs += [a.start for a in d.agvs or ()]
        refs += list((d.fleet.homes or []) if d.fleet else [])
        for t in d.tasks:
            refs += [t.pickup, t.dropoff, *(t.stops or ())]
        if d.generated_tasks is not None:
            refs += list(d.generated_tasks.from_ or []) + list(d.generated_tasks.to)
        return [(r[0], r[1]) for r in refs if isinstance(r, list)]

    def build_stations(self) -> tuple[Station, ...]:
        names = [s.name for s in self.doc.stations]
        self.unique("stations", "name", names, "station name")
        out = []
        for pos, s in enumerate(self.doc.stations):
            path = self.item_path("stations", pos, "cell")
            if isinstance(s.cell, str):
                self.error(path, "a station's cell must be [row, col], not a station name")
                continue
            cell = self.cell(path, s.cell)
            if cell is not None and s.name not in self.stations:
                handling = None if s.handling_time is None else Duration.from_data(s.handling_time)
                station = Station(s.name, cell, s.kind, handling)
                self.stations[s.name] = station
                out.append(station)
        return tuple(out)

    def build_agvs(self) -> tuple[AgvSpec, ...]:
        d = self.doc
        if d.agvs is not None and d.fleet is not None:
            self.error(("fleet",), "give either agvs or fleet, not both", on_key=True)
            return ()
        agvs: list[AgvSpec] = []
        paths: list[KeyPath] = []
        if d.fleet is not None:
            homes: list[tuple[KeyPath, CellRef]]
            if d.fleet.homes is not None:
                homes = [(("fleet", "homes", k), h) for k, h in enumerate(d.fleet.homes)]
            else:
                parking = list(dict.fromkeys(s.name for s in d.stations if s.kind == "parking"))
                homes = [(("fleet",), name) for name in parking]
            parking_known = d.fleet.homes is not None or not self.present.incomplete("stations")
            if len(homes) < d.fleet.count and parking_known:
                where = "homes are given" if d.fleet.homes is not None else "parking stations exist"
                self.error(
                    ("fleet", "count"),
                    f"{d.fleet.count} AGVs need {d.fleet.count} home cells, "
                    f"but only {len(homes)} {where}"
                    + ("" if d.fleet.homes is not None else "; give fleet.homes"),
                )
            self.agv_ids = [f"{d.fleet.prefix}{k + 1}" for k in range(d.fleet.count)]
            for agv_id, (path, ref) in zip(self.agv_ids, homes, strict=False):
                cell = self.cell(path, ref)
                if cell is not None:
                    heading = self.heading(("fleet", "heading"), d.fleet.heading)
                    agvs.append(AgvSpec(agv_id, cell, d.fleet.speed, heading))
                    paths.append(path)
        elif d.agvs is not None:
            self.agv_ids = [a.id for a in d.agvs]
            self.unique("agvs", "id", self.agv_ids, "AGV id")
            if not d.agvs and "agvs" not in self.present.items:
                self.error(("agvs",), "the scenario needs at least one AGV")
            for pos, a in enumerate(d.agvs):
                path = self.item_path("agvs", pos, "start")
                cell = self.cell(path, a.start)
                if cell is not None:
                    heading = self.heading(self.item_path("agvs", pos, "heading"), a.heading)
                    agvs.append(AgvSpec(a.id, cell, a.speed, heading))
                    paths.append(path)
        elif not self.present.failed & {"agvs", "fleet"}:
            self.error((), "no AGVs: give agvs (a list) or fleet (a count and home stations)")
        first: dict[Cell, AgvSpec] = {}
        for agv, path in zip(agvs, paths, strict=True):
            if agv.start in first:
                self.error(
                    path,
                    f"{agv.id} starts on {format_cell_yaml(agv.start)}, "
                    f"where {first[agv.start].id} is",
                )
            else:
                first[agv.start] = agv
        return tuple(a for a in agvs if first.get(a.start) is a)

    def build_tasks(self, agv_ids: Sequence[str]) -> tuple[TaskSpec, ...]:
        tasks = []
        for pos, t in enumerate(self.doc.tasks):
            pickup = self.cell(self.item_path("tasks", pos, "pickup"), t.pickup)
            dropoff = self.cell(self.item_path("tasks", pos, "dropoff"), t.dropoff)
            stops = [
                self.cell(self.item_path("tasks", pos, "stops", k), c)
                for k, c in enumerate(t.stops or ())
            ]
            if t.agv is not None and t.agv not in agv_ids and self.fleet_complete():
                self.error(
                    self.item_path("tasks", pos, "agv"),
                    f"unknown AGV {t.agv!r}" + did_you_mean(t.agv, agv_ids),
                )
            if t.handling is not None and t.handling.pickup is not None and t.pickup is None:
                self.error(
                    self.item_path("tasks", pos, "handling", "pickup"),
                    "a handling time at the pickup, but the job has no pickup",
                )
            whole = None not in stops and (pickup is not None or t.pickup is None)
            if dropoff is not None and whole:
                own = [
                    None if h is None else Duration.from_data(h)
                    for h in ((t.handling.pickup, t.handling.dropoff) if t.handling else ())
                ] or [None, None]
                tasks.append(
                    TaskSpec(
                        t.id, dropoff, pickup, t.priority, t.release, t.agv, *own, tuple(stops)
                    )
                )
        return tuple(tasks)

    def heading(self, path: KeyPath, name: str | None) -> int | None:
        """The heading ``name`` at ``path``, refused when diagonal on a 4-connected map."""
        if name is None:
            return None
        h = parse_heading(name)
        if is_diagonal(h) and self.doc.map.connectivity == 4:
            self.error(path, f"heading {name} is diagonal; the map is 4-connected")
        return h

    def vehicle(self) -> VehicleModel:
        """The ``vehicle`` section, resolved (``inf`` where no acceleration is given)."""
        v = self.doc.vehicle
        return VehicleModel(
            v.turn_time,
            math.inf if v.acceleration is None else v.acceleration,
            math.inf if v.deceleration is None else v.deceleration,
        )

    def check_vehicle(self, vehicle: VehicleModel, agvs: Sequence[AgvSpec]) -> None:
        """Every AGV can follow the motion model on this map's cells, and the policy models
        every part of the vehicle model the scenario uses (its registry entry's ``features``)."""
        from workshop_sim.policies.registry import POLICIES

        d = self.doc
        key = "acceleration" if d.vehicle.acceleration is not None else "deceleration"
        for speed in sorted({a.speed for a in agvs}):
            why = vehicle.cell_problem(speed, d.map.cell_size)
            if why is not None:
                self.error(("vehicle", key), why)
                break
        entry = POLICIES.get(d.coordination.policy)
        if entry is None:
            return
        used: dict[str, KeyPath] = {}
        if vehicle.turning:
            used["turning"] = ("vehicle", "turn_time")
        if vehicle.accelerating:
            used["acceleration"] = ("vehicle", key)
        handled = [
            self.item_path("stations", k, "handling_time")
            for k, s in enumerate(d.stations)
            if s.handling_time is not None
        ] + [
            self.item_path("tasks", k, "handling")
            for k, t in enumerate(d.tasks)
            if t.handling is not None and (t.handling.pickup, t.handling.dropoff) != (None, None)
        ]
        if handled:
            used["handling"] = handled[0]
        used.update(energy_checks.feature_paths(self))
        used.update(traffic_checks.feature_paths(self))
        for feature, path in used.items():
            why = entry.feature_problem(feature)
            if why is not None:
                self.error(path, why)

    def build_generated(self) -> tuple[TaskSpec, ...]:
        g = self.doc.generated_tasks
        if g is None:
            return ()
        base: KeyPath = ("generated_tasks",)
        ok = True
        if (g.count is None) == (g.horizon is None):
            self.error(base, "give exactly one of count or horizon")
            ok = False
        elif g.horizon is not None and g.horizon <= g.start:
            self.error((*base, "horizon"), f"horizon {g.horizon} is not after start {g.start}")
            ok = False
        elif g.horizon is not None and g.rate * (g.horizon - g.start) > MAX_GENERATED:
            expected = g.rate * (g.horizon - g.start)
            self.error(
                (*base, "horizon"),
                f"rate x (horizon - start) means about {expected:.0f} jobs; "
                f"at most {MAX_GENERATED} can be generated",
            )
            ok = False
        prio = g.priority
        if prio.weights is not None:
            if len(prio.weights) != len(prio.values):
                self.error(
                    (*base, "priority", "weights"),
                    f"{len(prio.weights)} weights for {len(prio.values)} values",
                )
                ok = False
            elif sum(prio.weights) <= 0:
                self.error((*base, "priority", "weights"), "the weights must not all be zero")
                ok = False
        pickups = None
        if g.from_ is not None:
            pickups = [self.cell((*base, "from", k), ref) for k, ref in enumerate(g.from_)]
            if not g.from_:
                self.error((*base, "from"), "give at least one pickup choice, or omit from")
        dropoffs = [self.cell((*base, "to", k), ref) for k, ref in enumerate(g.to)]
        cells_ok = None not in dropoffs and (pickups is None or None not in pickups)
        if not (ok and cells_ok and (pickups is None or pickups)):
            return ()
        return generate_tasks(
            self.doc.seed,
            g.rate,
            dropoffs,  # type: ignore[arg-type]
            pickups,  # type: ignore[arg-type]
            count=g.count,
            horizon=g.horizon,
            start=g.start,
            priorities=prio.values,
            weights=prio.weights,
            prefix=g.prefix,
        )

    # -- cross-section checks ------------------------------------------------
    def check_reachable(self, agvs: Sequence[AgvSpec], tasks: Sequence[TaskSpec]) -> None:
        if self.grid is None or not agvs or not self.present.map_exact:
            return
        if not self.fleet_complete():
            return  # an AGV left out by a schema error might be the one that reaches
        if self.grid.directed or self.doc.lanes:
            if self.traffic is not None:  # else the lanes had problems of their own
                traffic_checks.check_reachable(self, agvs, tasks)
            return
        component = free_components(self.grid)
        start_of = {a.id: a.start for a in agvs}
        fleet = {component[a.start] for a in agvs}
        explicit = {t.id: pos for pos, t in enumerate(self.doc.tasks)}

        def where(task: TaskSpec, key: str) -> KeyPath | None:
            pos = explicit.get(task.id)
            return None if pos is None else self.item_path("tasks", pos, key)

        for task in tasks:
            if task.agv is not None and task.agv in start_of:
                reach = {component[start_of[task.agv]]}
                who = f"{task.agv}'s start {format_cell_yaml(start_of[task.agv])}"
            else:
                reach = fleet
                who = "any AGV start"
            first = task.pickup if task.pickup is not None else task.dropoff
            key = "pickup" if task.pickup is not None else "dropoff"
            path = where(task, key)
            if path is None:
                continue  # generated jobs are checked through their choices below
            if component[first] not in reach:
                self.error(path, f"{key} {format_cell_yaml(first)} cannot be reached from {who}")
            elif component[task.dropoff] != component[first] and task.pickup is not None:
                self.error(
                    where(task, "dropoff") or path,
                    f"dropoff {format_cell_yaml(task.dropoff)} cannot be reached from pickup "
                    f"{format_cell_yaml(first)}",
                )
            for k, stop in enumerate(task.stops):
                if component[stop] != component[first]:
                    self.error(
                        (*path[:-1], "stops", k),
                        f"stop {format_cell_yaml(stop)} cannot be reached from "
                        f"{key} {format_cell_yaml(first)}",
                    )
        g = self.doc.generated_tasks
        if g is not None:
            for key, refs in (("from", g.from_ or []), ("to", g.to)):
                for k, ref in enumerate(refs):
                    cell = self._quiet_cell(ref)
                    if cell is not None and component[cell] not in fleet:
                        self.error(
                            ("generated_tasks", key, k),
                            f"cell {format_cell_yaml(cell)} cannot be reached from any AGV start",
                        )

    def _quiet_cell(self, ref: CellRef) -> Cell | None:
        if isinstance(ref, str):
            station = self.stations.get(ref)
            return station.cell if station else None
        cell = (ref[0], ref[1])
        return cell if self.grid is not None and self.grid.is_free(cell) else None

    def check_limits(self, n_tasks: int) -> None:
        """The documented limits that need several sections (:mod:`workshop_sim.core.limits`)."""
        if n_tasks > limits.MAX_TASKS:
            self.error(
                ("generated_tasks",) if self.doc.generated_tasks else ("tasks",),
                f"{n_tasks} tasks; at most {limits.MAX_TASKS} listed and generated together "
                "(a documented limit, see docs/scenarios.md)",
            )
        p = self.doc.planner
        if self.grid is not None:
            from workshop_sim.planning.service import colony_work_problem

            cells = self.grid.rows * self.grid.cols
            problem = colony_work_problem(p.params(), cells)
            if problem:
                self.error(("planner", "ants" if p.ants is not None else "iterations"), problem)
            if cells > limits.MAX_GRAPH_CELLS:
                self._whole_graph(cells)

    def _whole_graph(self, cells: int) -> None:
        """A map above :data:`~workshop_sim.core.limits.MAX_GRAPH_CELLS` cells is refused to
        what reads its whole road network (only A* under ``none`` reads what it passes)."""
        from workshop_sim.planning import PLANNERS

        doc = self.doc
        algorithm = doc.planner.algorithm
        reader: tuple[KeyPath, str] | None = None
        if doc.coordination.policy != "none":
            reader = ("coordination", "policy"), f"policy {doc.coordination.policy}"
        elif algorithm in PLANNERS and not PLANNERS[algorithm].on_arrays:
            reader = ("planner", "algorithm"), f"planner {algorithm}"
        else:
            zone = next((k for k, z in enumerate(doc.zones) if z.speed_limit is not None), None)
            if zone is not None:
                reader = self.item_path("zones", zone, "speed_limit"), "a speed zone"
        if reader is not None:
            assert self.grid is not None
            self.error(
                reader[0],
                f"{reader[1]} reads the whole road network: at most {limits.MAX_GRAPH_CELLS} "
                f"map cells, this {self.grid.rows}x{self.grid.cols} map has {cells} "
                "(a documented limit, see docs/scenarios.md)",
            )

    def check_ranges(self) -> None:
        """Cell size and speeds within their documented ranges (:mod:`workshop_sim.core.limits`)."""
        d = self.doc
        values: list[tuple[KeyPath, float, float, float, str]] = [
            (("map", "cell_size"), d.map.cell_size, *limits.CELL_SIZE_RANGE, "m")
        ]
        if d.fleet is not None:
            values.append((("fleet", "speed"), d.fleet.speed, *limits.SPEED_RANGE, "m/T"))
        for pos, a in enumerate(d.agvs or ()):
            path = self.item_path("agvs", pos, "speed")
            values.append((path, a.speed, *limits.SPEED_RANGE, "m/T"))
        for path, value, low, high, unit in values:
            if (problem := limits.range_problem(value, low, high, unit)) is not None:
                self.error(path, problem)

    def check_names(self) -> None:
        from workshop_sim.planning import PLANNERS
        from workshop_sim.policies.registry import POLICIES

        algorithm = self.doc.planner.algorithm
        if algorithm not in PLANNERS:
            self.error(
                ("planner", "algorithm"),
                f"unknown planner {algorithm!r}" + did_you_mean(algorithm, PLANNERS),
            )
        policy = self.doc.coordination.policy
        if policy not in POLICIES:
            self.error(
                ("coordination", "policy"),
                f"unknown policy {policy!r}" + did_you_mean(policy, POLICIES),
            )

    def coordination(self) -> CoordinationSpec:
        """The resolved coordination: the chosen policy's options, from its key or its aliases.

        Options of the other policies are checked by the schema and left unused
        (so one scenario may configure several policies for ``compare``); an
        alias reads as the run's option, so it needs its policy.
        """
        from workshop_sim.policies.registry import POLICIES

        doc = self.doc.coordination
        nested = {}
        for entry in POLICIES.values():
            given = getattr(doc, entry.field, None)
            mine = entry.name == doc.policy
            if mine and given is not None:
                nested = given.model_dump(exclude_unset=True)
            for flat, option in entry.aliases.items():
                value = getattr(doc, flat)
                if value is None:
                    continue
                new_key = f"coordination.{entry.name}.{option}"
                if not mine:
                    self.error(
                        ("coordination", flat),
                        f"{flat} needs policy {entry.name!r} (it is an alias of {new_key}; "
                        f"policy {doc.policy!r} does not read it)",
                    )
                elif given is not None and option in given.model_fields_set:
                    self.error(("coordination", flat), f"give {new_key} or its alias, not both")
                else:
                    nested[option] = value
        spec = CoordinationSpec(doc.policy, doc.window, nested)
        return POLICIES[doc.policy].resolved(spec) if doc.policy in POLICIES else spec

    def check_policy(
        self, grid: GridMap, agvs: tuple[AgvSpec, ...], coordination: CoordinationSpec
    ) -> None:
        """The chosen policy's own checks (its registry entry's ``problems``) of the workshop.

        They see the map and the AGVs (not yet the tasks); AGVs with problems of
        their own were reported already and leave the policy nothing to check.
        """
        from workshop_sim.policies.registry import POLICIES

        entry = POLICIES.get(coordination.policy)
        try:
            draft = Scenario(self.doc.name, grid, agvs, (), coordination=coordination)
        except UserError:
            return
        if entry is not None:
            for key, message in entry.problems(draft):
                self.error(key, message)


def resolve(
    doc: ScenarioDoc,
    marked: MarkedDocument,
    base_dir: str | Path = ".",
    present: Present | None = None,
) -> tuple[Scenario | None, list[Diagnostic]]:
    """Check ``doc`` and resolve it into a :class:`Scenario`, or report why not.

    Parameters
    ----------
    doc : ScenarioDoc
        The schema-valid document (or its valid part, see ``present``).
    marked : MarkedDocument
        The marks of the YAML text, to place each diagnostic.
    base_dir : path
        Folder that relative map paths start from (the scenario file's folder).
    present : Present, optional
        Which list items and whether ``map`` passed the schema, when checking
        the valid remainder of a document that had schema errors.

    Returns
    -------
    (Scenario or None, list of Diagnostic)
        The scenario is ``None`` whenever there is a problem.

    Examples
    --------
    >>> from workshop_sim.scenario.marks import compose
    >>> text = "name: t\\nmap: {grid: '..#'}\\nagvs: [{id: A, start: [0, 2]}]\\n"
    >>> marked = compose(text, "t.yaml")
    >>> scenario, problems = resolve(ScenarioDoc.model_validate(marked.data), marked)
    >>> print(scenario, *problems)
    None t.yaml:3:23: agvs.0.start: cell [0, 2] is an obstacle
    """
    present = present or Present()
    run = _Resolution(doc, marked, present, Path(base_dir))
    if present.map_ok:
        run.build_map(run.literal_cells())
    stations = energy_checks.equip_stations(run, run.build_stations())
    agvs = energy_checks.equip_agvs(run, run.build_agvs())
    charging = energy_checks.charging_strategy(run, "battery" in energy_checks.feature_paths(run))
    tasks = run.build_tasks(run.agv_ids)
    generated = run.build_generated()
    run.unique("tasks", "id", [t.id for t in doc.tasks], "task id")
    explicit_ids = {t.id for t in doc.tasks}
    clash = sorted({t.id for t in generated} & explicit_ids)
    if clash:
        run.error(
            ("generated_tasks", "prefix"),
            f"generated ids clash with listed tasks: {', '.join(clash[:5])}",
        )
    run.check_limits(len(tasks) + len(generated))
    run.check_ranges()
    traffic = traffic_checks.build_traffic(run, agvs)
    run.check_reachable(agvs, (*tasks, *generated))
    run.check_names()
    vehicle = run.vehicle()
    run.check_vehicle(vehicle, agvs)
    coordination = run.coordination()
    if run.grid is not None and present.map_exact:
        run.check_policy(run.grid, agvs, coordination)
    if doc.dispatch.job_weight and doc.dispatch.rule == DISPATCH_RULES[0]:
        run.error(
            ("dispatch", "job_weight"),
            f"the {DISPATCH_RULES[0]} rule serves tasks in release order and has no cost to "
            "weigh; use nearest-task or matching",
        )
    if doc.dispatch.end_game and doc.dispatch.rule != "matching":
        run.error(
            ("dispatch", "end_game"),
            f"the end game is an assignment of the last tasks, which the {doc.dispatch.rule} "
            "rule does not make; use matching",
        )
    if doc.dispatch.routes:
        _check_routes(run, doc.dispatch.rule, (*tasks, *generated), agvs)
    sim = doc.simulation
    if sim.warmup >= sim.until and "simulation" not in present.failed:
        run.error(
            ("simulation", "warmup"),
            f"the warm-up ({sim.warmup:g} T) must end before simulation.until ({sim.until:g} T)",
        )
    if run.problems or run.grid is None or not present.complete:
        return None, run.problems
    scenario = Scenario(
        name=doc.name,
        grid=run.grid,
        agvs=agvs,
        tasks=(*tasks, *generated),
        seed=doc.seed,
        planner=PlannerSpec(doc.planner.algorithm, doc.planner.params()),
        coordination=coordination,
        simulation=SimulationSpec(
            doc.simulation.until,
            doc.simulation.replan_after,
            doc.simulation.backoff_delay,
            doc.simulation.warmup,
        ),
        stations=stations,
        vehicle=vehicle,
        dispatch=DispatchSpec(
            doc.dispatch.rule,
            doc.dispatch.pool,
            doc.dispatch.job_weight,
            doc.dispatch.end_game,
            doc.dispatch.routes,
        ),
        charging=charging,
        traffic=traffic or NO_RULES,
        random_sources=random_sources(doc),
    )
    return scenario, []


def _check_routes(
    run: _Resolution, rule: str, tasks: Sequence[TaskSpec], agvs: Sequence[AgvSpec]
) -> None:
    """``dispatch.routes`` plans the end game of ``matching`` for tasks any AGV may take in
    any order, on route lengths alone: one line for what it cannot plan."""
    where = ("dispatch", "routes")
    if rule != "matching":
        run.error(
            where,
            f"routes plan the end game of the matching rule, which the {rule} rule does not "
            "play; use matching",
        )
    fixed = next((t for t in tasks if t.agv is not None), None)
    if fixed is not None:
        run.error(
            where, f"routes give every task to any AGV, and task {fixed.id} is fixed to {fixed.agv}"
        )
    levels = sorted({t.priority for t in tasks})
    if len(levels) > 1:
        run.error(
            where,
            f"routes order the tasks by route length alone, and the tasks have "
            f"{len(levels)} priorities ({levels[0]:g}, {levels[1]:g}, ...)",
        )
    charged = next((a for a in agvs if a.battery is not None), None)
    if charged is not None:
        run.error(
            where, f"routes do not weigh the charge a task needs, and {charged.id} has a battery"
        )


def random_sources(doc: ScenarioDoc) -> tuple[str, ...]:
    """What the scenario seed changes in ``doc``; empty when every seed gives the same run.

    Generated tasks draw from the seed; so does a random map without a seed of
    its own; and so does every planner not in
    :data:`workshop_sim.planning.DETERMINISTIC_PLANNERS`.

    Examples
    --------
    >>> doc = ScenarioDoc.model_validate({"name": "t", "map": {"random": {"rows": 4, "cols": 4}},
    ...                                   "agvs": [], "planner": {"algorithm": "aco"}})
    >>> random_sources(doc)
    ('map.random', 'planner aco')
    >>> random_sources(doc.model_copy(update={"planner": doc.planner.model_copy(
    ...     update={"algorithm": "astar"}), "map": doc.map.model_copy(update={"random": None})}))
    ()
    """
    from workshop_sim.planning import DETERMINISTIC_PLANNERS

    out = []
    if doc.generated_tasks is not None:
        out.append("generated_tasks")
    if doc.map.random is not None and doc.map.random.seed is None:
        out.append("map.random")
    if doc.planner.algorithm not in DETERMINISTIC_PLANNERS:
        out.append(f"planner {doc.planner.algorithm}")
    return tuple(out)
