"""The run's side of the guardian (:mod:`hardware.guardian`): start it before the hand is
activated, stamp the heartbeat every tick, and trip when it acted or died.

The heartbeat is a shared-memory stamp: twice a tick (at its start and before its command)
the loop writes ``time.monotonic_ns()`` into 8 bytes the guardian maps too, and reads one
byte back (did the guardian act while this
process was frozen?). No system call, no lock: the loop pays a few hundred nanoseconds
(bench/loop.py measures it). A thread of this process blocks on the guardian's pipe: ``A``
(it acted) or EOF (it died) take the emergency path at once, even between ticks.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hardware.base import Clock
from hardware.guardian import ACTED_AT, ACTED_NS, BEAT, SHM_BYTES, stamps
from hardware.guardian_record import read_guardian_record

if TYPE_CHECKING:  # a type only: the API builds on control/, never the other way
    from orchestrator.api.devices import GuardianOpen

READY_TIMEOUT_S = 10.0  # a guardian that has not said ready by then is a failed start
VIRTUAL_BOUND_S = 2.0  # a virtual-clock dry run keeps no real-time promise: a 2 s freeze


class GuardianError(Exception):
    """The guardian could not be started: the run must not start."""


def frozen_reason(frozen_ms: float) -> str:
    """The run's reason when it comes back from a freeze the guardian acted on."""
    return f"frozen for {frozen_ms:.0f} ms; the guardian opened the hand"


def stuck_reason(mode: str, stuck_s: float) -> str:
    """The reason when the process was alive but its loop stuck inside one tick."""
    return (f"control mode {mode} stuck in one tick for {stuck_s:.2f} s; the guardian opened "
            "the hand")


def bound_for(clock: Clock, timeout_s: float) -> float:
    """The heartbeat bound the guardian applies: the protocol's on a real clock."""
    return max(timeout_s, VIRTUAL_BOUND_S) if getattr(clock, "is_virtual", False) else timeout_s


