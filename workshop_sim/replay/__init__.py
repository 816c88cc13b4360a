"""``replay.html``: one self-contained page that replays a run in the browser.

The page is :data:`TEMPLATE` (HTML, CSS and vanilla JavaScript, no network
access, no CDN) with the run's trace embedded as compact columnar JSON (see
:mod:`workshop_sim.replay.payload`), so it opens from a file or an e-mail
attachment.

Contract for tests and scripts: once the trace is parsed the page sets, on
``<body>``, ``data-ready="true"``, ``data-agvs`` (AGVs), ``data-moves`` (moves),
``data-t-end`` (end of the trace in T) and ``data-t`` (the time shown, kept up
to date); ``data-view`` is the map canvas's ``x,y,width,height`` in CSS
pixels.  Any script error sets ``data-errors`` (a count) on ``<html>``.  The
query ``?t=T`` opens the replay at time ``T``; ``?follow=ID`` follows an AGV;
``?record=1`` starts with the record-point view on; ``?play=1`` starts playing.
"""

from __future__ import annotations

import html
import json
import os
from importlib import resources
from pathlib import Path

from workshop_sim.core.errors import UserError

#: Marks a page written by this tool: only such a file is ever overwritten.
GENERATOR = "workshop-sim replay"

_DATA_SLOT = "/*__REPLAY_DATA__*/"
_TITLE_SLOT = "__REPLAY_TITLE__"


def template() -> str:
    """The page template shipped with the package."""
    return resources.files(__package__).joinpath("replay.html").read_text(encoding="utf-8")


def render_html(payload: dict) -> str:
    """The page for ``payload``: the template with the data and the title filled in.

    ``<`` is written as ``\\u003c`` (it only occurs inside JSON strings), so no
    AGV or station name can end the ``<script>`` element early.

    Examples
    --------
    >>> page = render_html({"name": "</script>x", "agvs": []})
    >>> "</script>x" in page, "\\\\u003c/script>x" in page
    (False, True)
    """
    data = json.dumps(payload, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    page = template()
    title = html.escape(f"{payload.get('name', 'run')} - workshop-sim replay")
    return page.replace(_TITLE_SLOT, title, 1).replace(_DATA_SLOT, data, 1)


def _ours(path: Path) -> bool:
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            head = fh.read(2048)
    except OSError:
        return False
    return f'content="{GENERATOR}"' in head


def write_replay(results_dir: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """Write the replay page of a results folder (default ``DIR/replay.html``), atomically.

    Raises
    ------
    UserError
        The folder is not a results folder, or ``out`` exists and was not
        written by this tool (it is never overwritten).

    Examples
    --------
    >>> import shutil, tempfile
    >>> tiny = Path(tempfile.mkdtemp()) / "tiny"
    >>> _ = shutil.copytree(Path(__file__).parents[2] / "tests/data/results_tiny", tiny)
    >>> page = write_replay(tiny)
    >>> page.name, 'dataset.ready' in page.read_text()
    ('replay.html', True)
    """
    from workshop_sim.io.results import _write_atomically, record_outputs
    from workshop_sim.plots.derive import load_results
    from workshop_sim.replay.payload import build_payload

    results = load_results(results_dir)
    target = Path(out) if out is not None else Path(results_dir) / "replay.html"
    if target.exists() and not (target.is_file() and _ours(target)):
        raise UserError(f"{target}: exists and was not written by {GENERATOR}; not overwritten")
    # A temporary name of its own: a user's file beside the page is never overwritten.
    _write_atomically(target, render_html(build_payload(results)))
    if target.parent.resolve() == Path(results_dir).resolve():
        # The page is ours now: a later run may replace the folder with it.
        record_outputs(results_dir, [target.name])
    return target
