"""What the orchestrator does when a session write fails, and how it writes a run's end so a
full disk or a vanished drive still ends in one clear line (docs/safety.md, "full disk").

A mixin of :class:`orchestrator.run.orchestrator.Orchestrator`: it uses the orchestrator's envelope,
hand, clock, session, box and ``note``/``_stop``; it keeps the first failed write in
``_storage_error``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from hardware.base import DeviceError
from orchestrator.core.exit_codes import ExitCode
from orchestrator.operator.snapshot import Snapshot
from orchestrator.recording import storage

EXIT_OK, EXIT_FAILED = ExitCode.OK, ExitCode.FAILED
FAILED = "session storage failed"
TRIALS_SAFE = "every trial file is complete"
STALE = ("the manifest keeps its last good state (status 'running'; `handshake analyze "
         "--include-aborted` reads the session)")


class RunRecord:
    """The storage side of a run's end (mixed into ``Orchestrator``)."""

    _storage_error: OSError | None = None  # the first failed session write
    _reserve: storage.SpaceReserve | None = None
    _judged: OSError | None = None  # the failure _judge_storage saw (None: none yet)

    def _hold_reserve(self) -> None:
        """Keep room for the last words (released at the end, or when a write fails)."""
        self._reserve = storage.SpaceReserve(self.session.path)  # type: ignore[attr-defined]

    def _storage_failed(self, exc: OSError) -> None:
        """Disk full or storage gone: open the hand before anything else, then end the run
        (the end frees the reserve and writes what it still can)."""
        reason = f"{FAILED}: {storage.describe(exc)}"
        env = self.envelope  # type: ignore[attr-defined]
        with env.lock:
            env.trip(reason, "loop", self.clock.now())  # type: ignore[attr-defined]
            try:
                self.hand.open()  # type: ignore[attr-defined]
            except DeviceError:
                pass  # the loop's exit path tries again and records the failure
        if self._storage_error is None:
            self._storage_error = exc
            self.note("safety", "storage_failed", error=storage.describe(exc))  # type: ignore[attr-defined]
        self._stop("loop", reason, EXIT_FAILED)  # type: ignore[attr-defined]

    def _safely(self, write: Any) -> OSError | None:
        """Do one session write on the way out; a failure is kept, never raised (the hand is
        open by now), and returned."""
        try:
            write()
        except OSError as exc:
            if self._storage_error is None:
                self._storage_error = exc
            return exc
        return None

    def _release_reserve(self) -> None:
        if self._reserve is not None:
            self._reserve.release()

    def _judge_storage(self, completed: bool, reason: str,
                       code: ExitCode) -> tuple[bool, str, ExitCode]:
        """How the run ended once storage is counted: a good run whose record failed is a
        failed run; another reason gets the storage failure added."""
        self._judged = self._storage_error
        if self._storage_error is None:
            return completed, reason, code
        failed = f"{FAILED}: {storage.describe(self._storage_error)}"
        if completed:  # a write after the last trial failed: the trials themselves are whole
            return False, f"{failed} after the last trial: {TRIALS_SAFE}", EXIT_FAILED
        if FAILED not in reason:
            reason = f"{reason}; {failed}"
        return completed, reason, code or EXIT_FAILED  # a run ended by q still failed here

    def _write_end(self, t: float, status: str, reason: str, code: ExitCode, opened: bool,
                   torn: list[Path], ended_utc: str) -> tuple[str, str, ExitCode]:
        """The manifest's last update, files cut back to whole lines after a failure, and the
        panel's last frame; what to tell the operator."""
        session = self.session  # type: ignore[attr-defined]
        if self._storage_error is not None and self._judged is None:
            # the journal's last line was the first write to fail: the manifest says so
            done, reason, code = self._judge_storage(status == "completed", reason, code)
            status = "completed" if done else "aborted"
        first = self._storage_error is None  # nothing failed before the manifest's last update
        unwritten = self._safely(lambda: session.update_manifest(
            status=status, reason=reason, ended_utc=ended_utc, exit_code=code,
            hand_opened=opened))
        if self._storage_error is not None:
            for path in [*torn, Path(session.path) / "journal.jsonl"]:
                storage.trim_torn_tail(path)
        if unwritten is not None:
            reason = self._manifest_failed(unwritten, status, reason, first)
            if first:  # the journal may still take it: say there why the manifest is stale
                self.note("safety", "storage_failed",  # type: ignore[attr-defined]
                          error=storage.describe(unwritten))
                self._safely(self._flush_journal)  # type: ignore[attr-defined]
            code = code if code != EXIT_OK else EXIT_FAILED
            status = "aborted"
        box = self.box  # type: ignore[attr-defined]
        if box is not None:  # the last values stay on the panel, with how it ended
            last = box.value
            box.value = (replace(last, t=t, status=status, message=reason, prompt=None)
                         if last is not None else Snapshot(t=t, status=status, message=reason))
        return status, reason, code

    @staticmethod
    def _manifest_failed(exc: OSError, status: str, reason: str, first: bool) -> str:
        """The reason once the manifest's last update failed too, saying what is still safe."""
        if not first:
            return f"{reason}; the manifest could not be written either ({storage.describe(exc)})"
        failed = f"{FAILED}: {storage.describe(exc)}"
        if status == "completed":
            return f"{failed} writing the manifest's last update: {TRIALS_SAFE}; {STALE}"
        return f"{reason}; {failed}: {STALE}"
