"""Result folders that never destroy: a marker, a lock, atomic replacement; deterministic JSON.

A results folder written by this tool carries a marker file, :data:`MARKER`
(``workshop-sim.json``), holding the format key ``workshop_sim`` and the names
of the files the tool wrote there.  The rules that follow from it, in one home:

* ``--out`` may replace only an empty folder or an earlier results folder whose
  every entry is listed in its marker.  A file, a symbolic link, a folder with
  anything else in it, the current folder or one holding the scenario file is
  refused with :class:`OutputRefusedError` (exit 2 and a hint) -- before the
  simulation starts, because the commands call :func:`reserve_output` first.
* A lock file ``.NAME.lock`` beside the destination makes a second concurrent
  writer into the same place fail at once instead of silently winning.
* Leftovers of dead runs (``NAME.tmp-*`` being written, ``NAME.old-*`` being
  swapped out) are removed, or the earlier results restored, by the next run
  into the same place.
* Folders are created with ``os.mkdir``, so the user's umask applies.

Examples
--------
>>> import tempfile
>>> base = Path(tempfile.mkdtemp())
>>> with atomic_output_dir(base / "out") as tmp:
...     _ = (tmp / "a.txt").write_text("hello")
>>> sorted(p.name for p in (base / "out").iterdir())
['a.txt', 'workshop-sim.json']
>>> _ = (base / "mine.txt").write_text("precious")
>>> with atomic_output_dir(base / "mine.txt") as tmp:  # doctest: +ELLIPSIS
...     pass
Traceback (most recent call last):
...
workshop_sim.io.results.OutputRefusedError: ...mine.txt: is a file; ...
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import math
import os
import re
import secrets
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from workshop_sim import __version__
from workshop_sim.core.errors import UserError

#: The marker file of a results folder.
MARKER = "workshop-sim.json"

#: Version of the results-folder layout recorded in the marker.
FORMAT = 1

#: The hint given with every refusal.
HINT = "choose another --out, or move it away yourself"

# Files that versions before the marker wrote: a leftover temporary folder holding
# only these is debris of this tool too.
_LEGACY_OUTPUTS = re.compile(r"[A-Za-z0-9_.-]+\.(csv|json|png|gif|md|html|map)")


class OutputRefusedError(UserError):
    """The destination holds something this tool did not write, or is being written."""


class OutputError(UserError):
    """The file system refused to let the results be written (full disk, permissions, ...)."""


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


# -- the marker ----------------------------------------------------------------


def _marker(files: Iterable[str], state: str) -> dict[str, Any]:
    return {
        "workshop_sim": {"format": FORMAT, "kind": "results"},
        "version": __version__,
        "state": state,
        "files": sorted(set(files) - {MARKER}),
    }


def read_marker(folder: str | Path) -> dict[str, Any] | None:
    """The marker of ``folder``, or ``None`` if it has none (or not one of this tool).

    Examples
    --------
    >>> import tempfile
    >>> read_marker(tempfile.mkdtemp()) is None
    True
    """
    path = Path(folder) / MARKER
    try:
        if path.is_symlink() or not path.is_file() or path.stat().st_size > 1_000_000:
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("workshop_sim"), dict):
        return None
    files = data.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return data


def write_marker(folder: str | Path, names: Iterable[str], state: str) -> None:
    """Mark ``folder`` as a results folder holding ``names`` (for writers that fill it in place).

    A sweep appends to ``results.csv`` run by run instead of writing a temporary
    folder, so it marks its folder itself, listing what it has written so far.

    Examples
    --------
    >>> import tempfile
    >>> d = tempfile.mkdtemp()
    >>> write_marker(d, ["results.csv"], "running")
    >>> read_marker(d)["files"], read_marker(d)["state"]
    (['results.csv'], 'running')
    """
    _write_atomically(Path(folder) / MARKER, dumps_json(_marker(names, state)))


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
    tmp = path.with_name(f".{path.name}.tmp-{secrets.token_hex(4)}")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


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


def check_output(dest: str | Path, protect: Iterable[str | Path] = ()) -> Path:
    """The absolute destination ``dest``, if a results folder may be written there.

    Writes nothing.  ``protect`` names files (e.g. the scenario) that the
    destination must not contain.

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
    for parent in path.parents:
        if parent.exists() or parent.is_symlink():
            if not parent.is_dir():
                raise OutputRefusedError(f"{shown}: {parent} is a file, not a folder; {HINT}")
            break
    return path


# -- reserving it: lock, parents, debris -----------------------------------------

# Destinations locked by this process -> [lock fd, depth]; a command reserves its
# destination before simulating and the writer re-enters the reservation.
_HELD: dict[Path, list[int]] = {}


