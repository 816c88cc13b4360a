"""Pictures of a run: time-window Gantt charts, the AGV timeline, the layout, an animation.

Importing this package is cheap: matplotlib is only imported when something
is drawn, so the command line stays fast.
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name -> submodule that defines it, imported on first use.
_LAZY = {
    "draw_time_windows": "time_windows",
    "find_overlaps": "time_windows",
    "Overlap": "time_windows",
    "TimeWindowArtists": "time_windows",
    "agv_colors": "style",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module = importlib.import_module(f"workshop_sim.plots.{_LAZY[name]}")
        return getattr(module, name)
    raise AttributeError(f"module 'workshop_sim.plots' has no attribute {name!r}")
