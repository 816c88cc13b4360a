"""Explicit, reproducible randomness: one root seed, many independent streams."""

from __future__ import annotations

import zlib

import numpy as np


def _key(part: int | str) -> int:
    # Strings are hashed stably (crc32) so that stream keys do not depend on PYTHONHASHSEED.
    return part if isinstance(part, int) else zlib.crc32(part.encode())


def derive_rng(root: int, *keys: int | str) -> np.random.Generator:
    """A ``Generator`` for the stream named by ``keys`` under the root seed.

    The same ``(root, keys)`` always gives the same stream, and different keys
    give statistically independent streams.

    Examples
    --------
    >>> a = derive_rng(7, "plan", 3).random()
    >>> b = derive_rng(7, "plan", 3).random()
    >>> a == b, a == derive_rng(7, "plan", 4).random()
    (True, False)
    """
    seq = np.random.SeedSequence(entropy=root, spawn_key=tuple(_key(k) for k in keys))
    return np.random.default_rng(seq)
