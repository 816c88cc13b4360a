"""Record points and the coordination-policy hook."""

from __future__ import annotations

import pytest

from workshop_sim.core.errors import UserError
from workshop_sim.policies.none.policy import GeometricRoutes
from workshop_sim.policies.registry import make_policy
from workshop_sim.run.simulation import simulate
from workshop_sim.run.testing import event_lines, tiny_scenario
from workshop_sim.scenario.model import CoordinationSpec
from workshop_sim.sim.planner_service import PlannerService
from workshop_sim.sim.record_points import RecordPoints
from workshop_sim.sim.workshop import Workshop


def test_record_point_window_is_half_open_on_entry_times():
    # Table 4's A43-A44 case: entries at 0 and 1 count in [0, 2), the one at 2 does not.
    rp = RecordPoints(window=2.0)
    rp.record((3, 2), (3, 3), "AGV1", 0.0)
    rp.record((3, 3), (3, 2), "AGV2", 1.0)
    rp.record((3, 2), (3, 3), "AGV3", 2.0)
    assert rp.passages((3, 3), (3, 2), 0.0) == [("AGV1", 0.0), ("AGV2", 1.0)]
    assert rp.count((3, 2), (3, 3), 0.0) == 2
    assert rp.count((3, 2), (3, 3), 2.0) == 1
    assert rp.count((3, 2), (3, 3), 0.0, window=2.5) == 3
    assert rp.segments() == [((3, 2), (3, 3))]


def test_simulation_logs_every_segment_entry():
    s = tiny_scenario("...", [("A", (0, 0))], [dict(id="J", dropoff=(0, 2))])

    seen = {}

    class Spy(GeometricRoutes):
        def on_planned(self, workshop, agv_id, route, times):
            seen["workshop"] = workshop

    simulate(s, policy=Spy())
    rp = seen["workshop"].record_points
    assert rp.log((0, 0), (0, 1)) == [("A", 0.0)]
    assert rp.log((0, 2), (0, 1)) == [("A", 1.0)]


def test_policy_is_asked_for_the_weight_and_told_the_schedule():
    calls = []

    class Detour(GeometricRoutes):
        name = "detour"

        def plan_weight(self, workshop, agv_id, now):
            # Make the middle cell expensive so the plan goes around it.
            for u, v, data in workshop.graph.edges(data=True):
                data["detour_length"] = data["length"] * (10.0 if (1, 1) in (u, v) else 1.0)
            calls.append(("weight", agv_id, now, dict(workshop.held_cells())))
            return "detour_length"

        def on_planned(self, workshop, agv_id, route, times):
            calls.append(("planned", agv_id, list(route), [round(t, 3) for t in times]))
            assert workshop.schedules[agv_id] == list(zip(route, times, strict=True))

    s = tiny_scenario("...\n...\n...", [("A", (1, 0))], [dict(id="J", dropoff=(1, 2))])
    r = simulate(s, policy=Detour())
    assert calls[0] == ("weight", "A", 0.0, {(1, 0): "A"})
    kind, agv, route, times = calls[1]
    assert (kind, agv) == ("planned", "A") and (1, 1) not in route
    assert times == [0.0, 1.414, 2.828]
    assert r.metrics["scenario"]["coordination"]["policy"] == "detour"
    assert "planned reason=dropoff to=1,2 cells=3 length=2.828427" in " ".join(event_lines(r))


def test_unknown_policy_is_a_user_error():
    with pytest.raises(UserError, match="unknown policy 'nope'"):
        make_policy(CoordinationSpec(policy="nope"))


def test_planner_service_counts_plans_and_hides_blocked_cells():
    from workshop_sim.core.grid import GridMap

    svc = PlannerService(GridMap.from_text("...\n...").to_graph(), "astar", {}, seed=0)
    assert svc.plan("A", (0, 0), (0, 2), blocked={(0, 1), (1, 1)}).success is False
    assert svc.plan("A", (0, 0), (0, 2)).path == [(0, 0), (0, 1), (0, 2)]
    assert svc.stats()["plans"] == 2 and svc.stats()["failures"] == 1


def test_workshop_exposes_state_to_policies():
    from workshop_sim.core.grid import GridMap

    g = GridMap.from_text("..")
    ws = Workshop(g, PlannerService(g.to_graph(), "astar", {}, 0), GeometricRoutes(), window=2.5)
    assert ws.now == 0 and ws.window == 2.5 and ws.held_cells() == {}
    assert ws.record_points.window == 2.5
