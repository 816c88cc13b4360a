"""replay.html without a browser: the embedded data, the file it writes, the command."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from workshop_sim.cli import main
from workshop_sim.core.errors import UserError
from workshop_sim.plots.derive import load_results
from workshop_sim.replay import GENERATOR, render_html, write_replay
from workshop_sim.replay.payload import build_payload

TINY = Path(__file__).parent / "data" / "results_tiny"


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    return Path(shutil.copytree(TINY, tmp_path / "tiny"))


def _embedded(page: str) -> dict:
    match = re.search(r'<script type="application/json" id="trace">(.*?)</script>', page, re.S)
    assert match is not None
    return json.loads(match.group(1))


def test_payload_columns_match_the_trace(tiny):
    results = load_results(tiny)
    p = build_payload(results)
    n = len(results.moves)
    assert {len(v) for v in p["moves"].values()} == {n}
    assert {len(v) for v in p["events"].values()} == {len(results.events)}
    assert p["agvs"] == ["AGV1", "AGV2", "AGV3"]
    assert p["moves"]["t0"] == sorted(p["moves"]["t0"])
    # AGV2 waits from 1 T to 3 T for cell 0,2, held by AGV1 (see the folder's README).
    cols = p["cols"]
    waits = list(zip(*(p["waits"][k] for k in ("a", "t0", "t1", "c", "h")), strict=True))
    assert (1, 1.0, 3.0, 0 * cols + 2, 0) in waits
    assert all(c.startswith("#") and len(c) == 7 for c in p["colors"])


def test_page_is_self_contained_and_embeds_the_payload(tiny):
    page = write_replay(tiny).read_text()
    assert _embedded(page) == json.loads(json.dumps(build_payload(load_results(tiny))))
    # Nothing is fetched: no external script, style, image or font.
    assert not re.search(r"(src|href)\s*=\s*[\"']?(https?:)?//", page)
    assert "@import" not in page and "url(" not in page
    assert f'content="{GENERATOR}"' in page


def test_names_cannot_break_out_of_the_script(tiny):
    payload = build_payload(load_results(tiny))
    payload["name"] = "</script><script>alert(1)</script>"
    page = render_html(payload)
    assert page.count("</script>") == render_html(build_payload(load_results(tiny))).count(
        "</script>"
    )
    assert _embedded(page)["name"] == payload["name"]


def test_a_file_the_tool_did_not_write_is_never_overwritten(tiny):
    foreign = tiny / "replay.html"
    foreign.write_text("<html>my notes</html>")
    with pytest.raises(UserError, match="not a page written by"):
        write_replay(tiny)
    assert foreign.read_text() == "<html>my notes</html>"
    write_replay(tiny, tiny / "other.html")
    assert write_replay(tiny, tiny / "other.html").is_file()  # ours: replaced


def test_replay_command(tiny, capsys):
    assert main(["replay", str(tiny)]) == 0
    assert capsys.readouterr().out.strip() == str(tiny / "replay.html")
    assert main(["replay", str(tiny / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a results folder" in err


def test_run_writes_the_replay_and_the_deadlocks_unless_told_not_to(tmp_path, capsys):
    scenario = str(Path(__file__).parents[1] / "scenarios" / "corridor_passing_bay.yaml")
    out = tmp_path / "with"
    assert main(["run", scenario, "--out", str(out), "--no-plots"]) == 0
    assert "deadlocks         1 (1 head-on)" in capsys.readouterr().out
    assert (out / "replay.html").is_file()
    rows = (out / "deadlocks.csv").read_text().splitlines()
    assert rows[1].split(",")[1] == "head-on" and len(rows) == 2
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["deadlocks_by_kind"]["head-on"] == metrics["deadlocks"] == 1
    assert main(["run", scenario, "--out", str(tmp_path / "without"), "--no-html"]) == 0
    assert not (tmp_path / "without" / "replay.html").exists()
    assert (tmp_path / "without" / "heatmap.png").is_file()


def test_a_page_written_by_replay_does_not_stop_a_later_run(tmp_path):
    scenario = str(Path(__file__).parents[1] / "scenarios" / "corridor_passing_bay.yaml")
    out = str(tmp_path / "r")
    assert main(["run", scenario, "--out", out, "--no-plots", "--no-html"]) == 0
    assert main(["replay", out]) == 0
    assert main(["run", scenario, "--out", out, "--no-plots"]) == 0
    assert (tmp_path / "r" / "replay.html").is_file()
