"""The marker file that says a folder is a results folder of this tool, and what it holds.

Both the writers (:mod:`~workshop_sim.io.results`) and the lock that proves a leftover
is ours (:mod:`~workshop_sim.io.folder_lock`) read it, so it stands below both.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

#: The marker's file name inside a results folder.
MARKER = "workshop-sim.json"


def read_marker(folder: str | Path) -> dict[str, Any] | None:
    """The marker of ``folder``, or ``None`` if it has none (or not one of this tool).

    Examples
    --------
    >>> import tempfile
    >>> read_marker(tempfile.mkdtemp()) is None
    True
    """
    path = Path(folder) / MARKER
    try:
        if path.is_symlink() or not path.is_file() or path.stat().st_size > 1_000_000:
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("workshop_sim"), dict):
        return None
    files = data.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return data
