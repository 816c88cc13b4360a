"""``workshop-sim validate``: check a scenario file and report every problem at once."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from workshop_sim.cli.common import add_command, add_set_option

if TYPE_CHECKING:
    from workshop_sim.scenario.model import Scenario


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "validate",
        run,
        "check a scenario file",
        "Check scenario files and print every problem as "
        "FILE:LINE:COL: dotted.key: message (exit 2), or one summary line per file (exit 0).",
    )
    p.add_argument("scenarios", nargs="+", type=Path, metavar="FILE", help="scenario YAML file(s)")
    add_set_option(p)


def summary(scenario: Scenario) -> str:
    """One line describing a valid scenario.

    Examples
    --------
    >>> from workshop_sim.scenario.load import load_scenario_text
    >>> summary(load_scenario_text("name: t\\nmap: {grid: '..'}\\nagvs: [{id: A, start: [0, 0]}]"))
    'OK t: 1x2 map, 0 stations, 1 AGVs, 0 tasks, planner astar, policy none'
    >>> text = "name: t\\nmap: {grid: '..'}\\nagvs: [{id: A, start: [0, 0]}]\\n"
    >>> summary(load_scenario_text(text + "coordination: {policy: reservation}"))[-49:]
    'tasks, planner SIPP on length, policy reservation'
    """
    from workshop_sim.policies.registry import entry

    g = scenario.grid
    coordination = scenario.coordination
    policy = entry(coordination.policy)
    planner = policy.planner_text(
        policy.options_of(coordination.options), scenario.planner.algorithm
    )
    return (
        f"OK {scenario.name}: {g.rows}x{g.cols} map, {len(scenario.stations)} stations, "
        f"{len(scenario.agvs)} AGVs, {len(scenario.tasks)} tasks, "
        f"planner {planner}, policy {coordination.policy}"
    )


def run(args: argparse.Namespace) -> int:
    from workshop_sim.core.errors import UserError
    from workshop_sim.scenario.load import load_scenario

    problems: list[str] = []
    for path in args.scenarios:
        try:
            print(f"{path}: {summary(load_scenario(path, args.overrides))}")
        except UserError as exc:
            problems += exc.messages
    if problems:
        raise UserError(problems)  # main() prints them and exits 2
    return 0
