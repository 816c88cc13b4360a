"""Plots checked through the artists they return, not only through files on disk."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.figure import Figure

from workshop_sim.plots.style import agv_colors
from workshop_sim.plots.time_windows import Overlap, draw_time_windows, find_overlaps

# The paper's Table 3: AGV#1 and AGV#2 both use A45-A46, 2.4 T..3 T at once.
TABLE3 = [
    *(
        (seg, "AGV1", t, t + 1.0)
        for seg, t in [
            ("A43-A44", 0),
            ("A44-A45", 1),
            ("A45-A46", 2),
            ("A46-A47", 3),
            ("A47-A48", 4),
        ]
    ),
    ("A64-A54", "AGV2", 0.0, 1.0),
    ("A54-A45", "AGV2", 1.0, 2.4),
    ("A45-A46", "AGV2", 2.4, 3.4),
    ("A46-A57", "AGV2", 3.4, 4.8),
    ("A57-A68", "AGV2", 4.8, 6.2),
    ("A68-A69", "AGV2", 6.2, 7.2),
]


def _ax():
    return Figure().add_subplot()


def test_table3_conflict_is_marked_once():
    art = draw_time_windows(_ax(), TABLE3)
    assert art.n_bars == 11
    assert len(art.rows) == 10
    assert art.bars_per_row["A45-A46"] == 2
    assert art.overlaps == [Overlap("A45-A46", "AGV1", "AGV2", 2.4, 3.0)]
    assert len(art.overlap_patches.get_paths()) == 1
    assert len(art.bars["AGV1"].get_paths()) == 5
    assert len(art.bars["AGV2"].get_paths()) == 6
    assert [t.get_text() for t in art.legend.get_texts()] == ["AGV1", "AGV2", "conflict"]


def test_no_highlight_draws_no_patches():
    art = draw_time_windows(_ax(), TABLE3, highlight_overlaps=False)
    assert art.overlaps == [] and art.overlap_patches is None


def test_window_zoom_drops_rows_and_sets_limits():
    ax = _ax()
    art = draw_time_windows(ax, TABLE3, window=(2.0, 3.5))
    assert ax.get_xlim() == (2.0, 3.5)
    assert art.rows == ["A54-A45", "A45-A46", "A46-A47", "A46-A57"]
    assert art.bars_per_row == {"A54-A45": 1, "A45-A46": 2, "A46-A47": 1, "A46-A57": 1}


def test_touching_windows_and_same_agv_are_not_conflicts():
    assert find_overlaps([("x", "A", 0, 1), ("x", "B", 1, 2), ("x", "A", 0.5, 1.5)]) == [
        Overlap("x", "A", "B", 1, 1.5)
    ]


def test_explicit_row_order_and_shared_colours():
    colors = agv_colors(["AGV1", "AGV2", "AGV3"])
    art = draw_time_windows(_ax(), TABLE3, rows=["A68-A69"], colors=colors)
    assert art.rows[0] == "A68-A69"
    assert tuple(art.bars["AGV2"].get_facecolor()[0]) == pytest.approx(colors["AGV2"])


def test_empty_input_draws_empty_axes():
    art = draw_time_windows(_ax(), [])
    assert art.n_bars == 0 and art.rows == [] and art.legend is None


def test_colours_are_distinct_for_twenty_agvs():
    colors = agv_colors([f"AGV{i}" for i in range(1, 21)])
    assert len(set(colors.values())) == 20


def _brute_overlaps(windows):
    out = []
    for i, (r, a, s, e) in enumerate(windows):
        for r2, a2, s2, e2 in windows[i + 1 :]:
            if r == r2 and a != a2 and min(e, e2) - max(s, s2) > 1e-9:
                out.append((r, frozenset((a, a2)), max(s, s2), min(e, e2)))
    return sorted(out, key=repr)


windows_strategy = st.lists(
    st.tuples(
        st.sampled_from(["s1", "s2", "s3"]),
        st.sampled_from(["AGV1", "AGV2", "AGV3"]),
        st.integers(0, 20),
        st.integers(1, 4),
    ).map(lambda w: (w[0], w[1], float(w[2]), float(w[2] + w[3]))),
    max_size=25,
)


@settings(max_examples=60, deadline=None)
@given(windows_strategy)
def test_sweep_matches_brute_force(windows):
    found = [
        (o.row, frozenset((o.agv_a, o.agv_b)), o.t_start, o.t_end) for o in find_overlaps(windows)
    ]
    assert sorted(found, key=repr) == _brute_overlaps(windows)
