"""The wall clock an emulator keeps when no simulated world lends it one."""

from __future__ import annotations

import time


class WallClock:
    """Monotonic seconds; sleeping really sleeps (an ``orchestrator.api.Clock``)."""

    is_virtual = False

    def now(self) -> float:
        """Seconds since an arbitrary point, never going back."""
        return time.monotonic()

    def sleep_until(self, deadline: float) -> None:
        """Block until ``now() >= deadline``."""
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
