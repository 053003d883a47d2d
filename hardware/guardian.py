"""The guardian: a small process that opens the hand when the run's process dies or freezes
(docs/safety.md, "The guardian"; docs/protocol-qb.md §2.3 for the bytes it sends to a SoftHand).

    python -m hardware.guardian '<json settings>'

It is started by :mod:`orchestrator.control.guardian_link` before the hand is activated and
inherits what it needs as file descriptors, so it never opens anything of the run's:

- ``hand_fd``: its own copy of the hand port (or the emulated hand's byte pipe); it can still
  write after the run's process is gone;
- ``ctl_fd``: the read end of a pipe only the run holds the write end of. EOF means the run's
  process died (the kernel closes its descriptors however it ends: SIGKILL, the OOM killer, a
  segfault); ``a``/``d`` arm and disarm the heartbeat bound, ``q`` is a clean goodbye;
- ``life_fd``: the write end of a pipe the run reads. The guardian never writes it except
  ``A`` (it acted) and ``R`` (it is ready); when the guardian dies the run reads EOF and trips;
- ``shm_fd``: 64 shared bytes. The control loop stamps ``time.monotonic_ns()`` into the first
  8 at each tick's start and before its command (a memory write: the loop pays no system
  call); the guardian sets byte 8 when it acted, so a frozen run that comes back sees it
  before its next command.

While armed, a stamp older than ``timeout_s`` is a frozen run. The guardian then writes the
hand kind's open bytes (``open_first``: for the SoftHand a resynchronisation run of zero bytes
and the open command), repeats ``open_repeat``, and records what it did in ``guardian.json``
(:mod:`hardware.guardian_record`). Both come as hex in its settings, so it knows no device's
codec. Standard library only: it must start fast and keep working whatever the run's process
is doing.
"""

from __future__ import annotations

import json
import mmap
import os
import select
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from hardware import guardian_record as rec

SHM_BYTES = 64
# The shared bytes as native 64-bit words (``stamps``): one aligned 8-byte store or load,
# never torn. struct.pack_into writes byte by byte, so a reader could see half a stamp
# (new low bytes, old high ones: seconds in the past) and act on a live run.
BEAT = 0  # word 0: the loop's last tick, monotonic ns
ACTED_AT = 8  # byte 8 (in word 1): 1 once the guardian acted
ACTED_NS = 2  # word 2: when it acted, monotonic ns (written before the flag)


def stamps(shm: mmap.mmap) -> memoryview:
    """The shared bytes as 64-bit words (release it before closing ``shm``)."""
    return memoryview(shm).cast("Q")
REPEAT_S = 0.010  # the open command again every 10 ms ...
DEATH_BURST_S = 0.3  # ... for 0.3 s after the run died, then the guardian lets the port go
WRITE_BUDGET_S = 0.05  # a port that takes no bytes for this long is not waited for

def _utc_now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