def _lock_path(dest: Path) -> Path:
    return dest.parent / f".{dest.name}.lock"


def _lock(dest: Path) -> None:
    if dest in _HELD:
        _HELD[dest][1] += 1
        return
    path = _lock_path(dest)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.read(fd, 32).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise OutputRefusedError(
                f"{dest}: another workshop-sim (pid {owner}) is writing there; "
                "wait for it to finish, or choose another --out"
            ) from None
        # The holder before us may have unlinked the file after we opened it.
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    _HELD[dest] = [fd, 1]


def _unlock(dest: Path) -> None:
    entry = _HELD[dest]
    entry[1] -= 1
    if entry[1] > 0:
        return
    del _HELD[dest]
    with contextlib.suppress(OSError):
        os.unlink(_lock_path(dest))  # before unlocking, so nobody locks a file we remove
    os.close(entry[0])


def _is_debris_of_ours(folder: Path) -> bool:
    if folder.is_symlink() or not folder.is_dir():
        return False
    if read_marker(folder) is not None:
        return True
    return all(_LEGACY_OUTPUTS.fullmatch(e) for e in os.listdir(folder))


def clean_debris(dest: str | Path) -> list[Path]:
    """Remove what dead runs into ``dest`` left beside it; returns what was removed.

    A ``NAME.tmp-*`` folder is removed if it carries the marker (or, from older
    versions, holds only result files).  A ``NAME.old-*`` folder holds the
    previous results during the swap: if ``dest`` is missing they are moved
    back, otherwise removed.  Call it only while holding the destination's lock.
    """
    dest = Path(os.path.abspath(dest))
    if not dest.parent.is_dir():
        return []
    pattern = re.compile(re.escape(dest.name) + r"\.(tmp|old)-[A-Za-z0-9_]+")
    removed = []
    for entry in sorted(os.listdir(dest.parent)):
        match = pattern.fullmatch(entry)
        if match is None:
            continue
        path = dest.parent / entry
        if match.group(1) == "tmp":
            if _is_debris_of_ours(path):
                shutil.rmtree(path)
                removed.append(path)
            continue
        if path.is_symlink() or not path.is_dir():
            continue
        inner = os.listdir(path)
        if inner == [dest.name] and _is_debris_of_ours(path / dest.name):
            if not os.path.lexists(dest):
                os.replace(path / dest.name, dest)
            else:
                shutil.rmtree(path / dest.name)
            inner = []
        if not inner:
            path.rmdir()
            removed.append(path)
    return removed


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
def reserve_output(dest: str | Path, protect: Iterable[str | Path] = ()) -> Iterator[Path]:
    """Check ``dest`` with :func:`check_output`, lock it and clear dead runs' debris.

    Yields the absolute destination.  Commands hold it around all their work,
    so that a refused or busy destination is reported before any of it; the
    writer (:func:`atomic_output_dir`) re-enters the reservation.  Parent
    folders created for it are removed again if nothing was written.
    """
    path = check_output(dest, protect)
    created: list[Path] = []
    with _os_errors(dest):
        created = _make_parents(path)
        try:
            _lock(path)
        except BaseException:
            _remove_empty(created)
            raise
    try:
        with _os_errors(dest):
            if _HELD[path][1] == 1:
                clean_debris(path)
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


def _new_dir_beside(dest: Path, kind: str) -> Path:
    while True:
        path = dest.parent / f"{dest.name}.{kind}-{secrets.token_hex(4)}"
        try:
            os.mkdir(path)  # not mkdtemp: its mode 0700 would ignore the user's umask
            return path
        except FileExistsError:
            continue


@contextlib.contextmanager
def atomic_output_dir(dest: str | Path, protect: Iterable[str | Path] = ()) -> Iterator[Path]:
    """Yield a temporary folder beside ``dest`` that becomes ``dest`` only on success.

    The destination is reserved (checked, locked, debris cleared) first, see
    :func:`reserve_output`.  On an exception -- including ``KeyboardInterrupt``
    from SIGINT or SIGTERM -- the temporary folder is removed and an existing
    ``dest`` is left untouched, so a failed run leaves no half-written results
    and loses no earlier ones.  File-system errors become :class:`OutputError`.
    """
    with reserve_output(dest, protect) as path:
        with _os_errors(dest):
            tmp = _new_dir_beside(path, "tmp")
        try:
            with _os_errors(dest):
                write_json(tmp / MARKER, _marker((), "writing"))
                yield tmp
                write_json(tmp / MARKER, _marker(os.listdir(tmp), "complete"))
            check_output(path)  # nothing foreign appeared while we worked
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        with _os_errors(dest):
            old = None
            if os.path.lexists(path):
                old = _new_dir_beside(path, "old")
                os.replace(path, old / path.name)
            os.replace(tmp, path)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
