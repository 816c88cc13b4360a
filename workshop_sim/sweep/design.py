"""The sweep file: which scenario, which factors, how many replications, which seed.

A sweep file is YAML, checked like a scenario (same loader, same marks, same
``FILE:LINE:COL: key: message`` errors)::

    scenario: workshop.yaml     # relative to the sweep file
    replications: 10
    seed: 42
    set:                        # optional fixed overrides, as --set
      simulation.until: 2000
    factors:
      coordination.policy: [none, load-balancing]
      fleet.count: [4, 6, 8]

The runs are the cartesian product of the factor levels (the first factor
varies slowest), each replicated.  Replication ``k`` of every combination uses
the same seed, the ``k``-th child of ``SeedSequence(seed)`` (common random
numbers, so that comparisons are paired).  :func:`load_sweep` checks every
resulting scenario before anything runs: a bad factor value is reported at its
place in the sweep file, a problem that only one combination has says which.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field, ValidationError

from workshop_sim.core.errors import Diagnostic, UserError
from workshop_sim.core.limits import ID_RULE, is_identifier
from workshop_sim.io.results import spreadsheet_safe
from workshop_sim.scenario.load import EXTENSION, _read, check_marked, schema_problems
from workshop_sim.scenario.marks import KeyPath, MarkedDocument, compose, graft, split_key
from workshop_sim.scenario.schema import Identifier, _Section

#: At most this many runs in one sweep (factor combinations x replications).
MAX_RUNS = 10_000

#: At most this many problems are listed; the rest are counted.
MAX_PROBLEMS = 50

#: Scenario keys a sweep sets itself, so they cannot be factors.
RESERVED_KEYS = ("seed",)

#: Where the scenario a run simulates is said to come from (it is plain data, already checked).
RUN_FILE = "<sweep run>"


class SweepDoc(_Section):
    """A sweep file as written in YAML."""

    scenario: Annotated[str, Field(min_length=1, description="scenario file, relative to this")]
    name: Identifier | None = Field(
        default=None, description="names the default folder sweeps/NAME (default: the file name)"
    )
    description: str | None = None
    replications: Annotated[int, Field(ge=1, le=MAX_RUNS)] = 1
    seed: Annotated[int, Field(ge=0)] = 0
    set_: dict[str, Any] = Field(
        default_factory=dict, alias="set", description="fixed overrides, dotted.key: value"
    )
    factors: dict[str, Annotated[list[Any], Field(min_length=1)]] = Field(
        default_factory=dict, description="dotted.key: [levels]; runs are their product"
    )


@dataclass(frozen=True)
class Run:
    """One simulation of a sweep: a factor combination and a replication.

    ``run_id`` numbers the runs in cartesian order, replications innermost.
    """

    run_id: int
    combination: int
    replication: int
    seed: int
    levels: tuple[tuple[str, Any], ...]

    def level_texts(self) -> dict[str, str]:
        """The factor levels as written in ``results.csv``."""
        return {k: level_text(v) for k, v in self.levels}


@dataclass(frozen=True)
class Sweep:
    """A checked sweep: its runs and, per factor combination, the scenario document to run.

    ``documents[c]`` is plain data (map files inlined as grids, so a worker on
    another machine needs no files); a run simulates it with its own seed.
    """

    name: str
    file: str
    scenario_file: str
    factors: tuple[tuple[str, tuple[Any, ...]], ...]
    replications: int
    seed: int
    seeds: tuple[int, ...]
    documents: tuple[dict[str, Any], ...]
    runs: tuple[Run, ...]
    random_sources: tuple[str, ...]
    overrides: dict[str, Any]
    note: str = ""

    @property
    def factor_keys(self) -> list[str]:
        return [k for k, _ in self.factors]

    def task(self, run: Run) -> tuple[dict[str, Any], int]:
        """The arguments ``(scenario, seed)`` of the run function for ``run``."""
        return self.documents[run.combination], run.seed

    def settings(self) -> dict[str, Any]:
        """What defines the sweep, for ``run.json``."""
        return {
            "name": self.name,
            "sweep_file": self.file,
            "scenario_file": self.scenario_file,
            "factors": {k: list(v) for k, v in self.factors},
            "set": self.overrides,
            "replications": self.replications,
            "seed": self.seed,
            "seeds": list(self.seeds),
            "runs": len(self.runs),
            "random_sources": list(self.random_sources),
        }


def level_text(value: Any) -> str:
    """A factor level as written in the CSV files: strings kept data, anything else as JSON.

    A string that a spreadsheet would read as a formula gets a leading ``'``
    (:func:`workshop_sim.io.results.spreadsheet_safe`); this is the one text of a
    level, so ``results.csv``, ``summary.csv`` and ``--resume`` agree on it.

    Examples
    --------
    >>> level_text("none"), level_text(4), level_text(True), level_text([1, 2])
    ('none', '4', 'true', '[1, 2]')
    >>> level_text("=cmd|' /C calc'!A0"), level_text("-2+3"), level_text(-2)
    ("'=cmd|' /C calc'!A0", "'-2+3", '-2')
    """
    return spreadsheet_safe(value) if isinstance(value, str) else json.dumps(value)


def replication_seeds(seed: int, replications: int) -> tuple[int, ...]:
    """One seed per replication: the children of ``SeedSequence(seed)``, as 63-bit integers.

    Examples
    --------
    >>> a = replication_seeds(42, 3)
    >>> len(set(a)), a == replication_seeds(42, 3), a[:2] == replication_seeds(42, 2)
    (3, True, True)
    """
    children = np.random.SeedSequence(seed).spawn(replications)
    return tuple(int(c.generate_state(1, np.uint64)[0] >> 1) for c in children)


def _with_context(problem: Diagnostic, levels: Sequence[tuple[str, Any]]) -> Diagnostic:
    if not levels:
        return problem
    where = ", ".join(f"{k}={level_text(v)}" for k, v in levels)
    return Diagnostic(
        problem.file, problem.line, problem.col, problem.key, f"{problem.message} (with {where})"
    )


def _inline_map(data: dict[str, Any], base_dir: Path) -> None:
    # A worker on another machine cannot read the map file: send the grid itself.
    from workshop_sim.io.movingai import read_map

    m = data.get("map")
    if isinstance(m, dict) and isinstance(m.get("file"), str):
        path = Path(m["file"]).expanduser()
        grid = read_map(path if path.is_absolute() else base_dir / path)
        m.pop("file")
        m["grid"] = grid.to_text()


class _Checker:
    """Builds and checks every scenario of a sweep, collecting bounded, de-duplicated problems."""

    def __init__(self, sweep: MarkedDocument, base: MarkedDocument, base_dir: Path) -> None:
        self.sweep = sweep
        self.base = base
        self.base_dir = base_dir
        self.problems: list[Diagnostic] = []
        self._seen: set[tuple[str, int, int, str, str]] = set()
        self.dropped = 0

    def report(self, problems: Sequence[Diagnostic], levels: Sequence[tuple[str, Any]]) -> None:
        for p in problems:
            key = (p.file, p.line, p.col, p.key, p.message)
            if key in self._seen:
                continue
            self._seen.add(key)
            if len(self.problems) < MAX_PROBLEMS:
                # Context helps where the message is not on the factor value itself.
                on_factor = p.file == self.sweep.file
                self.problems.append(p if on_factor else _with_context(p, levels))
            else:
                self.dropped += 1

    def document(
        self, sets: Sequence[tuple[KeyPath, str, Any]], seed: int | None
    ) -> MarkedDocument | None:
        """The base scenario with ``(sweep path, dotted key, value)`` grafted on, and ``seed``."""
        doc = self.base.copy()
        if not isinstance(doc.data, dict):
            return doc
        for source_path, key, value in sets:
            key_mark = self.sweep.key_mark(source_path[:2])
            try:
                path = tuple(split_key(key, doc.data))
            except ValueError as exc:
                self.report([key_mark.diagnostic(key, str(exc))], ())
                return None
            problem = graft(doc, path, value, self.sweep, source_path, key_mark)
            if problem:
                self.report([key_mark.diagnostic(key, problem)], ())
                return None
        if seed is not None:
            doc.data["seed"] = seed
            mark = self.sweep.value_mark(("seed",))
            doc.values[("seed",)] = doc.keys[("seed",)] = mark
        return doc

    def check(self, doc: MarkedDocument, levels: Sequence[tuple[str, Any]]):
        scenario, problems = check_marked(doc, self.base_dir)
        self.report(problems, levels)
        return scenario


def _factor_problems(doc: SweepDoc, marked: MarkedDocument) -> list[Diagnostic]:
    out = []
    keys = list(doc.factors) + list(doc.set_)
    for section, mapping in (("factors", doc.factors), ("set", doc.set_)):
        for key in mapping:
            where = marked.key_mark((section, key))
            parts = key.split(".")
            if key in RESERVED_KEYS:
                out.append(
                    where.diagnostic(
                        (section, key),
                        "the sweep sets the scenario seed itself; use replications and seed",
                    )
                )
            elif any(not p for p in parts):
                out.append(where.diagnostic((section, key), "expected a dotted.key"))
            elif any(other != key and other.startswith(key + ".") for other in keys):
                out.append(
                    where.diagnostic((section, key), "overlaps another factor or set key inside it")
                )
            elif section == "set" and key in doc.factors:
                out.append(where.diagnostic((section, key), "is also a factor"))
    for key, levels in doc.factors.items():
        seen: dict[str, int] = {}
        for i, level in enumerate(levels):
            text = level_text(level)
            if not text.isascii() and not _encodes(text):
                problem = "is not valid text: a lone surrogate from a \\u escape"
                out.append(marked.at(("factors", key, i), problem))
                continue
            if text in seen:
                out.append(
                    marked.at(
                        ("factors", key, i), f"level {text} is listed twice (item {seen[text]})"
                    )
                )
            seen.setdefault(text, i)
    return out


def _encodes(text: str) -> bool:
    # A YAML "\ud800" escape gives a string that no UTF-8 file can hold (results.csv is one).
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def load_sweep(path: str | Path) -> Sweep:
    """Read and check the sweep file at ``path`` and every scenario it makes.

    Raises
    ------
    UserError
        With every problem found (at most :data:`MAX_PROBLEMS`), each
        ``FILE:LINE:COL: dotted.key: message``.

    Examples
    --------
    >>> import os, tempfile
    >>> d = tempfile.mkdtemp()
    >>> _ = open(os.path.join(d, "s.yaml"), "w").write(
    ...     "name: s\\nmap: {grid: '....'}\\nfleet: {count: 1, homes: [[0, 0], [0, 3]]}\\n"
    ...     "generated_tasks: {rate: 1, count: 2, to: [[0, 2]]}\\n")
    >>> _ = open(os.path.join(d, "w.yaml"), "w").write(
    ...     "scenario: s.yaml\\nreplications: 2\\nfactors:\\n  fleet.count: [1, 2]\\n")
    >>> sweep = load_sweep(os.path.join(d, "w.yaml"))
    >>> [(r.run_id, r.levels, r.replication) for r in sweep.runs][:3]
    [(0, (('fleet.count', 1),), 0), (1, (('fleet.count', 1),), 1), (2, (('fleet.count', 2),), 0)]
    >>> sweep.runs[0].seed == sweep.runs[2].seed, sweep.random_sources
    (True, ('generated_tasks',))
    >>> _ = open(os.path.join(d, "w.yaml"), "w").write(
    ...     "scenario: s.yaml\\nfactors:\\n  fleet.count: [1, 3]\\n")
    >>> load_sweep(os.path.join(d, "w.yaml"))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    workshop_sim.core.errors.UserError: ...w.yaml:3:20: fleet.count: 3 AGVs need 3 home cells, ...
    """
    path = Path(path)
    text = _read(path)
    if isinstance(text, Diagnostic):
        raise UserError([text])
    marked = compose(text, str(path))
    if marked.problems:
        raise UserError(marked.problems)
    if not isinstance(marked.data, dict):
        raise UserError([marked.at((), "expected a mapping with scenario, factors, ...")])
    try:
        doc = SweepDoc.model_validate(marked.data)
    except ValidationError as exc:
        raise UserError(schema_problems(exc, marked, SweepDoc)) from None
    problems = _factor_problems(doc, marked)
    name = doc.name or path.stem.removesuffix(".sweep")
    if doc.name is None and not is_identifier(name):
        problems.append(
            Diagnostic(
                str(path),
                1,
                1,
                "name",
                f"the sweep is named after its file, {name!r}, and a name {ID_RULE}; "
                "add a name: line",
            )
        )
    n_runs = doc.replications
    for levels in doc.factors.values():
        n_runs *= len(levels)
    if n_runs > MAX_RUNS:
        problems.append(
            marked.at(
                ("factors",) if doc.factors else ("replications",),
                f"{n_runs} runs; a sweep has at most {MAX_RUNS}",
                on_key=True,
            )
        )
    if problems:
        raise UserError(problems)

    scenario_path = Path(doc.scenario).expanduser()
    if not scenario_path.is_absolute():
        scenario_path = path.parent / scenario_path
    scenario_text = _read(scenario_path)
    if isinstance(scenario_text, Diagnostic):
        raise UserError(
            [marked.at(("scenario",), f"scenario file {doc.scenario!r}: {scenario_text.message}")]
        )
    base = compose(scenario_text, str(scenario_path))
    if base.problems:
        raise UserError(base.problems)
    checker = _Checker(marked, base, scenario_path.parent)
    fixed = [(("set", k), k, v) for k, v in doc.set_.items()]
    seeds = replication_seeds(doc.seed, doc.replications)
    keys = list(doc.factors)
    documents: list[dict[str, Any]] = []
    runs: list[Run] = []
    sources: set[str] = set()
    for choice in itertools.product(*(range(len(v)) for v in doc.factors.values())):
        levels = tuple((k, doc.factors[k][i]) for k, i in zip(keys, choice, strict=True))
        sets = fixed + [
            (("factors", k, i), k, doc.factors[k][i]) for k, i in zip(keys, choice, strict=True)
        ]
        first = checker.document(sets, seeds[0])
        if first is None:
            continue
        scenario = checker.check(first, levels)
        if scenario is None:
            continue
        sources.update(scenario.random_sources)
        # Tasks and maps drawn from the seed at load time: check the scenario of every seed.
        if {"generated_tasks", "map.random"} & set(scenario.random_sources):
            for seed in seeds[1:]:
                other = checker.document(sets, seed)
                if other is not None:
                    checker.check(other, levels)
        data = first.data
        data.pop("seed", None)
        data = {
            k: v for k, v in data.items() if not (isinstance(k, str) and k.startswith(EXTENSION))
        }
        _inline_map(data, scenario_path.parent)
        documents.append(data)
        for k, seed in enumerate(seeds):
            runs.append(Run(len(runs), len(documents) - 1, k, seed, levels))
    if checker.problems:
        more = [f"... and {checker.dropped} more problems"] if checker.dropped else []
        # The sweep file's own lines first, then the scenario's, each in file order.
        ordered = sorted(checker.problems, key=lambda p: (p.file != str(path), p.line, p.col))
        raise UserError([*ordered, *more])
    note = ""
    if not sources and doc.replications > 1:
        # Replications of a deterministic scenario are copies, not samples: run each once.
        note = (
            f"the scenario has no randomness (listed tasks, a fixed map, a deterministic "
            f"planner), so its {doc.replications} replications would be identical; "
            "each combination runs once"
        )
        once = [r for r in runs if r.replication == 0]
        runs = [Run(i, r.combination, 0, r.seed, r.levels) for i, r in enumerate(once)]
    return Sweep(
        name=name,
        file=str(path),
        scenario_file=str(scenario_path),
        factors=tuple((k, tuple(v)) for k, v in doc.factors.items()),
        replications=doc.replications,
        seed=doc.seed,
        seeds=seeds,
        documents=tuple(documents),
        runs=tuple(runs),
        random_sources=tuple(sorted(sources)),
        overrides=dict(doc.set_),
        note=note,
    )


__all__ = ["MAX_RUNS", "Run", "Sweep", "SweepDoc", "level_text", "load_sweep", "replication_seeds"]