class GuardianLink:
    """One guardian process and its three channels (see :mod:`hardware.guardian`)."""

    def __init__(self, proc: subprocess.Popen[bytes], ctl_w: int, life_r: int, shm: Any,
                 timeout_s: float, on_trouble: Callable[[str, str], None]) -> None:
        self.proc = proc
        self.pid = proc.pid
        self.timeout_s = timeout_s
        self.session_dir = Path()
        self.on_trouble = on_trouble
        self._ctl_w = ctl_w
        self._life_r = life_r
        self._shm = shm
        self._words = stamps(shm)
        self._last_ns = time.monotonic_ns()
        self.max_gap_ns = 0  # the longest heartbeat gap while armed: the margin to the bound
        self._closing = False
        self._reported = False
        self._report_lock = threading.Lock()
        self._loop: Any = None
        self._watcher = threading.Thread(target=self._watch, name="guardian-watch",
                                         daemon=True)

    # -- starting ---------------------------------------------------------------------------
    @classmethod
    def start(cls, *, hand_fd: int, open_first: bytes, open_repeat: bytes, session_dir: Path,
              timeout_s: float, clock: Clock, port: str,
              on_trouble: Callable[[str, str], None]) -> GuardianLink:
        """Spawn the guardian with its own copy of ``hand_fd``; return once it is ready.
        ``open_first`` / ``open_repeat`` are the hand kind's ``GuardianOpen`` bytes."""
        import json
        import mmap

        shm_fd = _shared_fd()
        shm = mmap.mmap(shm_fd, SHM_BYTES)
        words = stamps(shm)
        words[BEAT] = time.monotonic_ns()
        words.release()
        ctl_r, ctl_w = os.pipe()
        life_r, life_w = os.pipe()
        offset = None if getattr(clock, "is_virtual", False) else time.perf_counter() - (
            clock.now())
        cfg = {"hand_fd": hand_fd, "ctl_fd": ctl_r, "life_fd": life_w, "shm_fd": shm_fd,
               "main_pid": os.getpid(), "timeout_s": timeout_s,
               "open_first": open_first.hex(), "open_repeat": open_repeat.hex(),
               "session": str(session_dir), "port": port, "clock_offset": offset}
        try:
            # its own session: Ctrl-C, a closed terminal or tmux going away signal the run's
            # process group, and the guardian must outlive exactly those
            proc = subprocess.Popen(
                [sys.executable, "-m", "hardware.guardian", json.dumps(cfg)],
                pass_fds=(hand_fd, ctl_r, life_w, shm_fd), stdin=subprocess.DEVNULL,
                start_new_session=True, close_fds=True)
        except OSError as exc:
            for fd in (ctl_r, ctl_w, life_r, life_w, shm_fd):
                os.close(fd)
            raise GuardianError(f"the guardian could not start: {exc}") from None
        for fd in (ctl_r, life_w, shm_fd):  # the guardian's ends: ours would hide its death
            os.close(fd)
        link = cls(proc, ctl_w, life_r, shm, timeout_s, on_trouble)
        link.session_dir = Path(session_dir)
        link._await_ready()
        link._watcher.start()
        return link

    def _await_ready(self) -> None:
        import select

        if select.select([self._life_r], [], [], READY_TIMEOUT_S)[0]:
            if os.read(self._life_r, 1) == b"R":
                return
        self._closing = True
        self.proc.kill()
        self.proc.wait()
        self._close_fds()
        raise GuardianError(f"the guardian did not start within {READY_TIMEOUT_S:g} s "
                            f"({_how_ended(self.proc)})")

    # -- the loop's side --------------------------------------------------------------------
    def beat(self) -> None:
        """Every tick: stamp the heartbeat; trip if the guardian acted while we were away."""
        clock = time.monotonic_ns
        now = clock()
        self._words[BEAT] = now
        # the gap as the guardian sees it: from the last stamp to this one being in memory
        # (a process starved between reading the clock and the write is silent that long)
        gap = clock() - self._last_ns
        if gap > self.max_gap_ns:
            self.max_gap_ns = gap
        if self._shm[ACTED_AT] and not self._reported:
            self._acted(gap / 1e6)
        self._last_ns = now

    def arm(self, loop: Any, on_trouble: Callable[[str, str], None]) -> None:
        """The loop is about to tick: it stamps the heartbeat from now on, the bound applies,
        and trouble goes to ``on_trouble(reason, journal event)`` (the run's emergency path).
        Called on the loop's thread: a SCHED_FIFO loop (``--rt``) puts the guardian one
        above it, as the key reader and the tick watchdog are, or it could starve it."""
        self.on_trouble = on_trouble
        self._loop = loop
        _above_the_loop(self.pid)
        self.beat()
        self.max_gap_ns = 0
        loop.beat = self.beat
        self._say(b"a")

    def disarm(self, loop: Any) -> None:
        """The loop ended (the hand is open): only the run's death matters now."""
        loop.beat = None
        self._say(b"d")

    def close(self) -> None:
        """Say goodbye and wait for the guardian to end (idempotent)."""
        if self._closing:
            return
        self._closing = True
        self._say(b"q")
        try:
            self.proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._watcher.join(timeout=1.0)
        self._close_fds()

    # -- the watcher thread -----------------------------------------------------------------
    def _watch(self) -> None:
        while True:
            try:
                data = os.read(self._life_r, 64)
            except OSError:
                data = b""
            if b"A" in data:
                self._heard_act()
            if not data:
                if not self._closing:
                    try:
                        self.proc.wait(timeout=0.05)
                    except subprocess.TimeoutExpired:
                        pass
                    self.on_trouble(f"the guardian process ended ({_how_ended(self.proc)}); "
                                    "a run is never left unguarded", "guardian_lost")
                return

    def _heard_act(self) -> None:
        """The guardian's notice, on this thread: heard at once, this process was running and
        only its loop was stuck (in a tick: a controller that never returns); heard late,
        the whole process was frozen and has just come back."""
        now = time.monotonic_ns()
        late_ms = (now - int(self._words[ACTED_NS])) / 1e6
        loop = self._loop
        if getattr(loop, "in_tick", False) and late_ms < 0.5e3 * self.timeout_s:
            stuck = loop.clock.now() - loop.tick_started
            calls = getattr(loop, "calls", None)  # a call into plug-in code names that code
            in_call = calls.in_call() if calls is not None else None
            reason = (f"{in_call}; the guardian opened the hand" if in_call is not None
                      else stuck_reason(loop.mode_name, stuck))
            self._acted((now - self._last_ns) / 1e6, reason, "tick_stalled")
        else:
            self._acted((now - self._last_ns) / 1e6)

    def _acted(self, frozen_ms: float, reason: str | None = None,
               event: str = "guardian_opened") -> None:
        with self._report_lock:
            if self._reported:
                return
            self._reported = True
        self.on_trouble(reason or frozen_reason(frozen_ms), event)

    # -- plumbing ---------------------------------------------------------------------------
    def _say(self, what: bytes) -> None:
        try:
            os.write(self._ctl_w, what)
        except OSError:  # it is gone: the watcher reports that
            pass

    def _close_fds(self) -> None:
        for fd in (self._ctl_w, self._life_r):
            try:
                os.close(fd)
            except OSError:
                pass
        try:
            self._words.release()
            self._shm.close()
        except (BufferError, ValueError):
            pass


