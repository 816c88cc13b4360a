"""Result folders that never destroy: a marker, a lock, atomic replacement; deterministic JSON.

A results folder written by this tool carries a marker file, :data:`MARKER`
(``workshop-sim.json``), holding the format key ``workshop_sim`` and the names
of the files the tool wrote there.  The rules that follow from it, in one home:

* ``--out`` may replace only an empty folder or an earlier results folder whose
  every entry is listed in its marker.  A file, a symbolic link, a folder with
  anything else in it, the current folder or one holding the scenario file is
  refused with :class:`OutputRefusedError` (exit 2 and a hint) -- before the
  simulation starts, because the commands call :func:`reserve_output` first.
* The marker records the folder's kind (:data:`KINDS`: ``run``, ``compare``,
  ``sweep``, ``reproduce``, ``mapf``); a results folder is replaced only by a
  writer of its own kind, so ``run --out`` at a sweep folder is refused.
* A lock file ``.NAME.lock`` beside the destination makes a second concurrent
  writer into the same place fail at once instead of silently winning
  (:mod:`workshop_sim.io.folder_lock`: a path there that is not a lock of
  this tool is refused, never followed or removed).
* Leftovers of dead runs (``NAME.tmp-*`` being written, ``NAME.old-*`` being
  swapped out) are removed, or the earlier results restored, by the next
  writer into the same place -- only those that carry the proof of the dead
  writer's lock; a folder merely named like one is never touched.
* Folders are created with ``os.mkdir`` and files with mode ``0o666``, so the
  user's umask applies.

Examples
--------
>>> import tempfile
>>> base = Path(tempfile.mkdtemp())
>>> with atomic_output_dir(base / "out", kind="run") as tmp:
...     _ = (tmp / "a.txt").write_text("hello")
>>> sorted(p.name for p in (base / "out").iterdir())
['a.txt', 'workshop-sim.json']
>>> _ = (base / "mine.txt").write_text("precious")
>>> with atomic_output_dir(base / "mine.txt", kind="run") as tmp:  # doctest: +ELLIPSIS
...     pass
Traceback (most recent call last):
...
workshop_sim.io.results.OutputRefusedError: ...mine.txt: is a file; ...
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import json
import math
import os
import secrets
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from workshop_sim import __version__
from workshop_sim.core.errors import UserError
from workshop_sim.io.folder_lock import PROOF, FolderLock, LockRefusedError
from workshop_sim.io.marker import MARKER, read_marker

#: The marker file of a results folder.

#: Version of the results-folder layout recorded in the marker.
FORMAT = 1

#: The hint given with every refusal.
HINT = "choose another --out, or move it away yourself"

#: The kinds of results folder, each written by one command; one never replaces another.
KINDS = ("run", "compare", "sweep", "reproduce", "mapf")

# Markers before kinds were recorded said "results": the kind follows from a file only
# that kind writes.
_LEGACY_KIND_FILES = (
    ("results.csv", "sweep"),
    ("compare.csv", "compare"),
    ("deadlocks.csv", "run"),
    ("example.json", "reproduce"),
    ("table1.csv", "reproduce"),
    ("table2.csv", "reproduce"),
    ("moves.csv", "mapf"),
)


class OutputRefusedError(UserError):
    """The destination holds something this tool did not write, or is being written."""


class OutputError(UserError):
    """The file system refused to let the results be written (full disk, permissions, ...)."""


def _rounded(obj: Any, digits: int | None) -> Any:
    """``obj`` ready for JSON: floats rounded to ``digits`` (kept exact if ``None``)."""
    if isinstance(obj, float):
        if math.isnan(obj) or math.isinf(obj):
            return None
        return (obj if digits is None else round(obj, digits)) + 0.0  # + 0.0: -0.0 -> 0.0
    if isinstance(obj, dict):
        return {str(k): _rounded(v, digits) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_rounded(v, digits) for v in obj]
    if hasattr(obj, "item"):  # numpy scalars
        return _rounded(obj.item(), digits)
    return obj


def dumps_json(obj: Any, digits: int = 6, exact: Iterable[str] = ()) -> str:
    """JSON with sorted keys and floats rounded to ``digits``; non-finite floats become null.

    The floats under the top-level keys ``exact`` are written in full instead
    (the shortest text that reads back as the same float), e.g. the resolved
    scenario in ``metrics.json``, which must read back as it was run.  A float
    with at most ``digits`` decimals is written the same either way.

    Examples
    --------
    >>> dumps_json({"b": 1 / 3, "a": float("inf")})
    '{\\n  "a": null,\\n  "b": 0.333333\\n}\\n'
    >>> print(dumps_json({"scenario": {"speed": 1.4e-06}, "t": 0.25}, exact=["scenario"]))
    {
      "scenario": {
        "speed": 1.4e-06
      },
      "t": 0.25
    }
    <BLANKLINE>
    """
    keep = set(exact)
    if keep and isinstance(obj, dict):
        data = {str(k): _rounded(v, None if k in keep else digits) for k, v in obj.items()}
    else:
        data = _rounded(obj, digits)
    return json.dumps(data, sort_keys=True, indent=2) + "\n"


def write_json(path: str | Path, obj: Any, digits: int = 6, exact: Iterable[str] = ()) -> None:
    """Write :func:`dumps_json` of ``obj`` to ``path``."""
    Path(path).write_text(dumps_json(obj, digits, exact))


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a new empty file beside ``path`` that replaces ``path`` if the block succeeds.

    The temporary name is its own (``.NAME.tmp-XXXXXXXX``, created
    exclusively, never following a link), so concurrent writers never share
    one, a reader never sees half a file, and a user's file beside it is never
    touched.  It is created with mode ``0o666``, so the user's umask applies.
    On an exception it is removed.  For writers that want a path (an image
    library); others use :func:`atomic_file`.
    """
    path = Path(path)
    while True:
        tmp = path.with_name(f".{path.name}.tmp-{secrets.token_hex(4)}")
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_WRONLY, 0o666))
            break
        except FileExistsError:
            continue
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


