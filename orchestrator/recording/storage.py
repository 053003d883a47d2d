"""Where a session's bytes go: the free-space check before a run, the space held back so a
run that fills the disk can still write its last words, and a file wrapper that fails like a
full disk or a pulled USB stick (for the fault tests).

A write error on a session file is a fault like a lost port (docs/safety.md): the runner opens
the hand first, then records ``session storage failed: ...``. The estimate here lets ``run``,
``dry-run``, ``resume`` and ``study next`` refuse a session the disk cannot hold before any
port opens: :func:`space_problem` is the one call each of them makes.
"""

from __future__ import annotations

import errno as errno_mod
import functools
import os
import shutil
import tempfile
import threading
import time
import urllib.parse
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO, Any

ROW_BYTES = 200  # a trial CSV row: 138 bytes on average in the shipped protocols, 191 at most
EXTRA_COLUMN_BYTES = 24  # per extra column (fsr_calibration's load cell)
UNBOUNDED_TRIAL_S = 300.0  # a trial only the operator ends (manual q0, user study): assume 5 min
BYTES_PER_TRIAL = 8 * 1024  # journal lines, a manifest rewrite, a questionnaire row
MARGIN_BYTES = 512 * 1024  # the manifest's copies, protocol.yaml, the reserve below
RESERVE_BYTES = 256 * 1024  # held in the session folder; freed when storage fails
RESERVE_NAME = ".space-reserve"
SAFETY_FACTOR = 2  # refuse when free space is below twice the estimate


# ------------------------------------------------------------------------- the estimate
def trial_seconds(plan: Any, spec: Any) -> float:
    """A trial's planned length: its holds and rests, its recording time, its time limit, or
    ``UNBOUNDED_TRIAL_S`` when only the operator ends it."""
    for attr in ("max_trial_s", "max_duration_s"):
        limit = getattr(spec, attr, None)
        if limit:
            return float(limit)
    hold = getattr(plan, "hold_s", None)
    levels = getattr(plan, "levels", ()) or ()
    if hold and levels:
        return 2 * float(getattr(spec, "rest_s", 0.0) or 0.0) + len(levels) * float(hold)
    if hold:
        return float(hold)
    return UNBOUNDED_TRIAL_S


def estimate_session_bytes(protocol: Any, trials: Iterable[Any]) -> int:
    """Bytes a session of ``trials`` may write: rows (rate x length) x row size, plus a margin."""
    specs = {p.name: p for p in getattr(protocol, "phases", ())}
    rate = float(getattr(protocol, "rate_hz", 100.0))
    total = MARGIN_BYTES
    for plan in trials:
        spec = specs.get(getattr(plan, "phase_name", None))
        extra = 1 if getattr(getattr(spec, "load_cell", None), "channel", None) is not None else 0
        rows = int(trial_seconds(plan, spec) * rate) + 1
        total += rows * (ROW_BYTES + extra * EXTRA_COLUMN_BYTES) + BYTES_PER_TRIAL
    return total


def free_bytes(path: str | Path) -> int:
    """Free space (for this user) on the filesystem that holds ``path`` or would hold it."""
    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return shutil.disk_usage(p).free


