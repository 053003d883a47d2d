"""One writer per study: ``DIR/study.lock`` names the PID of the ``study next`` or
``study dry-run`` that holds it. A lock whose process is dead (a crash, a power cut) is taken
over, and the takeover is recorded in the study journal."""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path
from types import TracebackType
from typing import Any

from orchestrator.study.roster import Study, StudyError, utc_now

LOCK_FILE = "study.lock"


def pid_alive(pid: int) -> bool:
    """Whether a process with this PID exists (on this machine)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by somebody else
        return True
    return True


def read_lock(study_dir: Path) -> dict[str, Any] | None:
    """The lock's content, ``{}`` when it is unreadable, None when there is no lock."""
    try:
        text = (Path(study_dir) / LOCK_FILE).read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except OSError:
        return {}
    try:
        data = json.loads(text)
    except ValueError:
        return {}
    return data if isinstance(data, dict) else {}


def live_holder(study_dir: Path) -> dict[str, Any] | None:
    """The lock's content when its process is alive on this host, else None."""
    held = read_lock(study_dir)
    if not held or held.get("host") not in (None, socket.gethostname()):
        return held or None
    pid = held.get("pid")
    return held if isinstance(pid, int) and pid_alive(pid) else None


class StudyLock:
    """``with StudyLock(study, "study next"):`` holds ``DIR/study.lock`` for the block."""

    def __init__(self, study: Study, command: str) -> None:
        self.study = study
        self.command = command
        self.path = study.path / LOCK_FILE
        self.held = False

    def _content(self) -> str:
        return json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                           "command": self.command, "since_utc": utc_now()})

    def acquire(self) -> None:
        """Take the lock, or StudyError (exit 2) naming the live holder."""
        try:
            fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        except FileExistsError:
            self._take_over()
        else:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(self._content())
        self.held = True

    def _take_over(self) -> None:
        old = read_lock(self.study.path)
        holder = live_holder(self.study.path)
        if holder is not None:
            raise StudyError(
                f"{self.path}: the study is in use by PID {holder.get('pid')} "
                f"({holder.get('command', '?')} since {holder.get('since_utc', '?')}); wait "
                "for it to finish (nothing was started)")
        tmp = self.path.with_name(f".{LOCK_FILE}.{os.getpid()}")
        tmp.write_text(self._content(), encoding="utf-8")
        os.replace(tmp, self.path)
        # two takers of one stale lock: the last rename wins, the other one backs off
        if (read_lock(self.study.path) or {}).get("pid") != os.getpid():
            raise StudyError(f"{self.path}: another process took the study's lock just now; "
                             "nothing was started")
        self.study.journal("lock_taken_over", stale_pid=(old or {}).get("pid"),
                           stale_command=(old or {}).get("command"),
                           stale_since_utc=(old or {}).get("since_utc"), pid=os.getpid(),
                           command=self.command)

    def release(self) -> None:
        """Drop the lock if this process holds it."""
        if self.held and (read_lock(self.study.path) or {}).get("pid") == os.getpid():
            self.path.unlink(missing_ok=True)
        self.held = False

    def __enter__(self) -> StudyLock:
        self.acquire()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()
