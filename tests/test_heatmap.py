"""heatmap.png: per-cell conflict wait, time occupied and passages, and `plot` writing it."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from PIL import Image

from workshop_sim.cli import main
from workshop_sim.plots.derive import load_results
from workshop_sim.plots.heatmap import cell_heat, draw_heatmap

TINY = Path(__file__).parent / "data" / "results_tiny"


def test_cell_figures_of_the_tiny_run():
    heat = cell_heat(load_results(TINY))
    # AGV2 waits 1 T..3 T for 0,2 (its only wait); AGV1 holds 0,2 from 1 T to 3 T and
    # AGV2 from 3 T to the end of the trace (7 T); AGV1 and AGV2 both enter it.
    assert heat.wait == {(0, 2): 2.0}
    assert heat.occupied[(0, 2)] == pytest.approx(6.0)
    assert heat.passages[(0, 2)] == 2
    assert heat.worst("wait") == [((0, 2), 2.0)]
    assert len(heat.worst("passages")) == 10


def test_conflict_wait_is_the_default_panel_and_worst_cells_are_labelled():
    results = load_results(TINY)
    art = draw_heatmap(results).chart_artists
    assert art.panels == ["wait"] and art.labelled["wait"] == [(0, 2)]
    art = draw_heatmap(results, "all").chart_artists
    assert art.panels == ["wait", "occupied", "passages"]
    with pytest.raises(ValueError, match="panel"):
        draw_heatmap(results, "speed")


def test_plot_writes_the_heatmap_and_the_deadlock_map(tmp_path, capsys):
    folder = Path(shutil.copytree(TINY, tmp_path / "tiny"))
    assert main(["plot", str(folder), "--heatmap", "passages"]) == 0
    printed = capsys.readouterr().out.split()
    for name in ("heatmap.png", "deadlocks.png"):
        assert str(folder / name) in printed
        assert Image.open(folder / name).size[0] > 300
