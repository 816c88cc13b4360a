"""Behaviour is unchanged by refactors: result files hash as recorded in tests/data/golden.json."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

_spec = importlib.util.spec_from_file_location("golden", Path(__file__).with_name("golden.py"))
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)


def test_result_files_are_byte_identical_to_the_golden_hashes(shipped_run):
    expected = json.loads(golden.GOLDEN.read_text())
    assert golden.hashes(shipped_run) == expected
