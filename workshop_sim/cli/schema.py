"""``workshop-sim schema``: print the scenario file's JSON Schema (for editor completion)."""

from __future__ import annotations

import argparse
import json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "schema",
        help="print the scenario JSON Schema",
        description="Print the JSON Schema of scenario files, e.g. for YAML editor completion.",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from workshop_sim.scenario.schema import json_schema

    print(json.dumps(json_schema(), indent=2, sort_keys=True))
    return 0
