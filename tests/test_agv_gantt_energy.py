"""The AGV Gantt chart with batteries and breakdowns: charging, to-charger and broken bars.

The hand-written folder is :func:`workshop_sim.run.testing.write_energy_corridor`: AGV A
serves J by 2 T, drives to charger C from 4 T to 6 T, charges to 50.2 T, is broken from
52.2 T to 62.2 T, and the run ends at 64.2 T.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb

from workshop_sim.plots.agv_gantt import STATES, agv_states, draw_agv_gantt
from workshop_sim.plots.derive import load_results
from workshop_sim.run.folder import run_scenario
from workshop_sim.run.testing import write_energy_corridor
from workshop_sim.scenario.load import load_scenario_text

#: One AGV whose charge does not cover its job: it drives to C and charges first; it
#: breaks down on its 6th T of operation and is repaired 5 T later.
TINY = """\
name: tiny_energy
map: {grid: "........", connectivity: 4}
battery: {capacity: 10, initial: 0.15, per_metre_empty: 0.1, per_metre_loaded: 0.2}
failures: {mtbf: {constant: 6}, mttr: {constant: 5}}
stations: [{name: C, cell: [0, 0], kind: charger, charging: {power: 90}}]
agvs: [{id: A, start: [0, 1]}]
tasks: [{id: J, pickup: [0, 3], dropoff: [0, 6]}]
"""

ENERGY = ("charging", "to_charger", "broken")


@pytest.fixture
def corridor(tmp_path, energy_honoured):
    return load_results(write_energy_corridor(tmp_path / "energy"))


def test_states_of_the_hand_made_run(corridor):
    states, known = agv_states(corridor)
    assert known
    assert states["to_charger"] == [("A", 4.0, 6.0)]
    assert states["charging"] == [("A", 6.0, 50.2)]
    assert states["broken"] == [("A", 52.2, 62.2)]
    # The trip to the charger is not drawn as moving, and none of the three is idle.
    assert states["moving"] == [("A", 0.0, 2.0)]
    assert states["idle"] == [("A", 2.0, 4.0), ("A", 50.2, 52.2), ("A", 62.2, 64.2)]
    spans = sorted((t0, t1) for s in ("idle", "moving", *ENERGY) for _a, t0, t1 in states[s])
    assert spans[0][0] == 0.0 and spans[-1][1] == 64.2
    assert all(a[1] == b[0] for a, b in itertools.pairwise(spans))


def test_bars_agree_with_the_utilisation_split(corridor):
    states, _ = agv_states(corridor)
    end = corridor.end
    for state in ENERGY:
        drawn = sum(t1 - t0 for _a, t0, t1 in states[state])
        # metrics.json holds shares to 6 decimals.
        assert drawn / end == pytest.approx(corridor.metrics[f"utilisation_{state}"], abs=5e-7)


def _pixel(fig, t: float, row: int) -> tuple[float, float, float]:
    # The colour drawn at time t on the row's centre line, read from the rendered image.
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba())
    x, y = fig.axes[0].transData.transform((t, row - 0.08))
    return tuple(image[image.shape[0] - round(y), round(x), :3] / 255.0)


def test_chart_draws_and_names_the_energy_states(corridor):
    fig = draw_agv_gantt(corridor)
    art = fig.chart_artists
    assert art.counts["charging"] == art.counts["to_charger"] == art.counts["broken"] == {"A": 1}
    labels = [t.get_text() for t in art.legend.get_texts()]
    assert labels == ["idle", "moving", "charging", "to charger", "broken", "loaded"]
    assert fig.axes[0].get_title() == "What each AGV did: 1 AGV, 0 waits, 1 charge, 1 breakdown"
    for t, state in [(1.0, "moving"), (5.0, "to_charger"), (30.0, "charging"), (57.0, "broken")]:
        assert _pixel(fig, t, 0) == pytest.approx(to_rgb(STATES[state][0]), abs=0.02), state
    window = draw_agv_gantt(corridor, window=(40.0, 55.0)).chart_artists
    assert window.counts["charging"] == window.counts["broken"] == {"A": 1}
    assert window.counts["to_charger"] == {}


def test_a_simulated_run_that_charges_and_breaks_down(tmp_path):
    result = run_scenario(load_scenario_text(TINY), tmp_path / "run")
    assert (tmp_path / "run" / "agv_gantt.png").is_file()
    results = load_results(tmp_path / "run")
    states, _ = agv_states(results)
    kinds = [e.event for e in result.events]
    assert {"to_charger", "charge_start", "charge_end", "breakdown", "repaired"} <= set(kinds)
    for state in ENERGY:
        assert states[state], state
        drawn = sum(t1 - t0 for _a, t0, t1 in states[state])
        share = result.metrics[f"utilisation_{state}"]
        assert drawn / results.end == pytest.approx(share, abs=5e-7)
    moving = [(t0, t1) for _a, t0, t1 in states["moving"]]
    trips = [(m.t_depart, m.t_arrive) for m in result.moves if m.task.startswith("charge:")]
    assert trips and not any(a < t1 and t0 < b for a, b in moving for t0, t1 in trips)
