"""Good scenario files load to the expected resolved model."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workshop_sim.core.errors import UserError
from workshop_sim.scenario.load import load_scenario, load_scenario_text, validate_file
from workshop_sim.scenario.model import AgvSpec, Station, TaskSpec

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).parent / "data" / "scenarios"


def load(text: str, **kwargs):
    return load_scenario_text(textwrap.dedent(text), "t.yaml", **kwargs)


BASIC = """
    name: corridor
    seed: 7
    map:
      grid: |
        .....
        .##..
        .....
      cell_size: 2.0
      connectivity: 4
      corner_cutting: true
    agvs:
      - {id: AGV1, start: [0, 0], speed: 0.5}
      - {id: AGV2, start: [2, 4]}
    tasks:
      - {id: J1, pickup: [0, 1], dropoff: [2, 0], priority: 2, release: 1.5, agv: AGV2}
      - {id: J2, dropoff: [0, 4]}
    planner: {algorithm: aco, ants: 5, iterations: 3, rho_schedule: falling}
    coordination: {policy: load-balancing, window: 3.0}
    simulation: {until: 200, replan_after: 1.5}
"""


def test_issue4_format_loads_to_the_model():
    s = load(BASIC)
    assert s.name == "corridor" and s.seed == 7
    assert s.grid.shape == (3, 5)
    assert s.grid.blocked[1].tolist() == [False, True, True, False, False]
    assert (s.grid.cell_size, s.grid.connectivity, s.grid.corner_cutting) == (2.0, 4, True)
    assert s.agvs == (AgvSpec("AGV1", (0, 0), 0.5), AgvSpec("AGV2", (2, 4), 1.0))
    assert s.tasks == (
        TaskSpec("J1", dropoff=(2, 0), pickup=(0, 1), priority=2, release=1.5, agv="AGV2"),
        TaskSpec("J2", dropoff=(0, 4)),
    )
    assert s.planner.algorithm == "aco"
    assert s.planner.params == {"ants": 5, "iterations": 3, "rho_schedule": "falling"}
    assert (s.coordination.policy, s.coordination.window) == ("load-balancing", 3.0)
    assert (s.simulation.until, s.simulation.replan_after) == (200.0, 1.5)


def test_defaults():
    s = load("name: d\nmap: {grid: '...'}\nagvs: [{id: A, start: [0, 0]}]\n")
    assert s.seed == 0 and s.tasks == () and s.stations == ()
    assert (s.grid.cell_size, s.grid.connectivity, s.grid.corner_cutting) == (1.0, 8, False)
    assert s.planner.algorithm == "astar" and s.planner.params == {}
    assert (s.coordination.policy, s.coordination.window) == ("none", 2.0)
    assert (s.simulation.until, s.simulation.replan_after) == (1000.0, 3.0)


def test_to_dict_round_trips_the_resolved_grid():
    s = load(BASIC)
    d = s.to_dict()
    assert d["map"]["grid"] == ".....\n.@@..\n....."
    assert d["agvs"][0] == {"id": "AGV1", "start": [0, 0], "speed": 0.5}


def test_map_file_is_relative_to_the_scenario_file():
    s = load_scenario(FIXTURES / "stations.yaml")
    assert s.grid.shape == (5, 6) and not s.grid.is_free((3, 3))


def test_stations_fleet_and_generated_tasks():
    s = load_scenario(FIXTURES / "stations.yaml")
    assert s.stations[0] == Station("W1", (0, 0), "warehouse")
    assert [st.kind for st in s.stations] == [
        "warehouse",
        "machine",
        "machine",
        "parking",
        "parking",
    ]
    # fleet without homes parks the AGVs on the parking stations, in order
    assert s.agvs == (AgvSpec("AGV1", (4, 0)), AgvSpec("AGV2", (3, 0)))
    assert s.tasks[0] == TaskSpec("J1", dropoff=(0, 5), pickup=(0, 0), priority=1, release=2.5)
    assert s.tasks[1] == TaskSpec("J2", dropoff=(4, 5), pickup=(2, 2), agv="AGV2")
    generated = s.tasks[2:]
    assert [t.id for t in generated] == ["G1", "G2", "G3", "G4", "G5"]
    assert all(t.pickup == (0, 0) and t.dropoff in {(0, 5), (4, 5)} for t in generated)
    assert all(t.priority in {0, 1, 2} for t in generated)
    releases = [t.release for t in generated]
    assert releases == sorted(releases) and releases[0] > 0


def test_generated_tasks_follow_the_seed_only():
    a = load_scenario(FIXTURES / "stations.yaml")
    b = load_scenario(FIXTURES / "stations.yaml")
    c = load_scenario(FIXTURES / "stations.yaml", overrides=["seed=12"])
    assert a.tasks == b.tasks
    assert a.tasks[2:] != c.tasks[2:]


def test_generated_tasks_with_a_horizon():
    s = load(
        """
        name: h
        map: {grid: "....."}
        stations: [{name: A, cell: [0, 0]}, {name: B, cell: [0, 4]}]
        fleet: {count: 1, homes: [[0, 2]]}
        generated_tasks: {rate: 2.0, horizon: 10, start: 5, to: [A, B], priority: 3}
        """
    )
    assert s.agvs == (AgvSpec("AGV1", (0, 2)),)
    assert s.tasks and all(5 < t.release < 10 for t in s.tasks)
    assert all(t.pickup is None and t.priority == 3 for t in s.tasks)


def test_station_names_work_wherever_a_cell_is_expected():
    s = load(
        """
        name: s
        map: {grid: "....."}
        stations: [{name: H, cell: [0, 0], kind: parking}, {name: M, cell: [0, 4]}]
        agvs: [{id: A, start: H}]
        tasks: [{id: J, pickup: H, dropoff: M}]
        """
    )
    assert s.agvs[0].start == (0, 0)
    assert (s.tasks[0].pickup, s.tasks[0].dropoff) == ((0, 0), (0, 4))


def test_random_map_is_seeded_and_keeps_written_cells_free():
    text = """
        name: r
        seed: 3
        map: {random: {rows: 12, cols: 12, obstacle_density: 0.25}}
        agvs: [{id: A, start: [5, 5]}]
    """
    a = load(text)
    b = load(text)
    assert a.grid.shape == (12, 12) and a.grid.is_free((5, 5))
    assert (a.grid.blocked == b.grid.blocked).all()
    c = load(text, overrides=["map.random.seed=99"])
    assert (a.grid.blocked != c.grid.blocked).any()


def test_overrides_replace_values_and_add_keys():
    s = load(
        BASIC,
        overrides=[
            "simulation.until=50",
            "agvs.0.speed=2",
            "planner={algorithm: astar}",
            "coordination.policy=none",
        ],
    )
    assert s.simulation.until == 50.0
    assert s.agvs[0].speed == 2.0
    assert s.planner.algorithm == "astar" and s.planner.params == {}
    assert s.coordination.policy == "none"


def test_override_errors_are_reported_on_the_set_option():
    with pytest.raises(UserError) as err:
        load(BASIC, overrides=["simulation.until=7", "agvs.0.speed=-2"])
    assert err.value.messages == [
        "--set:2:14: agvs.0.speed: input should be greater than 0, got -2"
    ]


def test_validate_file_is_empty_for_a_good_file():
    assert validate_file(FIXTURES / "stations.yaml") == []


SHIPPED = sorted((ROOT / "scenarios").glob("*.yaml"))


@pytest.mark.parametrize("path", SHIPPED, ids=[p.name for p in SHIPPED])
def test_every_shipped_scenario_validates(path):
    assert [str(d) for d in validate_file(path)] == []
    assert load_scenario(path).agvs


@settings(max_examples=30, deadline=None)
@given(
    rows=st.lists(st.text(alphabet=".#", min_size=4, max_size=4), min_size=1, max_size=5).filter(
        lambda rows: "." in rows[0]
    ),
)
def test_any_rectangular_grid_loads_with_an_agv_on_a_free_cell(rows):
    start = (0, rows[0].index("."))
    grid = "\n".join(rows)
    s = load_scenario_text(
        "name: p\nmap:\n  grid: |\n"
        + "".join(f"    {r}\n" for r in rows)
        + f"agvs: [{{id: A, start: [{start[0]}, {start[1]}]}}]\n"
    )
    assert s.grid.to_text() == grid.replace("#", "@")
    assert s.agvs[0].start == start


def test_x_keys_hold_anchors_and_are_ignored():
    s = load(
        """
        x-slow: &slow {speed: 0.5}
        name: a
        map: {grid: "..."}
        agvs:
          - {<<: *slow, id: A, start: [0, 0]}
          - {<<: *slow, id: B, start: [0, 2]}
        """
    )
    assert [a.speed for a in s.agvs] == [0.5, 0.5]


DOC = (ROOT / "docs" / "scenarios.md").read_text()


def test_the_documented_example_loads_like_the_fixture():
    example = DOC.split("```yaml\n", 1)[1].split("```", 1)[0]
    s = load_scenario_text(example, "docs/scenarios.md")
    fixture = load_scenario(FIXTURES / "stations.yaml")
    assert s.grid.to_text() == fixture.grid.to_text()
    assert (s.stations, s.agvs, s.tasks) == (fixture.stations, fixture.agvs, fixture.tasks)


def _schema_keys(schema, node, prefix=""):
    props = node.get("properties", {})
    for key, sub in props.items():
        yield prefix + key
        for ref in [sub, *sub.get("anyOf", []), sub.get("items", {})]:
            if "$ref" in ref:
                yield from _schema_keys(schema, schema["$defs"][ref["$ref"].split("/")[-1]], "")
            if "items" in ref and "$ref" in ref["items"]:
                name = ref["items"]["$ref"].split("/")[-1]
                yield from _schema_keys(schema, schema["$defs"][name], "")


def test_every_schema_key_is_documented():
    from workshop_sim.scenario.schema import json_schema

    schema = json_schema()
    keys = set(_schema_keys(schema, schema))
    assert {"obstacle_density", "homes", "rho_schedule", "from", "replan_after"} <= keys
    undocumented = sorted(k for k in keys if f"`{k}`" not in DOC)
    assert undocumented == []


def test_a_scenario_with_stations_fleet_and_generated_jobs_runs_clean():
    from workshop_sim.analysis.check import check_trace
    from workshop_sim.run.simulation import simulate

    s = load_scenario(FIXTURES / "stations.yaml", overrides=["generated_tasks.count=12"])
    result = simulate(s)
    assert result.metrics["tasks_total"] == 14
    assert result.metrics["tasks_completed"] == 14
    assert check_trace(result.moves, s.grid, {a.id: a.start for a in s.agvs}) == []


@pytest.mark.parametrize("source", ["fixture", "basic"])
def test_the_resolved_dict_saved_with_results_loads_back_to_the_same_scenario(source):
    import yaml

    s = load_scenario(FIXTURES / "stations.yaml") if source == "fixture" else load(BASIC)
    again = load_scenario_text(yaml.safe_dump(s.to_dict(), sort_keys=False), "resolved.yaml")
    assert again.grid.to_text() == s.grid.to_text()
    assert (again.grid.cell_size, again.grid.connectivity, again.grid.corner_cutting) == (
        s.grid.cell_size,
        s.grid.connectivity,
        s.grid.corner_cutting,
    )
    for part in ("name", "seed", "stations", "agvs", "tasks", "planner", "coordination"):
        assert getattr(again, part) == getattr(s, part), part
    assert again.simulation == s.simulation


def _coordination(tail: str, overrides=()):
    text = "name: x\nmap: {grid: '...'}\nagvs: [{id: A, start: [0, 0]}]\n" + tail
    return load_scenario_text(text, "f.yaml", overrides).coordination


def test_options_live_under_the_policy_key_and_the_flat_aliases_give_the_same():
    nested = _coordination("coordination: {policy: reservation, reservation: {refine: 5}}\n")
    alias = _coordination("coordination: {policy: reservation, refine: 5}\n")
    by_set = _coordination(
        "coordination: {policy: reservation}\n", ["coordination.reservation.refine=5"]
    )
    assert nested == alias == by_set
    saved = nested.to_dict()
    assert saved == {"policy": "reservation", "window": 2.0, "reservation": {"refine": 5}}


def test_default_options_are_not_saved_and_other_policies_options_are_unused():
    spec = _coordination(
        "coordination: {policy: none, reservation: {weights: load-balancing, refine: 0}}\n"
    )
    assert spec.options == {} and spec.to_dict() == {"policy": "none", "window": 2.0}
