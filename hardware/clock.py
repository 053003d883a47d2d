"""The one clock. Every time stamp in a run comes from one of these objects.

It lives in ``hardware`` so the emulators can pace themselves on it without importing the
orchestrator; ``orchestrator.control.clock`` re-exports it.

``MonotonicClock`` is wall-clock paced (``time.perf_counter``); ``VirtualClock`` only moves
when the loop sleeps on it, so a dry run goes as fast as the CPU allows and is deterministic.
"""

from __future__ import annotations

import threading
import time


class MonotonicClock:
    """Real time: seconds from ``time.perf_counter`` since the clock was made."""

    is_virtual = False

    def __init__(self, spin_s: float = 0.0002) -> None:
        self._t0 = time.perf_counter()
        self._spin_s = spin_s

    def now(self) -> float:
        """Seconds since this clock was created."""
        return time.perf_counter() - self._t0

    def sleep_until(self, deadline: float) -> None:
        """Sleep coarsely, then spin the last ``spin_s`` so ticks land close to the deadline."""
        while True:
            remaining = deadline - self.now()
            if remaining <= 0:
                return
            if remaining > self._spin_s:
                time.sleep(remaining - self._spin_s)


class VirtualClock:
    """Simulated time that jumps to each deadline; thread-safe reads."""

    is_virtual = True

    def __init__(self, start: float = 0.0) -> None:
        self._t = float(start)
        self._lock = threading.Lock()

    def now(self) -> float:
        """The current simulated time in seconds."""
        return self._t

    def sleep_until(self, deadline: float) -> None:
        """Jump to ``deadline`` (never backwards)."""
        with self._lock:
            if deadline > self._t:
                self._t = float(deadline)

    def advance(self, seconds: float) -> None:
        """Move time forward by ``seconds`` (tests and emulators)."""
        self.sleep_until(self._t + seconds)