def _human(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GB"  # pragma: no cover


def folder_problem(sessions_root: str | Path) -> str | None:
    """Why ``sessions_root`` cannot hold session folders (it, or the part of it that exists,
    is not a folder), or None."""
    p = Path(sessions_root).absolute()
    while not p.exists() and p != p.parent:  # exists() is False under a file (ENOTDIR)
        p = p.parent
    if p.is_dir():
        return None
    where = "" if p == Path(sessions_root).absolute() else f"{sessions_root}: "
    return (f"{where}{p} is a file, not a folder; choose a folder for the sessions with "
            "--sessions (default ./sessions)")


def space_problem(sessions_root: str | Path, protocol: Any, trials: Iterable[Any],
                  elsewhere: str = "or choose another --sessions folder") -> str | None:
    """Why a session of ``trials`` should not start under ``sessions_root`` (one line, ending
    with ``elsewhere``: where, or the other way out): not a folder, or less free space than
    twice the estimate; None when it may."""
    not_a_folder = folder_problem(sessions_root)
    if not_a_folder is not None:
        return not_a_folder
    trials = list(trials)
    need = estimate_session_bytes(protocol, trials)
    try:
        free = free_bytes(sessions_root)
    except OSError as exc:
        return f"{sessions_root}: cannot see the free space there ({exc.strerror or exc})"
    if free >= SAFETY_FACTOR * need:
        return None
    return (f"{sessions_root}: only {_human(free)} free, and these {len(trials)} trials may "
            f"write about {_human(need)}; free at least {_human(SAFETY_FACTOR * need)} "
            f"(twice the estimate) {elsewhere}")


# ------------------------------------------------------------------------- file modes
_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process's umask, read without changing it where Linux says it (/proc), else by
    setting and restoring it under a lock."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode of every session file: what ``open()`` gives a new file (0o666 less the
    umask). ``tempfile.mkstemp`` makes 0o600, so files renamed into place are set to this, and
    a lab-mate who may read the CSVs may read the manifest too."""
    return 0o666 & ~current_umask()


def atomic_write_text(path: str | Path, text: str, prefix: str = ".tmp-",
                      session_file: bool = True) -> None:
    """Write ``path`` whole or not at all (temp file, fsync, rename, fsync of the folder),
    with the mode :func:`file_mode` gives; a ``session_file`` fails like the others when a
    failing disk is injected (:func:`inject`)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, file_mode())
        os.close(fd)
        opener = open_text if session_file else functools.partial(open, encoding="utf-8")
        with opener(tmp, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:
        dfd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


# ------------------------------------------------------------------------- the reserve
class SpaceReserve:
    """A file of ``RESERVE_BYTES`` in the session folder, deleted when a write fails so the
    manifest and the journal can still say why the run ended (and deleted at every end)."""

    def __init__(self, folder: str | Path, size: int = RESERVE_BYTES) -> None:
        self.path = Path(folder) / RESERVE_NAME
        self.held = False
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        except OSError:
            return  # no room even for this: the run is refused or fails on its first write
        try:
            os.posix_fallocate(fd, 0, size)
            self.held = True
        except (OSError, AttributeError):
            pass
        finally:
            os.close(fd)
        if not self.held:
            self.release()

    def release(self) -> None:
        """Give the space back (idempotent, never raises)."""
        self.held = False
        try:
            self.path.unlink(missing_ok=True)
        except OSError:
            pass


def trim_torn_tail(path: str | Path) -> None:
    """Cut a line a failed write left half-written, so the file parses (never raises)."""
    try:
        with open(path, "rb+") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            if size == 0:
                return
            back = min(size, 64 * 1024)
            f.seek(size - back)
            tail = f.read(back)
            if tail.endswith(b"\n"):
                return
            cut = tail.rfind(b"\n")
            f.truncate(size - back + cut + 1 if cut >= 0 else size - back)
    except OSError:
        pass


def describe(exc: OSError) -> str:
    """``[Errno 28] No space left on device: 'file'`` without the directories."""
    name = Path(exc.filename).name if exc.filename else None
    text = f"[Errno {exc.errno}] {exc.strerror}" if exc.errno else str(exc)
    return f"{text} ({name})" if name else text


# ------------------------------------------------------------------------- opening files
# which session files ``only=`` picks (by file name)
FILE_KINDS: dict[str, Callable[[str], bool]] = {
    "manifest": lambda name: name == "manifest.json" or (
        name.startswith(".manifest-") and name.endswith(".tmp")),
    "journal": lambda name: name == "journal.jsonl",
    "trials": lambda name: name[:2].isdigit() and name.endswith(".csv"),
    "responses": lambda name: name.startswith("responses") and name.endswith(".csv"),
}


class FailingStorage:
    """A disk that takes ``after`` bytes, then fails every write with ``errno`` (28: full,
    5: the stick was pulled out; then opening files fails too). Spelled as a URL like the
    serial ``fault://``: ``fault://disk?after=20000&errno=28``. With ``only`` (a name of
    ``FILE_KINDS``) just those files count and fail, e.g. ``&only=manifest``: the manifest's
    rewrites fill the disk while the journal and the trial files still write."""

    def __init__(self, after: int, errno: int = errno_mod.ENOSPC,
                 only: str | None = None) -> None:
        if only is not None and only not in FILE_KINDS:
            raise ValueError(f"only={only!r}: choose one of {', '.join(FILE_KINDS)}")
        self.after = int(after)
        self.errno = int(errno)
        self.only = only
        self.written = 0
        self.failures = 0
        self.failed_perf: float | None = None  # time.perf_counter() of the first failure
        self.first_failed: str | None = None  # the file name of the first failed write
        self._lock = threading.Lock()

    @classmethod
    def from_url(cls, url: str) -> FailingStorage:
        """``fault://disk?after=N[&errno=E][&only=KIND]``."""
        parts = urllib.parse.urlsplit(url)
        if parts.scheme != "fault":
            raise ValueError(f"expected fault://disk?after=N, got {url!r}")
        query = dict(urllib.parse.parse_qsl(parts.query))
        unknown = set(query) - {"after", "errno", "only"}
        if unknown or "after" not in query:
            raise ValueError(f"{url!r}: options are after=N (bytes), errno=E and "
                             f"only={'|'.join(FILE_KINDS)}")
        return cls(int(query["after"]), int(query.get("errno", errno_mod.ENOSPC)),
                   query.get("only"))

    def covers(self, path: Any) -> bool:
        """Whether writes to ``path`` go through this disk (every file without ``only``)."""
        return self.only is None or FILE_KINDS[self.only](Path(str(path)).name)

    def error(self, path: Any) -> OSError:
        """The error a failed write raises (and record when it first happened)."""
        with self._lock:
            self.failures += 1
            if self.failed_perf is None:
                self.failed_perf = time.perf_counter()
                self.first_failed = Path(str(path)).name
        return OSError(self.errno, os.strerror(self.errno), str(path))

    def take(self, n: int, path: Any) -> None:
        """Account for ``n`` more bytes, or raise when they do not fit."""
        with self._lock:
            fits = self.written + n <= self.after
            if fits:
                self.written += n
        if not fits:
            raise self.error(path)

    @property
    def gone(self) -> bool:
        """The storage itself is gone (EIO): nothing opens any more once it failed."""
        return self.errno == errno_mod.EIO and self.failed_perf is not None


class _FailingFile:
    """A text file on a :class:`FailingStorage`: whole writes go through or fail."""

    def __init__(self, inner: IO[str], disk: FailingStorage, path: Any) -> None:
        self._inner = inner
        self._disk = disk
        self._path = path

    def write(self, text: str) -> int:
        self._disk.take(len(text.encode("utf-8")), self._path)
        return self._inner.write(text)

    def __enter__(self) -> _FailingFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self._inner.close()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


_INJECTED: FailingStorage | None = None


def inject(disk: FailingStorage | None) -> None:
    """Put every session file opened from now on (in this process) on ``disk``; None undoes."""
    global _INJECTED
    _INJECTED = disk


def open_text(path: str | Path, mode: str, **kwargs: Any) -> Any:
    """``open(path, mode, encoding="utf-8", **kwargs)`` for a session file."""
    kwargs.setdefault("encoding", "utf-8")
    disk = _INJECTED
    if disk is not None and not disk.covers(path):
        disk = None  # a file this disk does not fail
    if disk is not None and disk.gone:
        raise disk.error(path)
    f = open(path, mode, **kwargs)  # noqa: SIM115 - the caller owns it
    return f if disk is None else _FailingFile(f, disk, path)


# ------------------------------------------------------------------------- unstarted runs
_BORN_WITH = {"manifest.json", "protocol.yaml", "rig.yaml", "journal.jsonl", RESERVE_NAME,
              ".session.lock"}  # rig.yaml: the rig profile's copy (launch.record_rig)


def discard_unstarted(session: Any) -> bool:
    """Remove a session folder that holds only what ``Session.create`` wrote (a refused
    checklist, devices that did not answer): no trial file, no answer, no resume. Anything
    else is recorded data and stays. True when the folder is gone."""
    folder = Path(session.path)
    manifest = getattr(session, "manifest", {}) or {}
    if manifest.get("resumes") or manifest.get("completed_trials"):
        return False
    try:
        names = {p.name for p in folder.iterdir()}
    except OSError:
        return False
    if names - _BORN_WITH - {n for n in names if n.startswith(".manifest-")}:
        return False
    close = getattr(session, "close", None)
    if close is not None:
        try:
            close()
        except OSError:
            pass
    shutil.rmtree(folder, ignore_errors=True)
    try:
        folder.parent.rmdir()  # the participant's folder, when this was all it held
    except OSError:
        pass
    return not folder.exists()
