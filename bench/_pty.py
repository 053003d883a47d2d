"""Bench helpers for pseudo-terminals: emulator subprocesses that never outlive the bench, and
the bare pty round trip (the OS's own floor) to compare a driver against.

    with Emulator("qb-hand") as hand_path, Emulator("fsr-board", "--rate", "200") as fsr_path:
        ...
"""

from __future__ import annotations

import ctypes
import os
import select
import signal
import subprocess
import sys
import time
import tty
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """Run in the child before exec: SIGTERM it when the bench dies, even by SIGKILL (Linux)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass  # not Linux: Emulator.stop() in a finally is all we have


class Emulator:
    """``handshake emulate <device> <args>`` as a subprocess; ``start()`` returns the pty path
    it prints on its first line. Its own session, so a Ctrl-C reaches the bench first and the
    bench stops it in order (``stop()``: SIGTERM, then SIGKILL after ``grace_s``)."""

    def __init__(self, device: str, *args: str, start_timeout_s: float = 15.0) -> None:
        self.argv = [sys.executable, "-m", "orchestrator", "emulate", device, *args]
        self.start_timeout_s = start_timeout_s
        self.proc: subprocess.Popen[str] | None = None
        self.path = ""

    def start(self) -> str:
        """Spawn the emulator and wait (bounded) for its device path."""
        self.proc = subprocess.Popen(
            self.argv,
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            stdin=subprocess.DEVNULL,
            text=True,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], self.start_timeout_s)
        line = self.proc.stdout.readline().strip() if ready else ""
        if not line.startswith("/dev/"):
            self.stop()
            raise RuntimeError(f"{' '.join(self.argv[2:])} printed no device path: {line!r}")
        self.path = line
        return line

    def stop(self, grace_s: float = 3.0) -> None:
        """Terminate and reap the emulator (idempotent)."""
        proc, self.proc = self.proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(grace_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()

    def __enter__(self) -> str:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


class PtyRoundTrip:
    """The bare pty round trip: write one byte on the master, select() on the raw slave, read
    it back. No Python driver, no second thread: what the kernel's pty path alone costs."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)

    def once_ns(self) -> int:
        """One round trip in nanoseconds (perf_counter_ns)."""
        pc = time.perf_counter_ns
        t0 = pc()
        os.write(self.master, b"\x55")
        if not select.select([self.slave], [], [], 1.0)[0]:
            raise RuntimeError(f"bare pty {self.path}: the byte did not come back within 1 s")
        got = os.read(self.slave, 64)
        if got != b"\x55":
            # only another process holding our pty (one reopening a stale path) can do this
            raise RuntimeError(f"bare pty {self.path}: read {got!r} instead of b'U'; another "
                               "process has this pty open")
        return pc() - t0

    def close(self) -> None:
        """Close both ends."""
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass
