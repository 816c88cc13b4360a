"""Shared fixtures."""

from __future__ import annotations

import fcntl
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).parent.parent
SCENARIOS = ROOT / "scenarios"


@pytest.fixture
def data_dir() -> Path:
    return DATA


@pytest.fixture
def energy_honoured(monkeypatch):
    """The policy ``none`` models batteries and failures while the test runs, so that a
    hand-written folder with them (``run.testing.write_energy_corridor``) loads back."""
    import dataclasses

    from workshop_sim.policies import registry

    saved = registry.POLICIES["none"]
    entry = dataclasses.replace(saved, features=saved.features | {"battery", "failures"})
    monkeypatch.setitem(registry.POLICIES, "none", entry)


def _shared_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # Under pytest-xdist each worker has its own base temporary folder inside the session's:
    # the session's is the one they share.
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shipped-runs"
    root.mkdir(exist_ok=True)
    return root


@pytest.fixture(scope="session")
def shipped_run(tmp_path_factory) -> Callable[[str], Path]:
    """The results folder of the shipped scenario ``scenarios/NAME.yaml``, as
    ``run_scenario(load_scenario(path), folder, plots=False)`` writes it.

    Several test files check the same runs of the shipped scenarios (the golden hashes,
    every scenario completing clean, every deadlock kinded): each is simulated once per
    test session, by whichever worker asks first, while the others wait for it under a
    lock.  Read the folder; never write into it (copy it first): a test takes it as
    ``shipped_run("four_way_crossing") / "moves.csv"``.
    """
    root = _shared_root(tmp_path_factory)

    def folder(name: str) -> Path:
        from workshop_sim.run import run_scenario
        from workshop_sim.scenario.load import load_scenario

        out = root / name
        with open(root / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not out.is_dir():
                # Written aside and renamed, so a run that fails leaves nothing that looks done.
                part = root / f"{name}.part-{os.getpid()}"
                shutil.rmtree(part, ignore_errors=True)
                run_scenario(load_scenario(SCENARIOS / f"{name}.yaml"), part, plots=False)
                part.rename(out)
        return out

    return folder
