"""One owner per session: the process running a session holds ``.session.lock`` in its folder.

The lock is an ``flock`` on that file, which the kernel drops the moment its holder dies, so a
crash can never leave a session locked; the file's content says who holds it (pid, host,
start time, command) for the refusal. A second process (``handshake resume`` of a session
still running) is refused with exit 2, naming the owner, before anything is written. A lock
file whose ``flock`` is free was left by a process that died without its clean end: it is
taken over, and the caller journals the takeover with the dead owner's record. A clean end
removes the file.
"""

from __future__ import annotations

import atexit
import fcntl
import json
import os
import socket
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

LOCK_NAME = ".session.lock"
_held: dict[Path, SessionLock] = {}  # this process's locks, by folder


class SessionBusyError(Exception):
    """The session is held by a live process; ``owner`` is its record."""

    def __init__(self, folder: Path, owner: dict[str, Any]) -> None:
        self.folder = folder
        self.owner = owner
        super().__init__(f"{folder}: refused: the session is in use by {describe(owner)}; "
                         "wait for that run to end (or stop it with x), then resume")


def describe(owner: dict[str, Any]) -> str:
    """``handshake pid 4242 on rig-pc since 2026-...Z (handshake run ...)``."""
    text = f"handshake pid {owner.get('pid', '?')} on {owner.get('host', '?')}"
    if owner.get("started_utc"):
        text += f" since {owner['started_utc']}"
    if owner.get("command"):
        text += f" ({owner['command']})"
    return text


def _record() -> dict[str, Any]:
    return {"pid": os.getpid(), "host": socket.gethostname(),
            "started_utc": datetime.now(UTC).isoformat(timespec="seconds").replace(
                "+00:00", "Z"),
            "command": " ".join(["handshake", *sys.argv[1:]])[:200]}


def _read(fd: int) -> dict[str, Any] | None:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        data = os.read(fd, 4096)
        value = json.loads(data) if data.strip() else None
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


class SessionLock:
    """A held session lock; :meth:`release` (or the process's end) lets it go."""

    def __init__(self, folder: Path, fd: int, stale: dict[str, Any] | None) -> None:
        self.folder = folder
        self.fd: int | None = fd
        self.stale = stale  # the record of a dead owner this lock took over, if any
        self.recorded = False  # our record is in the file (then release removes the file)

    @classmethod
    def take(cls, folder: str | Path) -> SessionLock:
        """Hold ``folder``'s lock, or raise :class:`SessionBusyError` naming its live owner;
        :meth:`record` then writes who holds it."""
        folder = Path(folder).resolve()
        mine = _held.pop(folder, None)
        if mine is not None:  # an earlier run of this process that did not release it
            mine.release()
        path = folder / LOCK_NAME
        while True:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = _read(fd) or {}
                os.close(fd)
                raise SessionBusyError(folder, owner) from None
            try:  # the holder may have removed the file between our open and our flock
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        lock = cls(folder, fd, _read(fd))
        _held[folder] = lock
        atexit.register(lock.release)
        return lock

    def record(self) -> None:
        """Write this process's record into the lock file (once the start is decided: a
        refused resume leaves the folder as it found it, a dead owner's file included)."""
        if self.fd is None or self.recorded:
            return
        data = json.dumps(_record()).encode()
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, data + b"\n", 0)
        os.fsync(self.fd)
        self.recorded = True

    def release(self) -> None:
        """Remove the file and let the lock go (idempotent)."""
        fd, self.fd = self.fd, None
        if fd is None:
            return
        atexit.unregister(self.release)
        if _held.get(self.folder) is self:
            del _held[self.folder]
        if self.recorded:
            try:
                os.unlink(self.folder / LOCK_NAME)
            except OSError:
                pass
        os.close(fd)


def release_held(folder: str | Path) -> None:
    """Release this process's lock on ``folder``, if it holds one."""
    lock = _held.get(Path(folder).resolve())
    if lock is not None:
        lock.release()
