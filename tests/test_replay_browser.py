"""replay.html in a real browser: headless Chromium, no automation framework.

Two launches for the whole module: ``--dump-dom`` (the data attributes, the
error hook and the console) and ``--screenshot`` (pixels), both at ``?t=`` in
the middle of the run of a shipped scenario.  Skipped only when no Chromium is
installed; ``.ci/run`` installs it.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from PIL import Image

from workshop_sim.plots.style import agv_colors
from workshop_sim.replay import write_replay
from workshop_sim.replay.browser import (
    body_attributes,
    dump_dom,
    find_chromium,
    html_attributes,
    page_url,
    screenshot,
)
from workshop_sim.run import run_scenario
from workshop_sim.scenario.load import load_scenario

pytestmark = pytest.mark.skipif(find_chromium() is None, reason="chromium is not installed")

SCENARIO = Path(__file__).parents[1] / "scenarios" / "workshop_6agv.yaml"
WINDOW = (1280, 800)
#: Pixels of an AGV's exact colour the map must show (a disc is several hundred).
MIN_AGV_PIXELS = 20


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "workshop_6agv"
    run_scenario(load_scenario(SCENARIO), out, plots=False)
    write_replay(out)
    return out


@pytest.fixture(scope="module")
def metrics(run_dir) -> dict:
    return json.loads((run_dir / "metrics.json").read_text())


@pytest.fixture(scope="module")
def mid(metrics) -> float:
    return round(metrics["end_time"] / 2, 3)


@pytest.fixture(scope="module")
def dom(run_dir, mid):
    return dump_dom(page_url(run_dir / "replay.html", f"t={mid}"), window=WINDOW)


def test_page_reports_the_run_it_replays(dom, metrics, mid):
    body = body_attributes(dom.stdout)
    assert body["data-ready"] == "true"
    assert int(body["data-agvs"]) == len(metrics["per_agv"])
    assert int(body["data-moves"]) == sum(a["moves"] for a in metrics["per_agv"].values())
    assert float(body["data-t-end"]) == pytest.approx(metrics["end_time"], abs=1e-6)
    assert float(body["data-t"]) == pytest.approx(mid, abs=1e-9)


def test_no_script_error_and_no_console_message(dom):
    assert "data-errors" not in html_attributes(dom.stdout)
    assert dom.console == []


def test_screenshot_mid_run_shows_every_agv(run_dir, dom, mid, tmp_path):
    shot = tmp_path / "replay.png"
    launch = screenshot(page_url(run_dir / "replay.html", f"t={mid}"), shot, window=WINDOW)
    assert launch.console == []
    x, y, w, h = (int(v) for v in body_attributes(dom.stdout)["data-view"].split(","))
    assert w > 100 and h > 100
    view = Image.open(shot).convert("RGB").crop((x, y, x + w, y + h))
    colours = view.getcolors(maxcolors=w * h)
    assert len(colours) > 50, "the map looks blank"
    assert max(n for n, _ in colours) < 0.9 * w * h, "the map looks blank"
    counts = dict((rgb, n) for n, rgb in colours)
    agvs = json.loads((run_dir / "metrics.json").read_text())["per_agv"]
    for agv, rgba in agv_colors(agvs).items():
        want = tuple(round(255 * v) for v in rgba[:3])
        near = sum(
            n
            for rgb, n in counts.items()
            if max(abs(a - b) for a, b in zip(rgb, want, strict=True)) <= 2
        )
        assert near >= MIN_AGV_PIXELS, f"{agv}'s colour {want} is not on the map"
