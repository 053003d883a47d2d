"""The tick watchdog: a thread that opens the hand while the loop is stuck inside one tick,
and ends the run for a loop that cannot end it itself.

The loop itself can only notice a control mode that stalled once the mode returns, and until
then the hand keeps its last command. This thread looks at the loop from outside, every
quarter of the limit (the sensor watchdog, the same bound as for old sensor data):

- a call into a mode or a handler hook (``plugin_calls.Calls``) running past the limit on the
  wall clock, on every clock, virtual included;
- on wall-clock runs, a whole tick running past the limit (a driver that hangs);

either calls ``on_stall`` once, which takes the emergency path (trip, open the hand under the
envelope's lock, stop the loop). A virtual clock moves only when the loop sleeps, so there
the tick itself is not timed, only the calls. When the loop was asked to stop (by ``x``, a
signal, a fault or the watchdog itself) and has still not returned ``grace_s`` later, its
thread is stuck where nothing can interrupt it: ``on_stuck`` is called once, from this thread,
to end the run for it (``orchestrator.run_takeover``).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from typing import Protocol

from hardware.base import Clock
from orchestrator.control import realtime as rt
from orchestrator.control.plugin_calls import Calls

GRACE_S = 0.25  # from a stop request to giving up on the loop's thread (Ctrl-C: out in 1 s)


class Watched(Protocol):
    """What the watchdog reads of the loop: whether a tick runs and since when, the call into
    outside code it is in, and when it was asked to stop (wall clock)."""

    in_tick: bool
    tick_started: float
    stop_requested_at: float | None

    @property
    def calls(self) -> Calls | None: ...

    @property
    def mode_name(self) -> str: ...


class StallWatch:
    """``with StallWatch(loop, clock, limit_s, on_stall):`` around ``loop.run()``."""

    def __init__(self, loop: Watched, clock: Clock, limit_s: float,
                 on_stall: Callable[[str], None],
                 on_stuck: Callable[[str], None] | None = None,
                 grace_s: float = GRACE_S) -> None:
        self.loop = loop
        self.clock = clock
        self.limit_s = float(limit_s)
        self.on_stall = on_stall
        self.on_stuck = on_stuck
        self.grace_s = float(grace_s)
        self.fired: str | None = None
        self.took_over: str | None = None
        self._timed = not getattr(clock, "is_virtual", False)  # the tick itself: wall runs
        self._done = threading.Event()
        self._end_lock = threading.Lock()
        self._stuck_done = threading.Event()  # on_stuck returned (it ends the process, as a rule)
        self._thread: threading.Thread | None = None
        self._fifo: int | None = None  # the loop's SCHED_FIFO priority, when it has one

    def __enter__(self) -> StallWatch:
        try:  # called on the loop's thread: a real-time loop would starve a normal watchdog
            if os.sched_getscheduler(0) == os.SCHED_FIFO:
                self._fifo = os.sched_getparam(0).sched_priority
        except (AttributeError, OSError):
            pass
        self._thread = threading.Thread(target=self._watch, name="tick-watchdog", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        with self._end_lock:  # either the loop came back in time, or on_stuck ends the run
            self._done.set()
            taken = self.took_over is not None
        if taken:  # came back too late: wait while on_stuck writes the end (and exits)
            self._stuck_done.wait()
        if self._thread is not None:
            self._thread.join(timeout=1.0)

    def _watch(self) -> None:
        if self._fifo is not None:  # above the loop, as the key and sensor readers are
            try:
                rt.set_fifo(0, min(self._fifo + 1, 99))
            except OSError:
                pass  # the loop got SCHED_FIFO, so this is not expected; the watch still runs
        # a quarter of the limit: a stall is caught within 1.25 x the limit at the latest
        every = min(self.limit_s / 4, self.grace_s / 5)
        while not self._done.wait(every):
            if self.fired is None:
                self.fired = self._stalled()
                if self.fired is not None:
                    self.on_stall(self.fired)
            asked = self.loop.stop_requested_at
            if (self.on_stuck is not None and asked is not None
                    and time.monotonic() - asked > self.grace_s):
                with self._end_lock:
                    if self._done.is_set():
                        return
                    self.took_over = (f"the loop's thread did not stop within "
                                      f"{self.grace_s:g} s of the stop request")
                try:
                    self.on_stuck(self.took_over)
                finally:
                    self._stuck_done.set()
                return

    def _stalled(self) -> str | None:
        """Why the loop is stuck now, or None."""
        loop = self.loop
        if loop.calls is not None:
            overrun = loop.calls.overrun()
            if overrun is not None or loop.calls.current is not None:
                return overrun  # a call in progress speaks for the tick (it names its code)
        if not self._timed:
            return None
        started = loop.tick_started
        if not loop.in_tick:
            return None
        stuck = self.clock.now() - started
        if stuck > self.limit_s and loop.in_tick and loop.tick_started == started:
            return (f"control mode {loop.mode_name} stuck in one tick for {stuck:.2f} s "
                    f"(limit: the sensor watchdog, {self.limit_s:g} s)")
        return None
