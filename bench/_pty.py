"""Bench helpers for pseudo-terminals: emulator subprocesses that never outlive the bench, and
the bare pty round trip (the OS's own floor) to compare a driver against.

    with Emulator("qb-hand") as hand_path, Emulator("fsr-board", "--rate", "200") as fsr_path:
        ...
"""

from __future__ import annotations

import ctypes
import os
import select
import shutil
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


def unprivileged_prefix() -> tuple[list[str] | None, str]:
    """(the command prefix that runs this Python as ``nobody``, "") or (None, why not).

    ``[]`` when already unprivileged. Where the Python installation is readable by root only,
    ``nobody`` keeps one capability, CAP_DAC_READ_SEARCH, to read it; the exclusive-tty rule
    is lifted by CAP_SYS_ADMIN only, so such a process is as unprivileged as a tty sees it."""
    if sys.platform != "linux":
        return None, "ptys with TIOCEXCL and inotify: Linux"
    if os.geteuid() != 0:
        return [], ""
    setpriv = shutil.which("setpriv")
    if not setpriv:
        return None, "running as root without setpriv: cannot drop to an unprivileged user"
    base = [setpriv, "--reuid=nobody", "--regid=nogroup", "--clear-groups"]
    read = ["--inh-caps=+dac_read_search", "--ambient-caps=+dac_read_search"]
    probe = "import os, serial, rich, transitions; print(os.geteuid())"
    why = ""
    # with the read capability first: a test's files sit in root's 0700 temp folders, and a
    # venv's python may run for nobody while those stay unreadable to it
    for prefix in (base + read, base):
        done = subprocess.run([*prefix, sys.executable, "-c", probe], capture_output=True,
                              text=True, cwd="/", env={**os.environ, "PYTHONPATH": str(ROOT)})
        if done.returncode == 0 and done.stdout.strip() == "65534":
            return prefix, ""
        why = (done.stderr.strip().splitlines()[-1:] or [done.stdout])[0]
    return None, f"cannot run this Python as an unprivileged user: {why}"


class Emulator:
    """``handshake emulate <device> <args>`` as a subprocess; ``start()`` returns the pty path
    it prints on its first line. Its own session, so a Ctrl-C reaches the bench first and the
    bench stops it in order (``stop()``: SIGTERM, then SIGKILL after ``grace_s``)."""

    def __init__(self, device: str, *args: str, start_timeout_s: float = 15.0,
                 prefix: list[str] | None = None) -> None:
        self.argv = [*(prefix or []), sys.executable, "-m", "orchestrator", "emulate", device,
                     *args]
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
            raise RuntimeError(f"{' '.join(self.argv)} printed no device path: {line!r}")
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
