"""``results.csv`` of a sweep: one row per finished run, appended and flushed as runs finish.

The columns are ``run_id``, the factor columns, ``replication``, ``seed``,
``status`` (``ok`` or ``error``), ``message`` (the error), then every scalar
metric.  Factor levels and messages are kept data for spreadsheets (a
leading ``'`` before ``= + - @``).  Each row is written with one ``write``
and flushed to disk, so a killed sweep keeps every row it finished; a torn
last line (a kill in the middle of a write) is dropped when the sweep
resumes.  When a row brings a
metric no earlier row had (the first successful run after errors), the file
is rewritten with the wider header, atomically.  A finished sweep rewrites it
sorted by ``run_id``, so the same sweep gives the same file whatever the
executor and the order the runs finished in.  ``--resume`` runs again every
run whose row says ``status=error``, replacing that row.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from workshop_sim.core.errors import Diagnostic, UserError
from workshop_sim.io.results import atomic_file, csv_line, spreadsheet_safe, write_marker
from workshop_sim.sweep.design import Run, Sweep

FILE_NAME = "results.csv"

#: The ``status`` of a row: the run finished, or it raised (and runs again on ``--resume``).
STATUSES = ("ok", "error")


def fixed_columns(sweep: Sweep) -> list[str]:
    """The columns before the metrics."""
    return ["run_id", *sweep.factor_keys, "replication", "seed", "status", "message"]


def cell_text(value: Any) -> str:
    """A value as written in the CSV: floats with 6 decimals, NaN as an empty cell.

    Examples
    --------
    >>> cell_text(1 / 3), cell_text(float("nan")), cell_text(4), cell_text("ok")
    ('0.333333', '', '4', 'ok')
    """
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6f}"
    return str(value)


def run_row(
    sweep: Sweep, run: Run, metrics: dict[str, Any] | None, error: str = ""
) -> dict[str, str]:
    """The row of ``run``: its metrics, or ``status=error`` and the ``error`` message."""
    row = {
        "run_id": str(run.run_id),
        **run.level_texts(),
        "replication": str(run.replication),
        "seed": str(run.seed),
        "status": "ok" if metrics is not None else "error",
        # One line per row: a message never breaks the table, nor becomes a formula.
        "message": spreadsheet_safe(" ".join(error.split())),
    }
    for k, v in (metrics or {}).items():
        if k not in row:
            row[k] = cell_text(v)
    return row


def _line(columns: Sequence[str], row: dict[str, str]) -> str:
    return csv_line(row.get(c, "") for c in columns)


class ResultsFile:
    """The ``results.csv`` being written; ``rows`` holds every row, old and new."""

    def __init__(self, path: Path, columns: list[str], rows: list[dict[str, str]]) -> None:
        self.path = path
        self.columns = columns
        self.rows = rows

    @classmethod
    def create(cls, path: Path, sweep: Sweep) -> ResultsFile:
        """A new ``results.csv``, written when the first run finishes (or by :meth:`finish`)."""
        return cls(path, fixed_columns(sweep), [])

    @classmethod
    def resume(cls, path: Path, sweep: Sweep) -> ResultsFile:
        """Open an existing ``results.csv`` of this sweep, checking each row against the plan."""
        raw = path.read_bytes()
        end = raw.rfind(b"\n") + 1
        if end < len(raw):  # a row torn by a kill: it will run again
            with path.open("r+b") as fh:
                fh.truncate(end)
        text = raw[:end].decode("utf-8")
        reader = csv.DictReader(io.StringIO(text))
        columns = list(reader.fieldnames or [])
        fixed = fixed_columns(sweep)
        name = str(path)
        if columns[: len(fixed)] != fixed:
            raise UserError(
                [
                    Diagnostic(
                        name,
                        1,
                        1,
                        "columns",
                        f"expected {','.join(fixed)},... for this "
                        "sweep file; it belongs to another sweep: choose a new --out",
                    )
                ]
            )
        by_id = {str(r.run_id): r for r in sweep.runs}
        rows = []
        seen: set[str] = set()
        for n, row in enumerate(reader, start=2):
            run = by_id.get(row["run_id"])
            expected = None if run is None else run_row(sweep, run, {})
            fields = ("run_id", *sweep.factor_keys, "replication", "seed")
            if expected is None or any(row[c] != expected[c] for c in fields):
                raise UserError(
                    [
                        Diagnostic(
                            name,
                            n,
                            1,
                            "run_id",
                            f"run {row['run_id']} does not match "
                            "this sweep file (factors, replication or seed differ); "
                            "choose a new --out",
                        )
                    ]
                )
            if row["run_id"] in seen:
                raise UserError([Diagnostic(name, n, 1, "run_id", "run listed twice")])
            if row["status"] not in STATUSES:
                problem = f"expected ok or error, got {row['status']!r}"
                raise UserError([Diagnostic(name, n, 1, "status", problem)])
            seen.add(row["run_id"])
            rows.append({k: v for k, v in row.items() if k is not None})
        # A run recorded as an error is not a result: it runs again (the row goes at once,
        # so that a killed resume never finds it listed twice).
        kept = [r for r in rows if r["status"] == "ok"]
        results = cls(path, columns, kept)
        if len(kept) < len(rows):
            results._rewrite()
        return results

    @property
    def finished(self) -> set[int]:
        """The ids of the runs that have a row."""
        return {int(r["run_id"]) for r in self.rows}

    def add(self, row: dict[str, str]) -> None:
        """Record one finished run: appended and flushed, or the file rewritten if it widens."""
        self.rows.append(row)
        new = [k for k in row if k not in self.columns]
        if new or not self.path.exists():
            self.columns += new
            self._rewrite()
            return
        with self.path.open("a", encoding="utf-8", newline="") as fh:
            fh.write(_line(self.columns, row))
            fh.flush()
            os.fsync(fh.fileno())

    def finish(self) -> None:
        """Rewrite the file sorted by ``run_id`` (the same file whatever the finishing order)."""
        self.rows.sort(key=lambda r: int(r["run_id"]))
        self._rewrite()

    def _rewrite(self) -> None:
        if not self.path.parent.exists():
            self.path.parent.mkdir(parents=True)
        if not self.path.exists():
            write_marker(self.path.parent, [self.path.name], "running", "sweep")
        with atomic_file(self.path, durable=True) as fh:
            fh.write(_line(self.columns, dict(zip(self.columns, self.columns, strict=True))))
            for row in self.rows:
                fh.write(_line(self.columns, row))
