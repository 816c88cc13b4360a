"""Golden SHA-256 hashes of the result files: a behaviour-preservation guard for refactors.

Run ``python tests/golden.py --update`` to regenerate ``tests/data/golden.json`` after a
*deliberate* behaviour change, and say why in the commit message.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
ROOT = HERE.parent
GOLDEN = HERE / "data" / "golden.json"
FILES = ("moves.csv", "events.csv", "metrics.json")
N_RANDOM = 20


def random_workshop(i: int):
    """A small random open-floor workshop (1-4 AGVs, 1-5 tasks), drawn from seed ``i``."""
    import networkx as nx

    from workshop_sim.core.grid import GridMap
    from workshop_sim.scenario.model import AgvSpec, Scenario, SimulationSpec, TaskSpec

    rng = np.random.default_rng(1000 + i)
    rows, cols = int(rng.integers(4, 8)), int(rng.integers(4, 8))
    blocked = rng.random((rows, cols)) < 0.12
    text = "\n".join(
        "".join("#" if blocked[r, c] else "." for c in range(cols)) for r in range(rows)
    )
    grid = GridMap.from_text(text, connectivity=int(rng.choice([4, 8])))
    free = sorted(max(nx.connected_components(grid.to_graph()), key=len))
    n_agvs = int(rng.integers(1, max(2, min(4, len(free) // 4) + 1)))
    picks = rng.choice(len(free), size=n_agvs, replace=False)
    agvs = tuple(AgvSpec(f"A{k}", free[int(p)]) for k, p in enumerate(picks))
    tasks = []
    for j in range(int(rng.integers(1, 6))):
        pickup = free[int(rng.integers(len(free)))] if rng.random() < 0.5 else None
        fixed = agvs[int(rng.integers(n_agvs))].id if rng.random() < 0.3 else None
        tasks.append(
            TaskSpec(
                f"J{j}",
                dropoff=free[int(rng.integers(len(free)))],
                pickup=pickup,
                priority=int(rng.integers(0, 3)),
                release=float(rng.integers(0, 7)),
                agv=fixed,
            )
        )
    return Scenario(
        f"random{i}",
        grid,
        agvs,
        tuple(tasks),
        seed=int(rng.integers(0, 2**16)),
        simulation=SimulationSpec(until=400.0, replan_after=float(rng.choice([1.0, 3.0]))),
    )


def shipped_names() -> list[str]:
    """The name of every shipped scenario, ``scenarios/NAME.yaml``."""
    return [path.stem for path in sorted((ROOT / "scenarios").glob("*.yaml"))]


def cases():
    """``(name, scenario)`` for every shipped scenario and the random workshops."""
    from workshop_sim.scenario.load import load_scenario

    for name in shipped_names():
        yield name, load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    for i in range(N_RANDOM):
        yield f"random{i}", random_workshop(i)


def hashes(shipped: Callable[[str], Path] | None = None) -> dict[str, dict[str, str]]:
    """The hashes of every case's result files, each case run with ``plots=False``.

    ``shipped`` (a shipped scenario's name -> the folder of that run, already made) saves
    running the shipped scenarios again when the suite has run them for other tests.
    """
    from workshop_sim.run import run_scenario

    out: dict[str, dict[str, str]] = {}
    reuse = set(shipped_names()) if shipped is not None else set()
    with tempfile.TemporaryDirectory() as tmp:
        for name, scenario in cases():
            if name in reuse:
                folder = shipped(name)
            else:
                folder = Path(tmp) / name
                run_scenario(scenario, folder, plots=False)
            out[name] = {f: hashlib.sha256((folder / f).read_bytes()).hexdigest() for f in FILES}
    return out


if __name__ == "__main__":
    if "--update" in sys.argv:
        GOLDEN.write_text(json.dumps(hashes(), indent=2, sort_keys=True) + "\n")
        print(f"wrote {GOLDEN}")
