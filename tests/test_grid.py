import math

import numpy as np
import pytest

from workshop_sim.core.grid import GridMap, random_grid
from workshop_sim.io.movingai import MapFormatError, read_map, read_scen, write_map

L_SHAPE = "..\n#."  # (1, 0) blocked


def test_neighbours_8_connected_open_grid():
    g = GridMap(np.zeros((3, 3), dtype=bool))
    assert len(g.neighbours((1, 1))) == 8
    assert sorted(g.neighbours((0, 0))) == [(0, 1), (1, 0), (1, 1)]


def test_neighbours_4_connected():
    g = GridMap(np.zeros((3, 3), dtype=bool), connectivity=4)
    assert sorted(g.neighbours((1, 1))) == [(0, 1), (1, 0), (1, 2), (2, 1)]


def test_corner_rule_blocks_diagonal_past_an_obstacle():
    g = GridMap.from_text(L_SHAPE)
    assert not g.step_allowed((0, 0), (1, 1))
    assert GridMap.from_text(L_SHAPE, corner_cutting=True).step_allowed((0, 0), (1, 1))
    # Into or out of an obstacle is never allowed, corner cutting or not.
    assert not GridMap.from_text(L_SHAPE, corner_cutting=True).step_allowed((0, 1), (1, 0))


def test_graph_edges_carry_geometric_length():
    g = GridMap(np.zeros((2, 2), dtype=bool), cell_size=2.0).to_graph()
    assert g.edges[(0, 0), (0, 1)]["length"] == 2.0
    assert g.edges[(0, 0), (1, 1)]["length"] == pytest.approx(2 * math.sqrt(2))
    assert g.graph["cell_size"] == 2.0


def test_graph_without_corner_cutting_omits_cut_corners():
    g = GridMap.from_text(L_SHAPE).to_graph()
    assert not g.has_edge((0, 0), (1, 1))
    assert g.number_of_edges() == 2


def test_ragged_text_is_rejected():
    with pytest.raises(ValueError, match="ragged"):
        GridMap.from_text("...\n..")


def test_map_round_trip(tmp_path, data_dir):
    grid = read_map(data_dir / "random-32-32-20.map")
    write_map(grid, tmp_path / "copy.map")
    again = read_map(tmp_path / "copy.map")
    assert np.array_equal(grid.blocked, again.blocked)


def test_map_terrain_characters(tmp_path):
    (tmp_path / "t.map").write_text("type octile\nheight 1\nwidth 7\nmap\n.G@OTSW\n")
    assert read_map(tmp_path / "t.map").blocked.tolist() == [[False, False] + [True] * 5]


def test_bad_map_names_file_and_line(tmp_path):
    (tmp_path / "bad.map").write_text("type octile\nheight 2\nwidth 2\nmap\n..\n.\n")
    with pytest.raises(MapFormatError, match=r"bad\.map:6"):
        read_map(tmp_path / "bad.map")


def test_scen_converts_x_y_to_row_col(data_dir):
    rows = read_scen(data_dir / "random-32-32-10-random-1.scen")
    assert len(rows) == 461
    first = rows[0]  # x=11 y=6 -> (6, 11); x=7 y=18 -> (18, 7)
    assert first.start == (6, 11) and first.goal == (18, 7)
    assert first.optimal_length == pytest.approx(13.65685425)


def test_random_grid_is_seeded_and_keeps_cells_free():
    a = random_grid(20, 20, 0.3, np.random.default_rng(5), keep_free=[(0, 0), (19, 19)])
    b = random_grid(20, 20, 0.3, np.random.default_rng(5), keep_free=[(0, 0), (19, 19)])
    assert np.array_equal(a.blocked, b.blocked)
    assert a.is_free((0, 0)) and a.is_free((19, 19))
    assert 0.2 < a.blocked.mean() < 0.4
