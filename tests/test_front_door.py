"""The front door: ``import workshop_sim`` is cheap and every re-exported name resolves."""

from __future__ import annotations

import subprocess
import sys

import pytest

import workshop_sim

HEAVY = ("simpy", "numpy", "networkx", "matplotlib", "pydantic", "yaml", "scipy")


def test_import_loads_no_heavy_dependency():
    code = f"import sys, workshop_sim; print([m for m in {HEAVY!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("name", [n for n in workshop_sim.__all__ if n != "__version__"])
def test_every_front_door_name_is_a_function(name):
    assert callable(getattr(workshop_sim, name))
    assert name in dir(workshop_sim)


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        workshop_sim.nope  # noqa: B018
