"""What the pictures and the replay read from a results folder, and the shape it must have.

``plot`` and ``replay`` draw whatever a results folder holds, including folders
edited by hand or written by another tool, so every value they read is checked
here first and a bad one is an input error naming its key (``metrics.json:
scenario.agvs.0.start: ...``) rather than a crash while drawing:

* in ``metrics.json``: ``makespan``; and in its ``scenario``: ``name``,
  ``map.grid``, the ``agvs`` (``id``, ``start``), the ``tasks`` (``id``,
  ``pickup``, ``dropoff``, ``priority``), the ``stations`` (``name``,
  ``cell``, ``kind``), ``coordination.window``, the ``lanes`` (``cells``,
  ``direction``) and the ``zones`` (``name``, ``cells``, ``capacity``,
  ``speed_limit``);
* every cell (of the trace and of the scenario) lies on the map: within the
  saved grid, or, without one, within a map of at most
  :data:`~workshop_sim.core.limits.MAX_CELLS` cells.

Other keys are not read by the pictures and are not checked here (``check``
checks the whole folder).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from workshop_sim.core.cell import Cell
from workshop_sim.core.limits import MAX_CELLS, MAX_TRACE_TIME
from workshop_sim.core.trace import Move


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _is_cell(value: object) -> bool:
    return (
        isinstance(value, list | tuple)
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in value)
    )


def _list_problem(items: object, key: str, fields: Mapping[str, tuple[str, bool]]) -> str | None:
    """The first problem of a list of objects whose ``fields`` are (kind, required)."""
    if not isinstance(items, list):
        return f"{key}: expected a list"
    for k, item in enumerate(items):
        if not isinstance(item, dict):
            return f"{key}.{k}: expected an object"
        for name, (kind, required) in fields.items():
            if name not in item or item[name] is None:
                if required:
                    return f"{key}.{k}.{name}: missing"
                continue
            value = item[name]
            ok = {
                "text": isinstance(value, str),
                "cell": _is_cell(value),
                "scalar": isinstance(value, str) or _is_number(value),
            }[kind]
            if not ok:
                what = {"text": "text", "cell": "[row, col] counted from 0", "scalar": "a number"}
                return f"{key}.{k}.{name}: expected {what[kind]}"
    return None


def metrics_shape_problem(metrics: Mapping[str, Any]) -> str | None:
    """The first value the pictures read from ``metrics`` that has the wrong shape, or ``None``.

    Examples
    --------
    >>> metrics_shape_problem({"makespan": 4.0, "scenario": {"agvs": [{"id": "A"}]}})
    >>> metrics_shape_problem({"makespan": "soon"})
    'makespan: expected a time in T from 0 to 10200000'
    >>> metrics_shape_problem({"scenario": {"agvs": [{"id": "A", "start": [0]}]}})
    'scenario.agvs.0.start: expected [row, col] counted from 0'
    """
    makespan = metrics.get("makespan")
    if makespan is not None and not (_is_number(makespan) and 0 <= makespan <= MAX_TRACE_TIME):
        return f"makespan: expected a time in T from 0 to {MAX_TRACE_TIME:.0f}"
    scenario = metrics.get("scenario")
    if scenario is None:
        return None
    if not isinstance(scenario, dict):
        return "scenario: expected an object"
    if scenario.get("name") is not None and not isinstance(scenario["name"], str):
        return "scenario.name: expected text"
    m = scenario.get("map")
    if m is not None and not (isinstance(m, dict) and isinstance(m.get("grid", ""), str)):
        return "scenario.map.grid: expected the map as text"
    coordination = scenario.get("coordination")
    if coordination is not None:
        window = coordination.get("window", 2.0) if isinstance(coordination, dict) else None
        if not (_is_number(window) and 0 < window <= MAX_TRACE_TIME):
            return "scenario.coordination.window: expected a positive time in T"
    lists = {
        "agvs": {"id": ("text", True), "start": ("cell", False)},
        "tasks": {
            "id": ("text", True),
            "pickup": ("cell", False),
            "dropoff": ("cell", False),
            "priority": ("scalar", False),
        },
        "stations": {"name": ("text", True), "cell": ("cell", True), "kind": ("text", False)},
    }
    for key, fields in lists.items():
        if key in scenario:
            problem = _list_problem(scenario[key], f"scenario.{key}", fields)
            if problem:
                return problem
    return _traffic_shape_problem(scenario)


def _is_count(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 1


def _traffic_shape_problem(scenario: Mapping[str, Any]) -> str | None:
    """The first lane or zone of a saved scenario with the wrong shape, or ``None``.

    Examples
    --------
    >>> _traffic_shape_problem({"lanes": [{"cells": [[0, 1]], "direction": [0, 2]}]})
    'scenario.lanes.0.direction: expected [dr, dc], each -1, 0 or 1, not both 0'
    >>> _traffic_shape_problem({"zones": [{"name": "X", "cells": [[0, 0]], "capacity": 0}]})
    'scenario.zones.0.capacity: expected a whole number from 1'
    """
    for section in ("lanes", "zones"):
        items = scenario.get(section)
        if items is None:
            continue
        if not isinstance(items, list):
            return f"scenario.{section}: expected a list"
        for k, item in enumerate(items):
            key = f"scenario.{section}.{k}"
            if not isinstance(item, dict):
                return f"{key}: expected an object"
            cells = item.get("cells")
            if not (isinstance(cells, list) and cells and all(_is_cell(c) for c in cells)):
                return f"{key}.cells: expected a list of [row, col] counted from 0"
            if section == "lanes":
                d = item.get("direction")
                if not (
                    isinstance(d, list)
                    and len(d) == 2
                    and all(isinstance(v, int) and not isinstance(v, bool) for v in d)
                    and all(-1 <= v <= 1 for v in d)
                    and d != [0, 0]
                ):
                    return f"{key}.direction: expected [dr, dc], each -1, 0 or 1, not both 0"
                continue
            if not isinstance(item.get("name"), str):
                return f"{key}.name: expected text"
            if item.get("capacity") is not None and not _is_count(item["capacity"]):
                return f"{key}.capacity: expected a whole number from 1"
            limit = item.get("speed_limit")
            if limit is not None and not (_is_number(limit) and limit > 0):
                return f"{key}.speed_limit: expected a positive number (m/T)"
            if item.get("capacity") is None and limit is None:
                return f"{key}: expected a capacity, a speed_limit or both"
    return None


def scenario_cells(scenario: Mapping[str, Any]) -> Iterable[tuple[str, Cell]]:
    """Every cell of a saved scenario the pictures place, with its key (shape checked first)."""
    for k, a in enumerate(scenario.get("agvs", [])):
        if a.get("start") is not None:
            yield f"scenario.agvs.{k}.start", tuple(a["start"])
    for k, t in enumerate(scenario.get("tasks", [])):
        for name in ("pickup", "dropoff"):
            if t.get(name) is not None:
                yield f"scenario.tasks.{k}.{name}", tuple(t[name])
    for k, s in enumerate(scenario.get("stations", [])):
        yield f"scenario.stations.{k}.cell", tuple(s["cell"])
    for section in ("lanes", "zones"):
        for k, item in enumerate(scenario.get(section) or []):
            for j, cell in enumerate(item["cells"]):
                yield f"scenario.{section}.{k}.cells.{j}", tuple(cell)


def off_map_problem(
    moves: Iterable[Move],
    scenario_places: Iterable[tuple[str, Cell]],
    shape: tuple[int, int] | None,
    moves_label: str = "moves.csv",
) -> str | None:
    """The first cell off the map of ``shape`` (rows, cols), or, without a map, too far out.

    Examples
    --------
    >>> off_map_problem([Move("A", "J", (0, 0), (0, 9), 0.0, 1.0)], [], (2, 5))
    'moves.csv: A: cell 0,9 is off the 2 x 5 map'
    >>> far = [Move("A", "J", (0, 0), (5000, 5000), 0.0, 1.0)]
    >>> off_map_problem(far, [], None)  # doctest: +ELLIPSIS
    'moves.csv: A: cell 5000,5000 is beyond any map (at most 1000000 cells), and the folder...'
    """
    places = [(f"{moves_label}: {m.agv}", c) for m in moves for c in (m.src, m.dst)]
    places += list(scenario_places)
    for where, (r, c) in places:
        if r < 0 or c < 0:
            return f"{where}: cell {r},{c} is off the map (rows and columns count from 0)"
        if shape is not None and not (r < shape[0] and c < shape[1]):
            return f"{where}: cell {r},{c} is off the {shape[0]} x {shape[1]} map"
    if shape is None:
        rows = max((c[0] for _w, c in places), default=0) + 1
        cols = max((c[1] for _w, c in places), default=0) + 1
        if rows * cols > MAX_CELLS:
            where, (r, c) = max(places, key=lambda p: max(p[1]))
            return (
                f"{where}: cell {r},{c} is beyond any map (at most {MAX_CELLS} cells), "
                "and the folder saves none"
            )
    return None