@contextlib.contextmanager
def atomic_file(path: str | Path, binary: bool = False, durable: bool = False) -> Iterator[IO]:
    """Yield a file that replaces ``path`` when the block ends without an exception.

    Written under a temporary name of its own, see :func:`atomic_path`.
    ``durable`` flushes it to disk before the rename.  Text files are UTF-8
    with newlines as written.

    Examples
    --------
    >>> import stat, tempfile
    >>> d = Path(tempfile.mkdtemp())
    >>> old = os.umask(0o022)
    >>> with atomic_file(d / "a.csv") as fh:
    ...     _ = fh.write("x,y\\n")
    >>> _ = os.umask(old)
    >>> (d / "a.csv").read_text(), oct(stat.S_IMODE((d / "a.csv").stat().st_mode))
    ('x,y\\n', '0o644')
    >>> [p.name for p in d.iterdir()]
    ['a.csv']
    """
    with atomic_path(path) as tmp:
        fd = os.open(tmp, os.O_WRONLY | os.O_NOFOLLOW | os.O_TRUNC)
        options = {} if binary else {"encoding": "utf-8", "newline": ""}
        with os.fdopen(fd, "wb" if binary else "w", **options) as fh:
            yield fh
            if durable:
                fh.flush()
                os.fsync(fh.fileno())


#: Leading characters that make a spreadsheet read a cell as a formula (OWASP "CSV injection").
FORMULA_CHARS = ("=", "+", "-", "@", "\t", "\r")


def spreadsheet_safe(text: str) -> str:
    """A free-text CSV value that stays data: a ``'`` is put before a leading ``= + - @``.

    This is the OWASP advice for CSV files that may be opened in a spreadsheet.
    Only free text (error messages, names) goes through it; numbers, ids
    (see :data:`workshop_sim.core.limits.ID_PATTERN`) and the trace's ``key=value``
    details cannot start with these characters.

    Examples
    --------
    >>> spreadsheet_safe("=cmd|' /C calc'!A0"), spreadsheet_safe("ValueError: boom")
    ("'=cmd|' /C calc'!A0", 'ValueError: boom')
    """
    return "'" + text if text.startswith(FORMULA_CHARS) else text


def csv_line(values: Iterable[Any]) -> str:
    """One CSV row ending in ``\\n``, any field holding a line break (``\\r`` too) quoted.

    With ``lineterminator="\\n"`` the csv module leaves a lone ``\\r`` unquoted, and
    every reader then sees two rows; quoting is decided here as for ``\\r\\n``.

    Examples
    --------
    >>> csv_line(["a", "b\\rc", 1])
    'a,"b\\rc",1\\n'
    """
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\r\n").writerow(values)
    return buf.getvalue()[:-2] + "\n"


