"""Adding a policy is one module and one registry entry: a new policy runs through every command.

The policy here is written to a module of its own (in ``tmp_path``, imported from
there) and registered with :func:`workshop_sim.policies.registry.register`; no file of
the package is touched.  It plans on ``length`` like ``none`` and logs each plan, so
its runs must move exactly as ``none``'s do.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib
import json
import textwrap

import pytest

from workshop_sim.analysis.check import check_results_dir
from workshop_sim.cli import main
from workshop_sim.policies import registry
from workshop_sim.run.folder import run_scenario
from workshop_sim.run.testing import tiny_scenario
from workshop_sim.scenario.load import check_text
from workshop_sim.scenario.model import CoordinationSpec

POLICY_MODULE = '''
"""A route policy that plans on ``length`` and logs every plan it is asked for."""

from typing import Literal

from pydantic import BaseModel, ConfigDict

from workshop_sim.sim.policy import RoutePolicy

#: (tag, AGV, time) of every plan, in order.
PLANS = []


class LoggedOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    tag: Literal["a", "b"] = "a"


class LoggedLength(RoutePolicy):
    name = "logged-length"

    def __init__(self, options: LoggedOptions) -> None:
        self.options = options

    def plan_weight(self, workshop, agv_id, now):
        PLANS.append((self.options.tag, agv_id, now))
        return "length"


def problems(scenario):
    """It refuses fleets of more than three AGVs (to show a policy's own check)."""
    if len(scenario.agvs) > 3:
        return [(("coordination", "policy"), "logged-length drives at most 3 AGVs")]
    return []
'''

SCENARIO = """\
name: corridor
seed: 4
map: {grid: "......\\n.#..#.\\n......"}
agvs: [{id: A, start: [0, 0]}, {id: B, start: [2, 5]}]
tasks:
  - {id: J1, pickup: [0, 5], dropoff: [2, 0]}
  - {id: J2, pickup: [2, 0], dropoff: [0, 5], release: 1}
"""


@pytest.fixture
def logged(tmp_path, monkeypatch):
    """The new policy's module, imported from ``tmp_path``, and its one registry entry."""
    (tmp_path / "logged_policy.py").write_text(POLICY_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module("logged_policy")
    registry.register(
        registry.PolicyEntry(
            "logged-length",
            module.LoggedLength,
            module.LoggedOptions,
            problems=module.problems,
            mapf=registry.MapfSupport(),
        )
    )
    module.PLANS.clear()
    yield module
    registry.unregister("logged-length")
    monkeypatch.delitem(__import__("sys").modules, "logged_policy")


@pytest.fixture
def scenario(tmp_path):
    path = tmp_path / "corridor.yaml"
    path.write_text(SCENARIO)
    return path


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_run_uses_the_new_policy_and_its_options(logged, scenario, tmp_path, capsys):
    new, old = tmp_path / "new", tmp_path / "old"
    sets = [
        "--set",
        "coordination.policy=logged-length",
        "--set",
        "coordination.logged-length.tag=b",
    ]
    assert main(["run", str(scenario), *sets, "--out", str(new), "--no-plots"]) == 0
    assert main(["run", str(scenario), "--out", str(old), "--no-plots"]) == 0
    assert logged.PLANS and {tag for tag, _agv, _t in logged.PLANS} == {"b"}
    assert {agv for _tag, agv, _t in logged.PLANS} == {"A", "B"}
    # It plans on length like "none": the same moves, and a clean trace.
    assert _rows(new / "moves.csv") == _rows(old / "moves.csv")
    saved = json.loads((new / "metrics.json").read_text())["scenario"]["coordination"]
    assert saved == {"policy": "logged-length", "window": 2.0, "logged-length": {"tag": "b"}}
    assert main(["check", str(new)]) == 0
    assert "policy logged-length" in capsys.readouterr().out


def test_compare_runs_it_beside_a_shipped_policy(logged, scenario, capsys):
    code = main(["compare", str(scenario), "--policies", "none,logged-length", "--seeds", "2"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "logged-length" in out and "logged-length vs none" in out
    assert logged.PLANS


def test_validate_checks_its_options_and_its_own_problems(logged, scenario, capsys):
    policy = ["--set", "coordination.policy=logged-length"]
    assert main(["validate", str(scenario), *policy]) == 0
    assert "policy logged-length" in capsys.readouterr().out
    assert (
        main(["validate", str(scenario), *policy, "--set", "coordination.logged-length.tag=c"]) == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "coordination.logged-length.tag: input should be 'a' or 'b'" in err[0]
    four = SCENARIO.replace(
        "agvs: [{id: A, start: [0, 0]}, {id: B, start: [2, 5]}]",
        "fleet: {count: 4, homes: [[0, 0], [0, 1], [0, 2], [0, 3]]}",
    )
    _, problems = check_text(four + "coordination: {policy: logged-length}\n", "f.yaml")
    assert [str(p) for p in problems] == [
        "f.yaml:8:24: coordination.policy: logged-length drives at most 3 AGVs"
    ]


def test_schema_and_mapf_list_it(logged, capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    coordination = schema["$defs"]["CoordinationDoc"]["properties"]
    assert "logged-length" in coordination["policy"]["enum"]
    assert coordination["logged-length"]["anyOf"][0] == {"$ref": "#/$defs/LoggedOptions"}
    from workshop_sim.mapf.solve import mapf_policies

    assert "logged-length" in mapf_policies()


def test_unregistering_removes_it_again(logged):
    registry.unregister("logged-length")
    _, problems = check_text(
        textwrap.dedent(SCENARIO) + "coordination: {policy: logged-length}\n", "f.yaml"
    )
    assert [str(p) for p in problems] == [
        "f.yaml:8:24: coordination.policy: unknown policy 'logged-length'; "
        "choose from: none, load-balancing, reservation, pibt, load-balancing-eta"
    ]
    registry.register(
        registry.PolicyEntry("logged-length", logged.LoggedLength, logged.LoggedOptions)
    )


def test_every_shipped_policy_has_one_entry_built_from_its_options():
    from workshop_sim.scenario.model import CoordinationSpec
    from workshop_sim.sim.policy import MotionController, RoutePolicy

    for name, entry in registry.POLICIES.items():
        policy = registry.make_policy(CoordinationSpec(name))
        assert policy.name == entry.name == name
        assert isinstance(policy, RoutePolicy) != isinstance(policy, MotionController)


def test_an_entry_may_not_take_another_policys_coordination_keys(logged):
    for clash in (
        registry.PolicyEntry("window", logged.LoggedLength, logged.LoggedOptions),
        registry.PolicyEntry(
            "other", logged.LoggedLength, logged.LoggedOptions, aliases={"refine": "tag"}
        ),
    ):
        with pytest.raises(ValueError, match="are taken"):
            registry.register(clash)
    with pytest.raises(ValueError, match="aliases of unknown options"):
        registry.register(
            registry.PolicyEntry(
                "other", logged.LoggedLength, logged.LoggedOptions, aliases={"t": "x"}
            )
        )
    assert "window" not in registry.POLICIES and "other" not in registry.POLICIES


def test_a_motion_controller_moves_agvs_only_through_their_documented_methods():
    """A controller that drives each leg along a shortest path, waiting for each cell.

    One AGV alone meets nobody, so it moves as under ``none``; the controller sees the
    AGV only as a ControlledAgv and writes none of its attributes.
    """
    import networkx as nx

    from workshop_sim.run.simulation import simulate
    from workshop_sim.run.testing import move_lines, tiny_scenario
    from workshop_sim.sim.policy import MotionController

    class ShortestPaths(MotionController):
        name = "shortest-paths"

        def start(self, workshop, seed):
            self.graph = workshop.graph

        def serve(self, agv, task):
            yield from agv.serve(task, self.drive)

        def drive(self, agv, goal):
            path = nx.shortest_path(self.graph, agv.cell, goal, weight="length")
            agv.head_for(path)
            for k, nxt in enumerate(path[1:], start=1):
                req = agv.request(nxt)
                yield req
                yield from agv.traverse(nxt, req)
                agv.head_for(path[k:])

    s = tiny_scenario(
        "....\n.##.\n....", [("A", (0, 0))], [dict(id="J", pickup=(2, 3), dropoff=(0, 3))]
    )
    assert move_lines(simulate(s, policy=ShortestPaths())) == move_lines(simulate(s))


@pytest.mark.parametrize(
    ("options", "saved"), [({"refine": 0}, None), ({"refine": 2}, {"refine": 2})]
)
def test_a_scenario_built_in_code_saves_its_options_as_its_file_would(options, saved, tmp_path):
    # A default given in code (refine 0) is saved as the loader resolves it, left out,
    # so that check, which reloads the saved scenario, finds the figures it recomputes.
    s = tiny_scenario("....\n....", [("A", (0, 0)), ("B", (1, 3))], [dict(id="J", dropoff=(0, 3))])
    s = dataclasses.replace(s, coordination=CoordinationSpec("reservation", options=options))
    run_scenario(s, tmp_path / "r", plots=False)
    assert check_results_dir(tmp_path / "r") == []
    coordination = json.loads((tmp_path / "r" / "metrics.json").read_text())["scenario"][
        "coordination"
    ]
    assert coordination.get("reservation") == saved
