"""Regenerate the README's pictures from the default workshop run.

Runs ``scenarios/workshop_6agv.yaml`` into a temporary folder with its pictures,
writes ``replay.html`` and saves, into this folder:

* ``replay.png``: headless Chromium's screenshot of the replay half-way through
  the run, following AGV2 (the same launch the browser tests make);
* ``heatmap.png``: the conflict-wait heatmap (the default panel);
* ``gantt.png``: the time-window Gantt chart of the shared cells.

Run from the repository root::

    python docs/img/make_readme_pictures.py
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

from workshop_sim.plots.derive import load_results
from workshop_sim.plots.heatmap import draw_heatmap
from workshop_sim.replay import write_replay
from workshop_sim.replay.browser import page_url, screenshot
from workshop_sim.run import run_scenario
from workshop_sim.scenario.load import load_scenario

HERE = Path(__file__).parent
SCENARIO = HERE.parents[1] / "scenarios" / "workshop_6agv.yaml"


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="readme-pictures-") as tmp:
        out = Path(tmp) / "workshop_6agv"
        run_scenario(load_scenario(SCENARIO), out)
        page = write_replay(out)
        mid = round(json.loads((out / "metrics.json").read_text())["end_time"] / 2, 3)
        screenshot(page_url(page, f"t={mid}&follow=AGV2"), HERE / "replay.png", window=(1280, 720))
        draw_heatmap(load_results(out)).savefig(HERE / "heatmap.png", dpi=100)
        shutil.copyfile(out / "gantt.png", HERE / "gantt.png")
    for name in ("replay.png", "heatmap.png", "gantt.png"):
        print(HERE / name)


if __name__ == "__main__":
    main()