# -- the marker ----------------------------------------------------------------


def _marker(files: Iterable[str], state: str, kind: str) -> dict[str, Any]:
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    return {
        "workshop_sim": {"format": FORMAT, "kind": kind},
        "version": __version__,
        "state": state,
        "files": sorted(set(files) - {MARKER, PROOF}),
    }


def folder_kind(marker: dict[str, Any]) -> str | None:
    """The kind of the results folder whose marker is ``marker`` (``None`` if unknown).

    Examples
    --------
    >>> folder_kind({"workshop_sim": {"kind": "sweep"}, "files": []})
    'sweep'
    >>> folder_kind({"workshop_sim": {"kind": "results"}, "files": ["moves.csv", "deadlocks.csv"]})
    'run'
    """
    kind = marker["workshop_sim"].get("kind")
    if kind in KINDS:
        return kind
    files = set(marker["files"])
    return next((k for name, k in _LEGACY_KIND_FILES if name in files), None)


def write_marker(folder: str | Path, names: Iterable[str], state: str, kind: str) -> None:
    """Mark ``folder`` as a results folder holding ``names`` (for writers that fill it in place).

    A sweep appends to ``results.csv`` run by run instead of writing a temporary
    folder, so it marks its folder itself, listing what it has written so far.

    Examples
    --------
    >>> import tempfile
    >>> d = tempfile.mkdtemp()
    >>> write_marker(d, ["results.csv"], "running", "sweep")
    >>> read_marker(d)["files"], read_marker(d)["state"], folder_kind(read_marker(d))
    (['results.csv'], 'running', 'sweep')
    """
    _write_atomically(Path(folder) / MARKER, dumps_json(_marker(names, state, kind)))


def record_outputs(folder: str | Path, names: Iterable[str]) -> None:
    """Add ``names`` to the marker of results folder ``folder`` (after ``plot`` redraws).

    A folder without a marker is left as it is.
    """
    marker = read_marker(folder)
    if marker is None:
        return
    marker["files"] = sorted(set(marker["files"]) | set(names))
    _write_atomically(Path(folder) / MARKER, dumps_json(marker))


def refuse_foreign_files(folder: str | Path, names: Iterable[str]) -> None:
    """Refuse to overwrite any of ``names`` in ``folder`` unless its marker lists it as ours.

    Raises
    ------
    OutputRefusedError
        One of ``names`` exists and this tool did not write it.

    Examples
    --------
    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp())
    >>> refuse_foreign_files(d, ["gantt.png"])
    >>> _ = (d / "gantt.png").write_text("mine")
    >>> refuse_foreign_files(d, ["gantt.png"])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    workshop_sim.io.results.OutputRefusedError: .../gantt.png: exists and was not written by ...
    """
    marker = read_marker(folder)
    ours = set(marker["files"]) if marker is not None else set()
    for name in names:
        path = Path(folder) / name
        if name not in ours and (path.exists() or path.is_symlink()):
            raise OutputRefusedError(
                f"{path}: exists and was not written by workshop-sim (not in {MARKER}); "
                "not overwritten; move it away, or work on a copy of the folder"
            )


def _write_atomically(path: Path, text: str) -> None:
    with atomic_file(path) as fh:
        fh.write(text)


def _foreign_entry(folder: Path) -> str | None:
    """The first entry of ``folder`` that this tool did not write, if any."""
    entries = sorted(os.listdir(folder))
    if not entries:
        return None
    marker = read_marker(folder)
    if marker is None:
        return entries[0] if entries != [MARKER] else MARKER
    ours = {*marker["files"], MARKER}
    return next((e for e in entries if e not in ours), None)


#: Where results go when no ``--out`` is given: ``results/NAME``.
RESULTS_ROOT = Path("results")


def default_output(name: str) -> Path:
    """``results/NAME`` for a scenario or target ``name``, which must be an identifier.

    The identifier rule (:data:`workshop_sim.core.limits.ID_PATTERN`) keeps the path
    inside ``results/``: no ``/``, no leading ``.``.

    Examples
    --------
    >>> default_output("corridor")
    PosixPath('results/corridor')
    >>> default_output("..")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    workshop_sim.io.results.OutputRefusedError: name '..' cannot name a folder in results/: ...
    """
    from workshop_sim.core.limits import ID_RULE, is_identifier

    if not is_identifier(name):
        raise OutputRefusedError(f"name {name!r} cannot name a folder in results/: {ID_RULE}")
    return RESULTS_ROOT / name


