"""A wire tap on an emulated SoftHand: one line per frame the device receives.

Each line is ``<time.monotonic_ns()> <hex bytes>``, e.g.
``81234567890123 3A 3A 01 06 82 00 00 00 00 82``. CLOCK_MONOTONIC is system-wide on Linux, so
a test in another process can set the stamp beside its own ``time.monotonic_ns()`` (a key
press, a signal) and measure how long the command took to reach the wire. Lines are flushed
as they are written. The stamp is wall time on purpose: it is a diagnostic of the real
machine, never an input to the run's logic, which keeps its own clock.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path


class WireTap:
    """Appends ``<monotonic_ns> <hex>`` lines to ``path`` (line-buffered, thread-safe)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file = open(self.path, "a", buffering=1, encoding="ascii")  # noqa: SIM115
        self._lock = threading.Lock()
        self.frames = 0

    def record(self, t_ns: int, frame: bytes) -> None:
        """Write one received frame stamped ``t_ns`` (a ``time.monotonic_ns()`` value)."""
        line = f"{t_ns} {frame.hex(' ').upper()}\n"
        with self._lock:
            if self._file.closed:
                return
            self._file.write(line)
            self.frames += 1

    @staticmethod
    def now_ns() -> int:
        """The stamp for a frame arriving now."""
        return time.monotonic_ns()

    def close(self) -> None:
        """Stop recording (idempotent)."""
        with self._lock:
            self._file.close()


def read_tap(path: str | Path) -> list[tuple[int, bytes]]:
    """The ``(monotonic_ns, frame bytes)`` pairs of a tap file, in order (a torn line is
    skipped: the writer may still be running)."""
    out: list[tuple[int, bytes]] = []
    for line in Path(path).read_text(encoding="ascii").splitlines():
        stamp, _, hexed = line.partition(" ")
        try:
            out.append((int(stamp), bytes.fromhex(hexed)))
        except ValueError:
            continue
    return out
