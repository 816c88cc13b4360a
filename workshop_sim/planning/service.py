"""Planning on a map file as one documented call (what ``workshop-sim plan`` runs)."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from workshop_sim.core.cell import Cell, format_cell
from workshop_sim.core.errors import UserError
from workshop_sim.core.grid_graph import lazy_graph
from workshop_sim.core.seeding import derive_rng
from workshop_sim.core.traffic import Direction
from workshop_sim.io.movingai import MapFormatError, read_map
from workshop_sim.planning import PLANNERS, get_planner
from workshop_sim.planning.turns import turn_cost, turn_penalty
from workshop_sim.vehicle.model import IDEAL, VehicleModel


def colony_work_problem(params: dict[str, Any], cells: int) -> str | None:
    """Why a colony with ``params`` on a map of ``cells`` cells exceeds the ACO work limit.

    ``ants`` and ``iterations`` default to the colony's (the paper's 50 and
    140), which always fit; see :func:`workshop_sim.core.limits.aco_work_problem`.

    Examples
    --------
    >>> colony_work_problem({"ants": 10}, 400) is None
    True
    """
    if params.get("ants") is None and params.get("iterations") is None:
        return None
    from inspect import signature

    from workshop_sim.core.limits import aco_work_problem
    from workshop_sim.planning.aco import colony

    defaults = signature(colony).parameters
    ants = params.get("ants") or defaults["ants"].default
    iterations = params.get("iterations") or defaults["iterations"].default
    return aco_work_problem(ants, iterations, cells)


def plan_on_map(
    map_path: str | Path,
    start: Cell,
    goal: Cell,
    planner: str = "aco-improved",
    seed: int = 0,
    connectivity: int = 8,
    corner_cutting: bool = False,
    cell_size: float = 1.0,
    heading: int | None = None,
    vehicle: VehicleModel | None = None,
    speed: float = 1.0,
    directions: Mapping[Cell, Sequence[Direction]] | None = None,
    **params: Any,
) -> dict[str, Any]:
    """Plan from ``start`` to ``goal`` on a MovingAI map and report it as a JSON-ready dict.

    With a ``vehicle`` whose turns take time, the A* planners plan from ``start``
    facing ``heading`` (None: no heading, the first move turns for free) with the
    turn penalty of that vehicle at ``speed``
    (:func:`~workshop_sim.planning.turns.turn_penalty`), and ``optimal_length`` is the
    least weight plus turns; the colony's routes stay geometric.

    ``directions`` make cells of the map one-way (:mod:`workshop_sim.core.traffic`): every
    planner then plans along the lanes.

    Raises :class:`~workshop_sim.core.errors.UserError` (exit code 2 on the CLI) for
    an unreadable map, a start or goal off the map or on an obstacle, or an
    unreachable goal (along the lanes).

    Returns
    -------
    dict
        ``path``, ``length``, ``optimal_length``, ``success``, ``planner``,
        ``seed``, ``runtime_s`` and, for ACO, ``convergence_iteration_first_best``,
        ``convergence_iteration_last_change``, ``best_length_per_iteration`` and
        ``dead_ants``.  With turns that take time, also ``heading`` (the start's),
        ``turn_cost`` (the route's turn penalties in metres, from ``heading``) and
        ``turn_penalty`` (``[fixed, per_step]``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from workshop_sim.vehicle.model import VehicleModel
    >>> text = "type octile\\nheight 3\\nwidth 3\\nmap\\n...\\n...\\n...\\n"
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     _ = (pathlib.Path(folder) / "open.map").write_text(text)
    ...     r = plan_on_map(pathlib.Path(folder) / "open.map", (0, 0), (2, 2), "astar",
    ...                     connectivity=4, heading=4, vehicle=VehicleModel(turn_time=2.0))
    >>> r["path"], r["length"], r["turn_cost"], r["optimal_length"]
    ([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2]], 4.0, 2.0, 6.0)
    """
    try:
        grid = read_map(
            map_path, connectivity=connectivity, corner_cutting=corner_cutting, cell_size=cell_size
        )
    except MapFormatError as exc:
        raise UserError(str(exc)) from None
    if directions:
        grid = grid.with_directions(directions)
    for name, cell in (("start", start), ("goal", goal)):
        if not grid.in_bounds(cell):
            raise UserError(
                f"{map_path}: {name} cell {format_cell(cell)} is off the "
                f"{grid.rows}x{grid.cols} map"
            )
        if not grid.is_free(cell):
            raise UserError(f"{map_path}: {name} cell {format_cell(cell)} is an obstacle")
    try:
        planner_fn = get_planner(planner)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if heading is not None and heading not in range(8):
        raise UserError(f"heading must be 0-7 (N, NE, ... NW) or none, got {heading!r}")
    problem = colony_work_problem(params, grid.rows * grid.cols)
    if problem:
        raise UserError(f"{map_path}: {problem}")
    graph = lazy_graph(grid)  # A* reads only the arrays; a colony reads what its ants walk
    penalty = turn_penalty(vehicle or IDEAL, speed)
    turns: dict[str, Any] = {} if penalty.zero else {"heading": heading, "turn_penalty": penalty}
    optimum = get_planner("astar")(graph, start, goal, **turns)
    if not optimum.success:
        along = " along the lanes" if directions else ""
        raise UserError(
            f"{map_path}: goal {format_cell(goal)} is unreachable from start "
            f"{format_cell(start)}{along}"
        )
    if turns and not PLANNERS[planner].turns:
        turns = {}
    t0 = time.perf_counter()
    try:
        result = planner_fn(graph, start, goal, rng=derive_rng(seed, "plan"), **params, **turns)
    except (ValueError, TypeError) as exc:
        # Bad planner parameters (e.g. --ants 0, an unknown rho schedule) are user input.
        raise UserError(f"{planner}: {exc}") from None
    runtime = time.perf_counter() - t0
    report: dict[str, Any] = {
        "path": [list(c) for c in result.path],
        "length": result.length if math.isfinite(result.length) else None,
        "optimal_length": optimum.cost,
        "success": result.success,
        "planner": planner,
        "seed": seed,
        "runtime_s": runtime,
    }
    if not penalty.zero:
        report["heading"] = heading
        report["turn_cost"] = turn_cost(result.path, penalty, heading) if result.success else None
        report["turn_penalty"] = list(penalty)
    if result.history is not None:
        report["best_length_per_iteration"] = [
            x if math.isfinite(x) else None for x in result.history
        ]
        for key in (
            "convergence_iteration_first_best",
            "convergence_iteration_last_change",
            "dead_ants",
        ):
            report[key] = result.stats.get(key)
    return report
