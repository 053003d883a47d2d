"""A cyclictest-like probe of this machine's timer latency, in Python: one thread wakes at
absolute 1 kHz deadlines on the loop's own clock (``MonotonicClock.sleep_until``) and records
how late each wake-up is. SCHED_FIFO where permitted, so it measures what a ``--rt`` run gets."""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from orchestrator.control import realtime as rt
from orchestrator.control.clock import MonotonicClock

PROBE_RATE_HZ = 1000.0


@dataclass(frozen=True, slots=True)
class ProbeResult:
    """Wake-up lateness in seconds, and the policy the probe thread ran under."""

    lateness_s: np.ndarray
    policy: str

    def percentile(self, p: float) -> float:
        """Lateness percentile (s)."""
        return float(np.percentile(self.lateness_s, p)) if self.lateness_s.size else 0.0

    @property
    def missed_pct(self) -> float:
        """Share of 1 kHz deadlines a loop waking this late would have skipped."""
        if not self.lateness_s.size:
            return 0.0
        period = 1.0 / PROBE_RATE_HZ
        skipped = np.floor(self.lateness_s / period).clip(min=0).sum()
        return float(100.0 * skipped / (self.lateness_s.size + skipped))


def timer_probe(seconds: float = 2.0, priority: int | None = None) -> ProbeResult:
    """Measure for ``seconds``; ``priority`` asks for SCHED_FIFO (falls back when refused)."""
    n = max(1, int(seconds * PROBE_RATE_HZ))
    late = np.empty(n)
    policy = ["SCHED_OTHER"]

    def body() -> None:
        if priority is not None:
            try:
                rt.set_fifo(0, priority)
                policy[0] = f"SCHED_FIFO {priority}"
            except OSError:
                policy[0] = "SCHED_OTHER (SCHED_FIFO refused)"
        clock = MonotonicClock()
        t0 = clock.now() + 0.001
        for k in range(n):
            deadline = t0 + k / PROBE_RATE_HZ
            clock.sleep_until(deadline)
            late[k] = clock.now() - deadline

    t = threading.Thread(target=body, name="timer-probe")
    t.start()
    t.join()
    return ProbeResult(late, policy[0])
