"""The AGV state machine, its typed messages, and the shape of the simulation core."""

from __future__ import annotations

import ast
import logging
import re
from pathlib import Path

import pytest

from workshop_sim.core.errors import UserError
from workshop_sim.core.grid import GridMap
from workshop_sim.policies.none.policy import GeometricRoutes
from workshop_sim.run.simulation import build_simulation, simulate
from workshop_sim.run.testing import event_lines, tiny_scenario
from workshop_sim.scenario.load import load_scenario_text
from workshop_sim.scenario.model import AgvSpec, Scenario, SimulationSpec, TaskSpec
from workshop_sim.sim.agv_state import TRANSITIONS, AgvState
from workshop_sim.sim.messages import UnknownMessageError

ROOT = Path(__file__).parent.parent
SIM = ROOT / "workshop_sim" / "sim"


def swap(**options):
    # A and B want each other's cell; B (less urgent) backs off into (1, 1).
    return tiny_scenario(
        "..\n..",
        [("A", (0, 0)), ("B", (0, 1))],
        [
            dict(id="J1", dropoff=(0, 1), agv="A"),
            dict(id="J2", dropoff=(0, 0), agv="B", priority=1),
        ],
        connectivity=4,
        **options,
    )


def test_no_function_in_the_simulation_core_is_longer_than_60_lines():
    long = []
    for path in sorted(SIM.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = node.end_lineno - node.lineno + 1
                if lines > 60:
                    long.append(f"{path.name}:{node.lineno} {node.name} ({lines} lines)")
    assert long == []


def test_every_transition_goes_through_become_and_is_logged(caplog):
    caplog.set_level(logging.DEBUG, logger="workshop_sim.sim.transitions")
    simulate(swap())
    assert [r.getMessage() for r in caplog.records] == [
        "0.000000 A parked -> driving (assigned)",
        "0.000000 B parked -> driving (assigned)",
        "0.000000 B driving -> backing-off (deadlock)",
        "1.000000 B backing-off -> pausing (retreated)",
        "2.000000 A driving -> parked (completed)",
        "2.000000 B pausing -> driving (pause over)",
        "2.000000 A parked -> moving-aside (yield for B)",
        "4.000000 A moving-aside -> parked (aside)",
        "5.000000 B driving -> parked (completed)",
    ]


def test_a_transition_that_is_not_in_the_machine_is_an_error():
    agv = build_simulation(swap()).workshop.agvs[0]
    with pytest.raises(RuntimeError, match="no transition parked -> pausing"):
        agv._become(AgvState.PAUSING, "test")


def test_the_diagram_in_the_docs_draws_exactly_the_transitions():
    text = (ROOT / "docs" / "simulation.md").read_text()
    diagram = text.split("```mermaid\n", 1)[1].split("```", 1)[0]
    names = {s.name for s in AgvState}
    drawn = {
        (AgvState[a], AgvState[b])
        for a, b in re.findall(r"^    (\w+) --> (\w+):", diagram, flags=re.M)
        if a in names and b in names
    }
    assert drawn == {(a, b) for a, targets in TRANSITIONS.items() for b in targets}


def test_an_unknown_message_to_a_parked_agv_is_an_error_not_a_timeout():
    sim = build_simulation(tiny_scenario("..", [("A", (0, 0))], []))
    agv = sim.workshop.agvs[0]
    sim.workshop.env.run(until=0.5)
    assert agv.parked
    agv.wake.succeed(("task", None))
    with pytest.raises(UnknownMessageError, match=r"no transition for \('task', None\)"):
        sim.workshop.env.run(until=1)


def test_an_unknown_interrupt_of_a_wait_is_an_error_not_a_timeout():
    # B is parked in the only other cell, boxed in, so A waits for it.
    sim = build_simulation(
        tiny_scenario("..", [("A", (0, 0)), ("B", (0, 1))], [dict(id="J", dropoff=(0, 1), agv="A")])
    )
    env = sim.workshop.env
    agv = sim.workshop.agvs[0]
    env.run(until=0.5)
    assert agv.waiting_for == (0, 1)
    agv.process.interrupt("timeout")
    with pytest.raises(UnknownMessageError, match="no transition for 'timeout'"):
        env.run(until=1)


def test_backoff_delay_comes_from_the_scenario():
    quick = event_lines(simulate(swap()), {"replanned"})
    slow = event_lines(simulate(swap(backoff_delay=2.5)), {"replanned"})
    assert quick[0].startswith("2.000 B J2 replanned reason=backoff")
    assert slow[0].startswith("3.500 B J2 replanned reason=backoff")


def test_backoff_delay_is_a_scenario_key_saved_only_when_set():
    text = "name: t\nmap: {grid: '...'}\nagvs: [{id: A, start: [0, 0]}]\n"
    assert "backoff_delay" not in load_scenario_text(text, "t.yaml").to_dict()["simulation"]
    s = load_scenario_text(text + "simulation: {backoff_delay: 2.5}\n", "t.yaml")
    assert s.simulation.backoff_delay == 2.5
    assert s.to_dict()["simulation"]["backoff_delay"] == 2.5
    with pytest.raises(
        UserError, match=r"^t\.yaml:4:29: simulation\.backoff_delay: input should be greater than 0"
    ):
        load_scenario_text(text + "simulation: {backoff_delay: 0}\n", "t.yaml")


def test_a_scenario_built_in_python_is_validated_once_when_built():
    grid = GridMap.from_text("..#")
    with pytest.raises(UserError) as err:
        Scenario(
            "bad",
            grid,
            (AgvSpec("A", (0, 0)), AgvSpec("B", (0, 0)), AgvSpec("C", (0, 2), speed=0)),
            (TaskSpec("J", dropoff=(0, 2), agv="X"),),
            simulation=SimulationSpec(until=0, backoff_delay=-1),
        )
    assert err.value.messages == [
        "agvs: B and A both start in cell 0,0",
        "agvs.C.start: cell (0, 2) is not a free cell",
        "agvs.C.speed: must be positive",
        "tasks.J.dropoff: cell (0, 2) is not a free cell",
        "tasks.J.agv: unknown AGV 'X'",
        "simulation.until: must be positive",
        "simulation.backoff_delay: must be positive",
    ]


def test_a_policy_object_is_used_without_registering_it():
    class Named(GeometricRoutes):
        name = "mine"

    r = simulate(swap(), policy=Named())
    assert r.metrics["scenario"]["coordination"]["policy"] == "mine"


def _module_imports(path: Path) -> set[str]:
    """``workshop_sim.sim`` modules imported at import time (not under TYPE_CHECKING)."""
    out = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
    return {m for m in out if m.startswith("workshop_sim.sim.")}


def test_the_simulation_modules_import_each_other_without_a_cycle():
    graph = {f"workshop_sim.sim.{p.stem}": _module_imports(p) for p in SIM.glob("*.py")}
    done: set[str] = set()

    def visit(module, stack):
        assert module not in stack, " -> ".join([*stack, module])
        if module in done:
            return
        for dep in graph.get(module, ()):
            visit(dep, [*stack, module])
        done.add(module)

    for module in graph:
        visit(module, [])
