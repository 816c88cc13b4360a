"""Whether a trace agrees with the metrics written beside it, so that tampering shows.

``workshop-sim check`` reads ``moves.csv`` and ``metrics.json`` of a results
folder.  A trace that is legal on its own may still have been truncated at a
line boundary, had one AGV's rows deleted, or been edited; each of those
disagrees with ``metrics.json``.  This module holds both halves of that rule:

* :func:`read_metrics` reads ``metrics.json`` and checks its shape (the keys
  ``check`` relies on, with the right types), so that a malformed file is a
  clean input error (exit 2) rather than a traceback;
* :func:`metrics_problems` compares the trace with it, per AGV: the number of
  moves, the distance driven, the tasks completed (each completion is where
  the AGV is at that time: the task's dropoff) and the final cell; an AGV in
  the trace that the scenario does not know is a violation too.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from workshop_sim.core.cell import format_cell, format_cell_yaml
from workshop_sim.core.errors import UserError
from workshop_sim.core.grid import Cell, GridMap
from workshop_sim.core.limits import MAX_FILE_BYTES, read_bounded
from workshop_sim.core.trace import Move, moves_by_agv

#: metrics.json rounds to 6 decimals; a sum of n rounded values may drift by n of these.
ROUNDING = 1e-6


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _is_count(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _is_cell(value: Any) -> bool:
    return isinstance(value, list) and len(value) == 2 and all(_is_count(v) for v in value)


def _entry_problem(entry: Any, where: str, cell_key: str) -> str | None:
    """How ``entry`` (an AGV or task of the scenario at ``where``) lacks its id or cell.

    Examples
    --------
    >>> _entry_problem({"id": "A", "start": [0, 1]}, "scenario.agvs.0", "start") is None
    True
    >>> _entry_problem({"id": "T"}, "scenario.tasks.2", "dropoff")
    'scenario.tasks.2.dropoff: expected [row, col]'
    """
    if not isinstance(entry, dict) or not isinstance(entry.get("id"), str):
        return f"{where}: expected an object with an id"
    if not _is_cell(entry.get(cell_key)):
        return f"{where}.{cell_key}: expected [row, col]"
    return None


def _shape_problem(data: Any) -> str | None:
    """The first way ``data`` differs from the metrics.json that ``check`` needs."""
    if not isinstance(data, dict):
        return "expected a JSON object"
    scenario = data.get("scenario")
    if not isinstance(scenario, dict):
        return "scenario: expected an object"
    m = scenario.get("map")
    if not isinstance(m, dict) or not isinstance(m.get("grid"), str) or not m["grid"].strip():
        return "scenario.map.grid: expected the map as text"
    if "cell_size" in m and not (_is_number(m["cell_size"]) and m["cell_size"] > 0):
        return "scenario.map.cell_size: expected a positive number"
    if m.get("connectivity", 8) not in (4, 8) or isinstance(m.get("connectivity"), bool):
        return "scenario.map.connectivity: expected 4 or 8"
    if not isinstance(m.get("corner_cutting", False), bool):
        return "scenario.map.corner_cutting: expected true or false"
    agvs = scenario.get("agvs")
    if not isinstance(agvs, list) or not agvs:
        return "scenario.agvs: expected a list of AGVs"
    for k, a in enumerate(agvs):
        if (problem := _entry_problem(a, f"scenario.agvs.{k}", "start")) is not None:
            return problem
        speed = a.get("speed", 1.0)
        if not (_is_number(speed) and math.isfinite(speed) and speed > 0):
            return f"scenario.agvs.{k}.speed: expected a positive number"
    tasks = scenario.get("tasks", [])
    if not isinstance(tasks, list):
        return "scenario.tasks: expected a list"
    for k, t in enumerate(tasks):
        if (problem := _entry_problem(t, f"scenario.tasks.{k}", "dropoff")) is not None:
            return problem
    per_agv = data.get("per_agv")
    if not isinstance(per_agv, dict):
        return "per_agv: expected an object"
    for agv, row in per_agv.items():
        if not isinstance(row, dict):
            return f"per_agv.{agv}: expected an object"
        for key, ok in (("moves", _is_count), ("tasks_completed", _is_count), ("distance", None)):
            value = row.get(key)
            if ok is None:
                if not (_is_number(value) and math.isfinite(value) and value >= 0):
                    return f"per_agv.{agv}.{key}: expected a number >= 0"
            elif not ok(value):
                return f"per_agv.{agv}.{key}: expected an integer >= 0"
        if row.get("final_cell") is not None and not _is_cell(row["final_cell"]):
            return f"per_agv.{agv}.final_cell: expected [row, col]"
    done = data.get("tasks", {})
    if not isinstance(done, dict):
        return "tasks: expected an object"
    for task, row in done.items():
        if not isinstance(row, dict):
            return f"tasks.{task}: expected an object"
        if row.get("agv") is not None and not isinstance(row["agv"], str):
            return f"tasks.{task}.agv: expected an AGV id or null"
        t = row.get("completed")
        if t is not None and not (_is_number(t) and math.isfinite(t)):
            return f"tasks.{task}.completed: expected a time or null"
    return None


def read_metrics(path: str | Path) -> dict[str, Any]:
    """``metrics.json`` at ``path``, with the shape ``check`` relies on.

    Raises
    ------
    UserError
        Unreadable, not JSON, or a key missing or of the wrong type (one line).

    Examples
    --------
    >>> import os, tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "metrics.json")
    >>> _ = open(p, "w").write('{"scenario": {"map": {"grid": ".."}, "agvs": [{"id": "A", '
    ...                        '"start": [0]}]}}')
    >>> read_metrics(p)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    workshop_sim.core.errors.UserError: ...metrics.json: scenario.agvs.0.start: expected [row, col]
    """
    try:
        data = json.loads(read_bounded(path, MAX_FILE_BYTES * 16, "metrics file"))
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, or nested too deeply
        raise UserError(f"{path}: not a metrics file of workshop-sim run: {exc}") from None
    problem = _shape_problem(data)
    if problem:
        raise UserError(f"{path}: {problem}")
    return data


def _position(own: Sequence[Move], start: Cell, t: float) -> Cell:
    """Where an AGV is at time ``t``: the cell of its last arrival at or before ``t``."""
    cell = start
    for m in own:
        if m.t_arrive <= t + ROUNDING:
            cell = m.dst
        else:
            break
    return cell


def metrics_problems(moves: Sequence[Move], metrics: Mapping[str, Any], grid: GridMap) -> list[str]:
    """Every disagreement between the trace ``moves`` and ``metrics`` (from :func:`read_metrics`).

    Examples
    --------
    >>> g = GridMap.from_text("...")
    >>> metrics = {"scenario": {"agvs": [{"id": "A", "start": [0, 0]}],
    ...                         "tasks": [{"id": "J", "dropoff": [0, 2]}]},
    ...            "per_agv": {"A": {"moves": 2, "distance": 2.0, "tasks_completed": 1}},
    ...            "tasks": {"J": {"agv": "A", "completed": 2.0}}}
    >>> trace = [Move("A", "J", (0, 0), (0, 1), 0.0, 1.0), Move("A", "J", (0, 1), (0, 2), 1.0, 2.0)]
    >>> metrics_problems(trace, metrics, g)
    []
    >>> for p in metrics_problems(trace[:1], metrics, g):
    ...     print(p)
    A: 1 moves in the trace, 2 in metrics.json
    A: drove 1 m in the trace, 2 m in metrics.json
    task J: completed by A at 2 at [0, 2], but the trace has A at [0, 1] then
    """
    scenario = metrics["scenario"]
    starts = {a["id"]: (a["start"][0], a["start"][1]) for a in scenario["agvs"]}
    dropoffs = {t["id"]: (t["dropoff"][0], t["dropoff"][1]) for t in scenario.get("tasks", [])}
    per_agv = metrics["per_agv"]
    own_moves = moves_by_agv(moves)
    problems = [
        f"{agv}: in the trace, but not an AGV of the scenario"
        for agv in sorted(own_moves)
        if agv not in starts
    ]
    for agv in starts:
        own = own_moves.get(agv, [])
        row = per_agv.get(agv)
        if row is None:
            problems.append(f"{agv}: an AGV of the scenario missing from metrics.json per_agv")
            continue
        if len(own) != row["moves"]:
            problems.append(f"{agv}: {len(own)} moves in the trace, {row['moves']} in metrics.json")
        distance = sum(grid.step_length(m.src, m.dst) for m in own)
        if abs(distance - row["distance"]) > ROUNDING * (len(own) + 1):
            problems.append(
                f"{agv}: drove {distance:g} m in the trace, {row['distance']:g} m in metrics.json"
            )
        final = own[-1].dst if own else None
        saved = row.get("final_cell")
        if "final_cell" in row and (None if saved is None else tuple(saved)) != final:
            problems.append(
                f"{agv}: ends on {_cell_or_start(final)} in the trace, "
                f"on {_cell_or_start(saved)} in metrics.json"
            )
    completed: dict[str, int] = dict.fromkeys(starts, 0)
    for task, row in sorted(metrics.get("tasks", {}).items()):
        agv, t = row.get("agv"), row.get("completed")
        if t is None or agv is None:
            continue
        if agv not in starts:
            problems.append(f"task {task}: completed by {agv}, not an AGV of the scenario")
            continue
        completed[agv] += 1
        where = dropoffs.get(task)
        own = own_moves.get(agv, [])
        at = _position(own, starts[agv], t)
        if where is not None and at != where:
            problems.append(
                f"task {task}: completed by {agv} at {t:g} at {format_cell_yaml(where)}, "
                f"but the trace has {agv} at {format_cell_yaml(at)} then"
            )
    for agv, n in completed.items():
        row = per_agv.get(agv)
        if row is not None and row["tasks_completed"] != n:
            problems.append(
                f"{agv}: {row['tasks_completed']} tasks completed in per_agv, "
                f"{n} in metrics.json tasks"
            )
    return problems


def _cell_or_start(cell: Sequence[int] | None) -> str:
    return "its start (no moves)" if cell is None else format_cell(cell)