# -- checking a destination ----------------------------------------------------


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def check_output(
    dest: str | Path, protect: Iterable[str | Path] = (), kind: str | None = None
) -> Path:
    """The absolute destination ``dest``, if a results folder may be written there.

    Writes nothing.  ``protect`` names files (e.g. the scenario) that the
    destination must not contain.  With ``kind``, an existing results folder
    must be of that kind (see :data:`KINDS`).

    Raises
    ------
    OutputRefusedError
        With the reason and :data:`HINT`.

    Examples
    --------
    >>> import tempfile
    >>> base = Path(tempfile.mkdtemp())
    >>> check_output(base / "new" / "out") == base / "new" / "out"
    True
    >>> check_output("")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    workshop_sim.io.results.OutputRefusedError: --out: the path is empty; ...
    """
    text = os.fspath(dest)
    if not text.strip():
        raise OutputRefusedError(f"--out: the path is empty; {HINT}")
    if "\x00" in text:
        raise OutputRefusedError(f"--out {text!r}: the path holds a NUL character; {HINT}")
    path = Path(os.path.abspath(text))
    shown = text
    if not path.name or path == Path(path.anchor):
        raise OutputRefusedError(f"{shown}: is the root of the file system; {HINT}")
    if _inside(Path.cwd(), path):
        raise OutputRefusedError(
            f"{shown}: is the current folder or holds it; replacing it would lose it; {HINT}"
        )
    for item in protect:
        if _inside(Path(os.path.abspath(item)), path):
            raise OutputRefusedError(
                f"{shown}: holds {item}, which the results would replace; {HINT}"
            )
    if path.is_symlink():
        raise OutputRefusedError(f"{shown}: is a symbolic link; {HINT}")
    if path.exists():
        if not path.is_dir():
            raise OutputRefusedError(
                f"{shown}: is a file; workshop-sim writes a results folder and never "
                f"replaces a file; {HINT}"
            )
        try:
            foreign = _foreign_entry(path)
        except OSError as exc:
            raise OutputRefusedError(f"{shown}: cannot be read: {exc.strerror}; {HINT}") from None
        if foreign is not None:
            raise OutputRefusedError(
                f"{shown}: holds {foreign!r}, which workshop-sim did not write "
                f"(not a results folder of this tool, see {MARKER}); {HINT}"
            )
        marker = read_marker(path)
        theirs = None if marker is None else folder_kind(marker)
        if kind is not None and marker is not None and theirs != kind:
            raise OutputRefusedError(
                f"{shown}: is a {theirs or 'results'} folder of workshop-sim; "
                f"the {kind} results never replace it; {HINT}"
            )
    for parent in path.parents:
        if parent.exists() or parent.is_symlink():
            if not parent.is_dir():
                raise OutputRefusedError(f"{shown}: {parent} is a file, not a folder; {HINT}")
            break
    return path


# -- reserving it: lock, parents, debris -----------------------------------------

# Destinations locked by this process -> [lock, depth]; a command reserves its
# destination before simulating and the writer re-enters the reservation.
_HELD: dict[Path, list[Any]] = {}


def _lock(dest: Path, hint: str = "") -> FolderLock:
    if dest in _HELD:
        _HELD[dest][1] += 1
        return _HELD[dest][0]
    try:
        lock = FolderLock.acquire(dest)
    except LockRefusedError as exc:
        raise OutputRefusedError([m + hint for m in exc.messages]) from None
    _HELD[dest] = [lock, 1]
    return lock


def _unlock(dest: Path) -> None:
    entry = _HELD[dest]
    entry[1] -= 1
    if entry[1] > 0:
        return
    del _HELD[dest]
    entry[0].release()


@contextlib.contextmanager
def lock_folder(folder: str | Path) -> Iterator[Path]:
    """Hold the lock of an existing results folder while adding to it (``plot``, ``replay``).

    A writer replacing the folder, or another command adding to it, is then
    refused at once instead of racing; what it checks is up to the caller.

    Examples
    --------
    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp()) / "r"
    >>> d.mkdir()
    >>> with lock_folder(d):
    ...     (d.parent / ".r.lock").is_file()
    True
    """
    path = Path(os.path.abspath(folder))
    with _os_errors(folder):
        _lock(path)
    try:
        yield path
    finally:
        _unlock(path)