@contextmanager
def guarding(link: GuardianLink | None, loop: Any, on_trouble: Callable[[str, str], None],
             note: Callable[..., None], update_manifest: Callable[..., None]) -> Iterator[None]:
    """Arm ``link`` around ``loop.run()``; after it, journal the longest heartbeat gap and
    put the guardian's record in the manifest when it acted. A run without one: nothing."""
    if link is None:
        yield
        return
    link.arm(loop, on_trouble)
    try:
        yield
    finally:
        link.disarm(loop)
        note("safety", "guardian_disarmed", max_heartbeat_gap_ms=round(link.max_gap_ns / 1e6, 1))
        record = read_guardian_record(link.session_dir)
        if record is not None and record.get("guardian_pid") == link.pid:
            try:
                update_manifest(guardian=record)
            except OSError:  # a full disk: the run's end reports it; guardian.json has it all
                pass


def start_for(hand: Any, session: Any, safety: Any, clock: Clock,
              on_trouble: Callable[[str, str], None],
              opening: GuardianOpen) -> GuardianLink | None:
    """The guardian of a run on ``hand`` (connected, not yet active), writing the hand kind's
    ``opening`` bytes when it acts, journaled; None when the port has no descriptor to share
    (a test double), which the journal says too."""
    fd_of = getattr(hand, "guardian_fd", None)
    fd = fd_of() if fd_of is not None else None
    if fd is None:
        session.journal("safety", "guardian_unavailable",
                        why=f"the hand's port {getattr(hand, 'port', '?')} has no descriptor")
        return None
    bound = bound_for(clock, float(safety.guardian_timeout_s))
    link = GuardianLink.start(hand_fd=fd, open_first=opening.first,
                              open_repeat=opening.repeat, session_dir=Path(session.path),
                              timeout_s=bound, clock=clock,
                              port=str(getattr(hand, "port", "")), on_trouble=on_trouble)
    session.journal("safety", "guardian_started", pid=link.pid, timeout_s=bound)
    return link


def _above_the_loop(pid: int) -> None:
    try:
        if os.sched_getscheduler(0) != os.SCHED_FIFO:
            return
        prio = min(os.sched_getparam(0).sched_priority + 1, 99)
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(prio))
    except (AttributeError, OSError):
        pass  # the loop got SCHED_FIFO, so this is not expected; the guardian still runs


def _shared_fd() -> int:
    """A descriptor of SHM_BYTES of memory both processes can map."""
    try:
        fd = os.memfd_create("handshake-guardian")
    except (AttributeError, OSError):  # no memfd: an unlinked temporary file does the same
        import tempfile

        fd, name = tempfile.mkstemp(prefix="handshake-guardian-")
        os.unlink(name)
    os.ftruncate(fd, SHM_BYTES)
    return fd


def _how_ended(proc: subprocess.Popen[bytes]) -> str:
    code = proc.poll()
    if code is None:
        return "still running"
    if code < 0:
        import signal

        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"