class Guardian:
    """One guardian, for one run (see the module docstring)."""

    def __init__(self, cfg: dict[str, Any]) -> None:
        self.hand_fd = int(cfg["hand_fd"])
        self.ctl_fd = int(cfg["ctl_fd"])
        self.life_fd = int(cfg["life_fd"])
        self.main_pid = int(cfg["main_pid"])
        self.timeout_ns = int(float(cfg["timeout_s"]) * 1e9)
        self.timeout_s = float(cfg["timeout_s"])
        self.session = Path(cfg["session"])
        self.port = str(cfg.get("port", ""))
        self.clock_offset = cfg.get("clock_offset")
        # the hand kind's GuardianOpen, as hex: all the guardian knows of the device
        self.burst = bytes.fromhex(str(cfg["open_first"]))
        self.open_frame = bytes.fromhex(str(cfg["open_repeat"]))
        self.shm = mmap.mmap(int(cfg["shm_fd"]), SHM_BYTES)
        self.words = stamps(self.shm)
        self.armed = False
        self.record: dict[str, Any] | None = None
        self.opens_sent = 0
        self.pidfd = _pidfd(self.main_pid)

    # -- the watch --------------------------------------------------------------------------
    def run(self) -> int:
        """Watch until the run says goodbye (0) or dies (the hand is opened first)."""
        self._tell(b"R")
        watched = [self.ctl_fd] + ([self.pidfd] if self.pidfd is not None else [])
        while True:
            wait = self._due()
            if wait == 0.0:
                continue
            ready = select.select(watched, [], [], wait)[0]
            if self.pidfd is not None and self.pidfd in ready:
                return self._died()
            if self.ctl_fd in ready:
                data = os.read(self.ctl_fd, 64)
                if not data:
                    return self._died()
                for ch in data:
                    if ch == ord("q"):
                        self._save()  # the repeats sent while the run was frozen
                        return 0
                    if ch in (ord("a"), ord("d")):
                        self.armed = ch == ord("a")

    def _silence_ns(self) -> int:
        return time.monotonic_ns() - int(self.words[BEAT])

    def _due(self) -> float | None:
        """Act or repeat when it is time; how long select() may then wait (None: forever)."""
        if not self.armed:
            return None
        silence = self._silence_ns()
        if silence < self.timeout_ns:
            return (self.timeout_ns - silence) / 1e9  # wake exactly when the bound runs out
        if self.record is None:
            self._act(rec.CAUSE_SILENT, silence)
            return 0.0
        self._send(self.open_frame)  # still frozen: keep the hand open
        return REPEAT_S

    # -- acting -----------------------------------------------------------------------------
    def _act(self, cause: str, silence_ns: int) -> None:
        """Open first, then say so: the record, the shared flag, the run's pipe."""
        self._send(self.burst)
        self.record = {"acted": True, "cause": cause, "silence_ms": round(silence_ns / 1e6, 1),
                       "opened_at_wall": _utc_now(), "opens_sent": self.opens_sent,
                       "main_pid": self.main_pid, "guardian_pid": os.getpid(),
                       "timeout_s": self.timeout_s, "port": self.port}
        self._save()  # before the run hears of it: what it reads back is already on disk
        self.words[ACTED_NS] = time.monotonic_ns()
        self.shm[ACTED_AT] = 1
        self._tell(b"A")

    def _died(self) -> int:
        """The run's process is gone: open (again), repeat for a while, record, let go."""
        silence = self._silence_ns()
        first = self.record is None
        if first:
            self._act(rec.CAUSE_DIED, silence)
        else:
            self._send(self.burst)  # it may have died in the middle of a frame after thawing
        end = time.monotonic() + DEATH_BURST_S
        while time.monotonic() < end:
            time.sleep(REPEAT_S)
            self._send(self.open_frame)
        self._save()
        if first:
            _note_death(self.session, self.record or {}, self.clock_offset)
        return 0

    def _send(self, data: bytes) -> None:
        """Write ``data`` whole within the budget; a dead port is counted, never fatal."""
        deadline = time.monotonic() + WRITE_BUDGET_S
        view = memoryview(data)
        try:
            while view:
                try:
                    n = os.write(self.hand_fd, view)
                except BlockingIOError:
                    n = 0
                view = view[n:]
                left = deadline - time.monotonic()
                if view and (left <= 0 or not select.select([], [self.hand_fd], [], left)[1]):
                    return
        except OSError:
            return
        self.opens_sent += 1

    def _tell(self, what: bytes) -> None:
        try:
            os.write(self.life_fd, what)
        except OSError:  # the run is gone or not listening: the record still says it
            pass

    def _save(self) -> None:
        if self.record is None:
            return
        self.record["opens_sent"] = self.opens_sent
        try:
            rec.write_guardian_record(self.session, self.record)
        except OSError as exc:
            print(f"guardian: cannot write {self.session / rec.RECORD_NAME}: {exc}",
                  file=sys.stderr)


def _note_death(session: Path, record: dict[str, Any], clock_offset: Any) -> None:
    """The run cannot record its own end: say it in the journal and the manifest, which
    would otherwise stay ``running`` with no reason."""
    reason = (f"the program died (pid {record.get('main_pid')}); the guardian opened the hand "
              f"{record.get('silence_ms', 0):.0f} ms after its last control tick")
    try:
        journal = session / "journal.jsonl"
        with open(journal, "a+b") as f:
            f.seek(0, os.SEEK_END)
            torn = f.tell() > 0 and (f.seek(-1, os.SEEK_END), f.read(1))[1] != b"\n"
            t = (time.perf_counter() - float(clock_offset)) if clock_offset is not None else (
                _last_t(journal))
            line = {"t": t, "utc": _utc_now(), "source": "safety", "event": "guardian_opened",
                    "reason": reason, "cause": record.get("cause"),
                    "opens_sent": record.get("opens_sent")}
            f.write((b"\n" if torn else b"") + json.dumps(line).encode() + b"\n")
            f.flush()
            os.fsync(f.fileno())
    except OSError:
        pass
    try:
        path = session / "manifest.json"
        manifest = json.loads(path.read_text(encoding="utf-8"))
        if manifest.get("status") in ("running", "resuming"):
            manifest.update(status="aborted", reason=reason, hand_opened=True,
                            guardian=record)
            rec.write_atomically(path, manifest)
    except (OSError, ValueError):
        pass


def _last_t(journal: Path) -> float:
    """The run-clock time of the journal's last good line (a virtual clock has no wall)."""
    for line in reversed(journal.read_text(encoding="utf-8", errors="replace").splitlines()):
        try:
            return float(json.loads(line)["t"])
        except (ValueError, KeyError, TypeError):
            continue
    return 0.0


def _pidfd(pid: int) -> int | None:
    try:
        return os.pidfd_open(pid)
    except (AttributeError, OSError):  # before Linux 5.3: the pipe's EOF alone
        return None


def main(argv: list[str]) -> int:
    """Entry point: one JSON argument with the descriptors and the bound."""
    if len(argv) != 1:
        print("usage: python -m hardware.guardian '<json settings>' (started by the run)",
              file=sys.stderr)
        return 2
    return Guardian(json.loads(argv[0])).run()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
