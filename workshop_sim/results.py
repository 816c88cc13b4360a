"""Writing result folders atomically and JSON deterministically."""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any


def _rounded(obj: Any, digits: int) -> Any:
    if isinstance(obj, float):
        if math.isnan(obj) or math.isinf(obj):
            return None
        return round(obj, digits) + 0.0  # + 0.0 turns -0.0 into 0.0
    if isinstance(obj, dict):
        return {str(k): _rounded(v, digits) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_rounded(v, digits) for v in obj]
    if hasattr(obj, "item"):  # numpy scalars
        return _rounded(obj.item(), digits)
    return obj


def dumps_json(obj: Any, digits: int = 6) -> str:
    """JSON with sorted keys and floats rounded to ``digits``; non-finite floats become null.

    Examples
    --------
    >>> dumps_json({"b": 1 / 3, "a": float("inf")})
    '{\\n  "a": null,\\n  "b": 0.333333\\n}\\n'
    """
    return json.dumps(_rounded(obj, digits), sort_keys=True, indent=2) + "\n"


def write_json(path: str | Path, obj: Any, digits: int = 6) -> None:
    Path(path).write_text(dumps_json(obj, digits))


@contextlib.contextmanager
def atomic_output_dir(dest: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``dest`` that becomes ``dest`` only on success.

    On an exception the temporary folder is removed and any existing ``dest``
    is left untouched, so an interrupted or failed run leaves no half-written
    results and loses no earlier ones.
    """
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f"{dest.name}.tmp-", dir=dest.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if dest.exists():
        old = Path(tempfile.mkdtemp(prefix=f"{dest.name}.old-", dir=dest.parent))
        os.replace(dest, old / dest.name)
    os.replace(tmp, dest)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
