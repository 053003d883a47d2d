"""The tick watchdog: a thread that opens the hand while the loop is stuck inside one tick.

The loop itself can only notice a control mode that stalled once the mode returns, and until
then the hand keeps its last command. This thread looks at the loop from outside: when a
tick has been running for longer than the limit (the sensor watchdog, the same bound as for
old sensor data), it calls ``on_stall`` once, which takes the emergency path (trip, open the
hand under the envelope's lock, stop the loop). It runs on wall-clock runs only: a virtual
clock moves only when the loop sleeps, so a stuck dry run shows as stuck instead.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import Protocol

from hardware.base import Clock
from orchestrator.control import realtime as rt


class Watched(Protocol):
    """What the watchdog reads of the loop: whether a tick runs, and since when."""

    in_tick: bool
    tick_started: float

    @property
    def mode_name(self) -> str: ...


class StallWatch:
    """``with StallWatch(loop, clock, limit_s, on_stall):`` around ``loop.run()``."""

    def __init__(self, loop: Watched, clock: Clock, limit_s: float,
                 on_stall: Callable[[str], None]) -> None:
        self.loop = loop
        self.clock = clock
        self.limit_s = float(limit_s)
        self.on_stall = on_stall
        self.fired: str | None = None
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self._fifo: int | None = None  # the loop's SCHED_FIFO priority, when it has one

    def __enter__(self) -> StallWatch:
        try:  # called on the loop's thread: a real-time loop would starve a normal watchdog
            if os.sched_getscheduler(0) == os.SCHED_FIFO:
                self._fifo = os.sched_getparam(0).sched_priority
        except (AttributeError, OSError):
            pass
        if not getattr(self.clock, "is_virtual", False):
            self._thread = threading.Thread(target=self._watch, name="tick-watchdog",
                                            daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._done.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)

    def _watch(self) -> None:
        if self._fifo is not None:  # above the loop, as the key and sensor readers are
            try:
                rt.set_fifo(0, min(self._fifo + 1, 99))
            except OSError:
                pass  # the loop got SCHED_FIFO, so this is not expected; the watch still runs
        # a quarter of the limit: a stall is caught within 1.25 x the limit at the latest
        every = self.limit_s / 4
        while not self._done.wait(every):
            loop = self.loop
            started = loop.tick_started
            if not loop.in_tick:
                continue
            stuck = self.clock.now() - started
            if stuck > self.limit_s and loop.in_tick and loop.tick_started == started:
                self.fired = (f"control mode {loop.mode_name} stuck in one tick for "
                              f"{stuck:.2f} s (limit: the sensor watchdog, {self.limit_s:g} s)")
                self.on_stall(self.fired)
                return
