"""``workshop-sim schema``: print the scenario file's JSON Schema (for editor completion)."""

from __future__ import annotations

import argparse
import json

from workshop_sim.cli.common import add_command


def register(sub: argparse._SubParsersAction) -> None:
    add_command(
        sub,
        "schema",
        run,
        "print the scenario JSON Schema",
        "Print the JSON Schema of scenario files, e.g. for YAML editor completion.",
    )


def run(args: argparse.Namespace) -> int:
    from workshop_sim.scenario.schema import json_schema

    print(json.dumps(json_schema(), indent=2, sort_keys=True))
    return 0
