"""What a large map costs: ``validate`` and ``run`` on an open N x N map, side by side.

Writes an open ``--size`` x ``--size`` map (no obstacles, or ``--density``) with 2 AGVs,
2 jobs from corner to corner, A* and no coordination, and times in a child process per
command: ``validate``, ``run --no-plots`` and ``run`` (figures and replay).  Each child
reports its own CPU seconds and peak resident memory (``resource.getrusage`` of itself
and of the figure process it waits for); the parent adds the wall time.  With
``--baseline COMMIT`` the same commands run from a ``git worktree`` of that commit too,
with the map-size limits raised in the child (an older tree may refuse the map); each
tree first runs the commands once on a 20 x 20 map, so that its numba kernels are
compiled before the timed runs.  Prints a Markdown table and the load average.

Run from the repository root::

    python benchmarks/bench_large_map.py --baseline bdc82d3
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The child: raises the map-size limits before the scenario format is imported, runs one
#: command, then writes its own and its children's CPU seconds and peak memory.
CHILD = """
import json, resource, sys
from workshop_sim.core import limits
cells = int(sys.argv[1])
limits.MAX_CELLS = max(limits.MAX_CELLS, cells)
limits.MAX_MAP_FILE_BYTES = max(limits.MAX_MAP_FILE_BYTES, 2 * cells + 65536)
limits.MAX_RULE_CELLS = max(limits.MAX_RULE_CELLS, 4 * cells)
from workshop_sim.cli import main
try:
    code = main(sys.argv[3:])
finally:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime
    peak = max(own.ru_maxrss, kids.ru_maxrss) / 1024
    with open(sys.argv[2], "w") as fh:
        json.dump({"cpu_s": cpu, "peak_mb": peak}, fh)
sys.exit(code)
"""

COMMANDS = {
    "validate": ["validate"],
    "run --no-plots": ["run", "--no-plots"],
    "run": ["run"],
}


def scenario_text(size: int, density: float) -> str:
    """The benchmark's scenario: 2 AGVs and 2 jobs across an open ``size`` x ``size`` map."""
    far = size - 3
    return (
        "name: large\nseed: 1\n"
        f"map: {{random: {{rows: {size}, cols: {size}, obstacle_density: {density}}}}}\n"
        f"agvs:\n  - {{id: A1, start: [0, 0]}}\n  - {{id: A2, start: [{size - 1}, 0]}}\n"
        f"tasks:\n  - {{id: J1, pickup: [2, 2], dropoff: [{far}, {far}]}}\n"
        f"  - {{id: J2, pickup: [{far}, 2], dropoff: [2, {far}]}}\n"
        "planner: {algorithm: astar}\ncoordination: {policy: none}\n"
        "simulation: {until: 1000000}\n"
    )


def measure(
    tree: Path, command: str, scenario: Path, work: Path, cells: int, cap: float, memory: int
) -> dict:
    """One command from ``tree`` in a child: status, wall and CPU seconds, peak MB.

    The child may use ``cap`` CPU seconds and ``memory`` bytes of address space: on a
    shared machine an old tree's graph of a million cells must not take every gigabyte.
    """
    report = work / "usage.json"
    report.unlink(missing_ok=True)
    out = work / "out"
    shutil.rmtree(out, ignore_errors=True)
    argv = [*COMMANDS[command][:1], str(scenario), *COMMANDS[command][1:]]
    if argv[0] == "run":
        argv += ["--out", str(out)]
    cmd = [sys.executable, "-c", CHILD, str(cells), str(report), *argv]
    env = {**os.environ, "PYTHONPATH": str(tree)}

    def caps() -> None:
        resource.setrlimit(resource.RLIMIT_CPU, (int(cap), int(cap) + 5))
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    wall = time.perf_counter()
    try:
        done = subprocess.run(
            cmd, cwd=tree, env=env, capture_output=True, text=True, preexec_fn=caps,
            timeout=8 * cap + 60,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        return {"status": "wall limit"}
    wall = time.perf_counter() - wall
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["?"])[-1]
        if done.returncode in (-24, 152, -9):  # SIGXCPU, or SIGKILL at the hard limit
            return {"status": f"CPU cap {cap:.0f} s"}
        if "MemoryError" in done.stderr or "std::bad_alloc" in done.stderr:
            return {"status": f"memory cap {memory / 2**30:.0f} GB"}
        return {"status": last[:100]}
    return {"status": "ok", "wall_s": wall, **json.loads(report.read_text())}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=1000, help="rows and columns of the map")
    parser.add_argument("--density", type=float, default=0.0, help="obstacle density")
    parser.add_argument("--baseline", help="commit to compare with (a git worktree of it)")
    parser.add_argument("--commands", default=",".join(COMMANDS), help="comma-separated")
    parser.add_argument("--cpu-cap", type=float, default=300.0, help="CPU seconds per command")
    parser.add_argument("--memory-cap", type=float, default=8.0, help="GB per command")
    args = parser.parse_args(argv)
    commands = [c.strip() for c in args.commands.split(",")]
    unknown = [c for c in commands if c not in COMMANDS]
    if unknown:
        parser.error(f"unknown command {unknown[0]!r}; choose from {', '.join(COMMANDS)}")
    work = Path(tempfile.mkdtemp(prefix="bench-large-map-"))
    trees = [("this tree", ROOT)]
    if args.baseline:
        base = work / "baseline"
        subprocess.run(
            ["git", "worktree", "add", "--detach", str(base), args.baseline],
            cwd=ROOT, check=True, capture_output=True,
        )  # fmt: skip
        trees.append((f"baseline {args.baseline}", base))
    try:
        small, large = work / "small.yaml", work / "large.yaml"
        small.write_text(scenario_text(20, args.density))
        large.write_text(scenario_text(args.size, args.density))
        cells = args.size * args.size
        memory = int(args.memory_cap * 2**30)
        rows = []
        for label, tree in trees:
            for command in commands:  # compiles the tree's kernels
                measure(tree, command, small, work, cells, args.cpu_cap, memory)
            for command in commands:
                usage = measure(tree, command, large, work, cells, args.cpu_cap, memory)
                rows.append((label, command, usage))
    finally:
        if args.baseline:
            subprocess.run(
                ["git", "worktree", "remove", "--force", str(work / "baseline")],
                cwd=ROOT, capture_output=True,
            )  # fmt: skip
        shutil.rmtree(work, ignore_errors=True)
    print(
        f"open {args.size} x {args.size} map (density {args.density}), 2 AGVs, 2 jobs, astar, none"
    )
    print("| code | command | status | wall s | CPU s | peak MB |")
    print("|---|---|---|---:|---:|---:|")
    for label, command, r in rows:
        figures = [f"{r[k]:.1f}" if k in r else "–" for k in ("wall_s", "cpu_s")]
        peak = f"{r['peak_mb']:.0f}" if "peak_mb" in r else "–"
        print(f"| {label} | `{command}` | {r['status']} | {figures[0]} | {figures[1]} | {peak} |")
    print("load average: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