def _make_parents(path: Path) -> list[Path]:
    """Create the missing parents of ``path`` (umask applies); the ones created, outermost first."""
    missing = []
    for parent in path.parents:
        if parent.exists():
            break
        missing.append(parent)
    missing.reverse()
    for folder in missing:
        os.mkdir(folder)
    return missing


@contextlib.contextmanager
def _os_errors(dest: Path | str) -> Iterator[None]:
    try:
        yield
    except OSError as exc:
        full = exc.errno == errno.ENOSPC
        reason = "the disk is full" if full else (exc.strerror or str(exc))
        where = f" ({exc.filename})" if exc.filename else ""
        raise OutputError(f"{dest}: cannot write results: {reason}{where}") from None


@contextlib.contextmanager
def reserve_output(
    dest: str | Path, protect: Iterable[str | Path] = (), kind: str | None = None
) -> Iterator[Path]:
    """Check ``dest`` with :func:`check_output`, lock it (clearing a dead writer's debris).

    Yields the absolute destination.  Commands hold it around all their work,
    so that a refused or busy destination is reported before any of it; the
    writer (:func:`atomic_output_dir`) re-enters the reservation.  ``kind``
    is the kind of results to be written (checked again once locked, since a
    dead writer's earlier results may have been put back).  Parent folders
    created for it are removed again if nothing was written.
    """
    path = check_output(dest, protect, kind)
    created: list[Path] = []
    with _os_errors(dest):
        created = _make_parents(path)
        try:
            _lock(path, ", or choose another --out")
        except BaseException:
            _remove_empty(created)
            raise
    try:
        check_output(dest, protect, kind)
        yield path
    finally:
        _unlock(path)
        if not os.path.lexists(path):
            _remove_empty(created)


def _remove_empty(folders: list[Path]) -> None:
    for folder in reversed(folders):
        try:
            folder.rmdir()
        except OSError:
            break


@contextlib.contextmanager
def atomic_output_dir(
    dest: str | Path, protect: Iterable[str | Path] = (), *, kind: str
) -> Iterator[Path]:
    """Yield a temporary folder beside ``dest`` that becomes ``dest`` only on success.

    The destination is reserved (checked, locked, debris cleared) first, see
    :func:`reserve_output`; ``kind`` (one of :data:`KINDS`) is recorded in the
    marker.  On an exception -- including ``KeyboardInterrupt`` from SIGINT or
    SIGTERM -- the temporary folder is removed and an existing ``dest`` is left
    untouched, so a failed run leaves no half-written results and loses no
    earlier ones.  File-system errors become :class:`OutputError`.
    """
    with reserve_output(dest, protect, kind) as path:
        lock = _HELD[path][0]
        with _os_errors(dest):
            tmp = lock.scratch("tmp")
        try:
            with _os_errors(dest):
                write_json(tmp / MARKER, _marker((), "writing", kind))
                yield tmp
                write_json(tmp / MARKER, _marker(os.listdir(tmp), "complete", kind))
            check_output(path, kind=kind)  # nothing foreign appeared while we worked
        except BaseException:
            with contextlib.suppress(OSError):
                lock.discard(tmp)
            raise
        with _os_errors(dest):
            _swap_in(lock, tmp, path)


def _swap_in(lock: FolderLock, tmp: Path, path: Path) -> None:
    """Rename ``tmp`` to ``path``, moving earlier results aside first; undone on any error."""
    old = None
    try:
        if os.path.lexists(path):
            old = lock.scratch("old")
            os.replace(path, old / path.name)
        lock.unprove(tmp)  # the proof must not end up inside the results
        os.replace(tmp, path)
    except BaseException:
        # This process made both moments ago: put the earlier results back, drop the new.
        if old is not None and not os.path.lexists(path) and os.path.lexists(old / path.name):
            os.replace(old / path.name, path)
        shutil.rmtree(tmp, ignore_errors=True)
        if not os.path.lexists(tmp):
            lock.forget(tmp)
        if old is not None and not os.path.lexists(old / path.name):
            with contextlib.suppress(OSError):
                lock.discard(old)
        raise
    lock.forget(tmp)
    if old is not None:
        with contextlib.suppress(OSError):
            lock.discard(old)
