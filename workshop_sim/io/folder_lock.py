"""The lock beside a results folder, and the scratch folders it vouches for.

A writer into ``DIR`` holds ``.DIR.lock`` beside it.  The lock is created
with ``O_CREAT | O_EXCL | O_NOFOLLOW``, so a path that already exists is never
followed, truncated or removed unless it is a lock of this tool: a JSON record
tagged :data:`LOCK_TAG` naming ``DIR``.  It is held with ``flock`` for as long
as the writer runs, so a lock of ours whose ``flock`` is free belongs to a
writer that died: the next writer takes it over.

The scratch folders a writer makes beside ``DIR`` (``DIR.tmp-*`` for the
results being written, ``DIR.old-*`` for the earlier results during the swap)
each hold a proof file, :data:`PROOF`, with a random token; the lock's record
lists every scratch folder with its token.  Taking over a dead writer's lock,
the next writer removes exactly the scratch folders whose proof matches that
record (and, if the dead writer had moved the earlier results aside, puts them
back).  A folder merely named like a scratch folder carries no such proof and
is never deleted, moved or written.

Examples
--------
>>> import tempfile
>>> base = Path(tempfile.mkdtemp())
>>> lock = FolderLock.acquire(base / "out")
>>> sorted(p.name for p in base.iterdir())
['.out.lock']
>>> scratch = lock.scratch("tmp")
>>> sorted(p.name for p in scratch.iterdir()) == [PROOF]
True
>>> lock.discard(scratch)
>>> lock.release()
>>> sorted(p.name for p in base.iterdir())
[]
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import secrets
import shutil
import stat
import time
from pathlib import Path
from typing import Any

from workshop_sim.core.errors import UserError
from workshop_sim.io.marker import read_marker

#: The tag of a lock record: a file without it is not a lock of this tool.
LOCK_TAG = "workshop-sim lock"

#: The proof file inside a scratch folder: its token, also listed in the lock.
PROOF = ".workshop-sim-scratch"

#: A lock record is small; anything larger is not one of ours.
_MAX_RECORD = 1_000_000

#: How long a lock file that is still empty (its creator about to write it) is waited for.
_EMPTY_WAIT_S = 0.5


class LockRefusedError(UserError):
    """The lock path holds something that is not a lock of this tool, or another writer holds it."""


def lock_path(dest: Path) -> Path:
    """``.NAME.lock`` beside ``dest``.

    Examples
    --------
    >>> lock_path(Path("/data/res"))
    PosixPath('/data/.res.lock')
    """
    return dest.parent / f".{dest.name}.lock"


def _scratch_pattern(dest: Path) -> re.Pattern[str]:
    return re.compile(re.escape(dest.name) + r"\.(tmp|old)-[0-9a-f]{8}")


def _refuse(path: Path, why: str) -> LockRefusedError:
    return LockRefusedError(
        f"{path}: {why}; workshop-sim uses this name as its lock and never follows, "
        "truncates or removes what it did not create: move it away yourself"
    )


def _read_record(fd: int) -> dict[str, Any] | None:
    """The lock record in the open file ``fd``; ``{}`` if it is empty; ``None`` if not a record."""
    data = os.pread(fd, _MAX_RECORD + 1, 0)
    if not data:
        return {}
    if len(data) > _MAX_RECORD:
        return None
    try:
        record = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("workshop_sim") != LOCK_TAG:
        return None
    scratch = record.get("scratch")
    if not isinstance(scratch, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in scratch.items()
    ):
        return None
    return record


def _same_file(path: Path, fd: int) -> bool:
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return False
    mine = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (mine.st_dev, mine.st_ino)


class FolderLock:
    """The held lock of destination ``dest`` (from :meth:`acquire`)."""

    def __init__(self, dest: Path, fd: int) -> None:
        self.dest = dest
        self.path = lock_path(dest)
        self._fd = fd
        self._scratch: dict[str, str] = {}

    # -- taking it -----------------------------------------------------------------

    @classmethod
    def acquire(cls, dest: str | os.PathLike) -> FolderLock:
        """Take the lock of ``dest``, taking over (and cleaning up after) a dead writer's.

        Raises
        ------
        LockRefusedError
            Another writer holds it, or the lock path is not a lock of this tool.
        OSError
            The lock cannot be created (no such folder, permissions, ...).
        """
        dest = Path(dest)
        path = lock_path(dest)
        deadline = time.monotonic() + _EMPTY_WAIT_S
        while True:
            try:
                fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_WRONLY, 0o666)
            except FileExistsError:
                lock = cls._take_over(dest, deadline)
                if lock is not None:
                    return lock
                time.sleep(0.02)
                continue
            # Someone who opened the new file may hold the flock for a moment (it finds the
            # file empty and lets go), so wait for it rather than fail.
            fcntl.flock(fd, fcntl.LOCK_EX)
            lock = cls(dest, fd)
            lock._write_record()
            return lock

    @classmethod
    def _take_over(cls, dest: Path, deadline: float) -> FolderLock | None:
        """The existing lock of a dead writer, cleaned up; ``None`` to try again."""
        path = lock_path(dest)
        try:
            fd = os.open(path, os.O_RDWR | os.O_NOFOLLOW | os.O_NONBLOCK)
        except FileNotFoundError:
            return None  # its holder just released it
        except OSError as exc:
            if os.path.islink(path):
                raise _refuse(path, "is a symbolic link") from None
            raise _refuse(path, f"exists and cannot be used ({exc.strerror})") from None
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                raise _refuse(path, "exists and is not a regular file")
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                record = _read_record(fd)
                if record is None:
                    raise _refuse(path, "exists and is not a lock of workshop-sim") from None
                pid = record.get("pid", "?")
                raise LockRefusedError(
                    f"{dest}: another workshop-sim (pid {pid}) is writing there; "
                    "wait for it to finish"
                ) from None
            if not _same_file(path, fd):
                os.close(fd)
                return None  # released and removed while we opened it
            record = _read_record(fd)
            if record == {} and time.monotonic() < deadline:
                os.close(fd)
                return None  # just created: its writer is about to fill it in
            if not record or record.get("dest") != dest.name:
                raise _refuse(path, "exists and is not a lock of workshop-sim")
        except BaseException:
            with contextlib.suppress(OSError):
                os.close(fd)
            raise
        lock = cls(dest, fd)
        lock._scratch = dict(record["scratch"])
        try:
            lock._clean_up_after_the_dead()
            lock._write_record()
        except BaseException:
            os.close(fd)  # the dead writer's record stays, for the next one to finish
            raise
        return lock

    # -- the record ------------------------------------------------------------------

    def _write_record(self) -> None:
        record = {
            "workshop_sim": LOCK_TAG,
            "dest": self.dest.name,
            "pid": os.getpid(),
            "scratch": dict(sorted(self._scratch.items())),
        }
        data = (json.dumps(record, sort_keys=True) + "\n").encode()
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, data, 0)

    # -- scratch folders -------------------------------------------------------------

    def scratch(self, kind: str) -> Path:
        """A new scratch folder ``DEST.KIND-XXXXXXXX`` beside the destination, with its proof.

        It is listed in the lock's record before it is made, so a writer killed
        at any point leaves nothing the next one cannot prove is ours.
        """
        while True:
            name = f"{self.dest.name}.{kind}-{secrets.token_hex(4)}"
            path = self.dest.parent / name
            if os.path.lexists(path):
                continue
            token = secrets.token_hex(16)
            self._scratch[name] = token
            self._write_record()
            try:
                os.mkdir(path)  # not mkdtemp: its mode 0700 would ignore the user's umask
            except FileExistsError:
                del self._scratch[name]
                continue
            fd = os.open(path / PROOF, os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_WRONLY, 0o666)
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(_proof_text(name, token))
            return path

    def _proven(self, path: Path) -> bool:
        token = self._scratch.get(path.name)
        if token is None or path.is_symlink() or not path.is_dir():
            return False
        proof = path / PROOF
        try:
            if proof.is_symlink() or not proof.is_file() or proof.stat().st_size > 1000:
                return False
            return proof.read_text(encoding="utf-8") == _proof_text(path.name, token)
        except (OSError, UnicodeDecodeError):
            return False

    def discard(self, path: Path) -> None:
        """Remove scratch folder ``path`` (proven ours) and strike it from the record."""
        if self._proven(path):
            shutil.rmtree(path)
        self._forget(path)

    def unprove(self, path: Path) -> None:
        """Remove the proof from scratch folder ``path``, about to become the destination."""
        with contextlib.suppress(FileNotFoundError):
            (path / PROOF).unlink()

    def forget(self, path: Path) -> None:
        """Strike ``path`` from the record (it was renamed into the destination)."""
        self._forget(path)

    def _forget(self, path: Path) -> None:
        if self._scratch.pop(path.name, None) is not None:
            self._write_record()

    def _clean_up_after_the_dead(self) -> None:
        """Remove the dead writer's scratch folders; put its earlier results back if it swapped."""
        pattern = _scratch_pattern(self.dest)
        for name in sorted(self._scratch):
            match = pattern.fullmatch(name)
            path = self.dest.parent / name
            if match is None or not os.path.lexists(path):
                self._scratch.pop(name)
                continue
            if not self._proven(path):
                with contextlib.suppress(OSError):
                    path.rmdir()  # made, then killed before its proof: empty
                if not os.path.lexists(path):
                    self._scratch.pop(name)
                continue  # not provably ours: left alone (and kept listed)
            if match.group(1) == "old":
                self._restore(path)
                if os.path.lexists(path):
                    continue
                self._scratch.pop(name)
                continue
            shutil.rmtree(path)
            self._scratch.pop(name)

    def _restore(self, old: Path) -> None:
        """``old`` holds the earlier results moved aside: put them back, or drop them."""
        inner = old / self.dest.name
        if set(os.listdir(old)) - {PROOF, self.dest.name}:
            return  # something else in there: not ours to judge
        if os.path.isdir(inner) and not os.path.islink(inner):
            if not os.path.lexists(self.dest):
                os.replace(inner, self.dest)
            elif read_marker(inner) is not None:
                shutil.rmtree(inner)
            else:
                return
        (old / PROOF).unlink()
        old.rmdir()

    # -- letting go ------------------------------------------------------------------

    def release(self) -> None:
        """Remove the lock file (it is ours: same inode) and let go of it.

        If a scratch folder could not be removed, the lock file stays with its
        record, so that the next writer finishes the clean-up.
        """
        try:
            if not self._scratch and _same_file(self.path, self._fd):
                os.unlink(self.path)  # before unlocking, so nobody locks a file we remove
        except OSError:
            pass
        finally:
            os.close(self._fd)


def _proof_text(name: str, token: str) -> str:
    return json.dumps({"workshop_sim": "scratch", "name": name, "token": token}) + "\n"
