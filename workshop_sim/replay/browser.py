"""Headless Chromium from the command line, for the replay's tests, benchmark and screenshots.

No browser-automation framework: ``chromium --headless`` can print the DOM
after the page's scripts ran (``--dump-dom``) and save a screenshot
(``--screenshot``), which is all the replay's contract needs.  Each call
starts one browser with a fresh profile in a temporary folder, no network
services, and console messages logged to standard error.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

#: Flags every launch uses: headless, no sandbox (CI runs as root), nothing fetched.
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--enable-logging=stderr",
    "--v=0",
)

#: Longest a single launch may take before it is killed (s).
TIMEOUT_S = 60.0

_CONSOLE_RE = re.compile(r"CONSOLE[:(]\d+\)?\] .*")


def find_chromium() -> str | None:
    """Path of a Chromium binary (``$CHROMIUM``, then ``chromium`` and friends on PATH), or None."""
    env = os.environ.get("CHROMIUM")
    if env and shutil.which(env):
        return shutil.which(env)
    for name in ("chromium", "chromium-browser", "google-chrome", "/usr/bin/chromium"):
        found = shutil.which(name)
        if found:
            return found
    return None


@dataclass(frozen=True)
class Launch:
    """What one headless launch produced: standard output, the console lines, the wall time."""

    stdout: str
    console: list[str]
    wall_s: float


def launch(url: str, *args: str, window: tuple[int, int] = (1280, 800)) -> Launch:
    """Run headless Chromium once on ``url`` with extra ``args`` (``RuntimeError`` on failure)."""
    binary = find_chromium()
    if binary is None:
        raise RuntimeError("chromium not found (set $CHROMIUM or install chromium)")
    with tempfile.TemporaryDirectory(prefix="replay-chromium-") as profile:
        cmd = [
            binary,
            *FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={window[0]},{window[1]}",
            *args,
            url,
        ]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
        wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"chromium exited with {proc.returncode}: {proc.stderr[-2000:]}")
    console = [m.group(0) for m in _CONSOLE_RE.finditer(proc.stderr)]
    return Launch(proc.stdout, console, wall)


def page_url(path: str | os.PathLike, query: str = "") -> str:
    """``file://`` URL of a local page, with an optional query string (without the ``?``).

    Examples
    --------
    >>> page_url("/tmp/r/replay.html", "t=5")
    'file:///tmp/r/replay.html?t=5'
    """
    url = Path(path).resolve().as_uri()
    return f"{url}?{query}" if query else url


def body_attributes(dom: str) -> dict[str, str]:
    """The attributes of the ``<body>`` tag in a dumped DOM.

    Examples
    --------
    >>> body_attributes('<html><body data-ready="true" data-t="2.5">x</body></html>')
    {'data-ready': 'true', 'data-t': '2.5'}
    """
    tag = re.search(r"<body([^>]*)>", dom)
    return dict(re.findall(r'([\w-]+)="([^"]*)"', tag.group(1))) if tag else {}


def html_attributes(dom: str) -> dict[str, str]:
    """The attributes of the ``<html>`` tag in a dumped DOM (``data-errors`` lives there)."""
    tag = re.search(r"<html([^>]*)>", dom)
    return dict(re.findall(r'([\w-]+)="([^"]*)"', tag.group(1))) if tag else {}


def dump_dom(
    url: str, budget_ms: int | None = 3000, window: tuple[int, int] = (1280, 800)
) -> Launch:
    """The DOM after the page ran for ``budget_ms`` of virtual time.

    With ``budget_ms=None`` the page runs in real time and the DOM is printed
    after its load event (timings read off the page are then real).
    """
    budget = () if budget_ms is None else (f"--virtual-time-budget={budget_ms}",)
    return launch(url, *budget, "--dump-dom", window=window)


def screenshot(
    url: str, out: str | os.PathLike, budget_ms: int = 3000, window: tuple[int, int] = (1280, 800)
) -> Launch:
    """Save a PNG of the page after ``budget_ms`` of virtual time."""
    shot = f"--screenshot={Path(out).resolve()}"
    return launch(url, f"--virtual-time-budget={budget_ms}", shot, window=window)
