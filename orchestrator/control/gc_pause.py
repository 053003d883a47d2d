"""No garbage-collector pause inside a tick.

``TickCollector.start`` collects once, freezes what setup built (``gc.freeze``: the protocol,
the drivers, the modules -- never scanned again) and turns automatic collection off. The loop
then calls ``idle(deadline)`` just before it sleeps: the young generation is collected there
when it is due and the slack before the deadline allows, and a full collection runs between
trials (the hand is open then). Each collection is reported, with its wall-clock duration, to
``on_collect`` (the orchestrator journals it).
"""

from __future__ import annotations

import gc
from collections.abc import Callable
from dataclasses import dataclass

from hardware.base import Clock
from orchestrator.control.clock import MonotonicClock


@dataclass(frozen=True, slots=True)
class Collection:
    """One collection the loop ran between its ticks."""

    where: str  # "slack" or "between trials"
    generation: int
    duration_s: float
    collected: int


class TickCollector:
    """Collects only where the loop says it may: in its idle slack, or between trials."""

    def __init__(self, clock: Clock, period_s: float, *,
                 on_collect: Callable[[Collection], None] | None = None,
                 between_trials: Callable[[], bool] | None = None,
                 slack_fraction: float = 0.5) -> None:
        self.clock = clock
        self.min_slack_s = slack_fraction * period_s
        self.on_collect = on_collect
        self.between_trials = between_trials
        self.count = 0  # collections run, and their total and longest duration
        self.total_s = 0.0
        self.max_s = 0.0
        self.frozen = 0
        self._wall = MonotonicClock()  # a collection costs real time, even on a virtual clock
        self._was_enabled = gc.isenabled()
        self._in_trial = False
        self._full_due = False
        self._started = False

    def start(self) -> None:
        """Collect, freeze the survivors, and stop automatic collection."""
        self._was_enabled = gc.isenabled()
        gc.disable()
        gc.collect()
        gc.freeze()
        self.frozen = gc.get_freeze_count()
        self._started = True

    def stop(self) -> None:
        """Unfreeze and give collection back to the interpreter (as it was before)."""
        if not self._started:
            return
        self._started = False
        gc.unfreeze()
        if self._was_enabled:
            gc.enable()

    def idle(self, deadline: float) -> None:
        """Called by the loop between ticks: collect if due and there is room before
        ``deadline``; a full collection once after each trial."""
        if self.between_trials is not None:
            between = self.between_trials()
            if not between:
                self._in_trial = True
            elif self._in_trial:
                self._in_trial, self._full_due = False, True
        if self._full_due:
            self._full_due = False
            self._collect(2, "between trials")
            return
        counts = gc.get_count()
        t0, t1, _t2 = gc.get_threshold()
        if counts[0] < t0:
            return
        if deadline - self.clock.now() < self.min_slack_s:
            return  # no room now: the next idle moment will do it
        self._collect(1 if counts[1] >= t1 else 0, "slack")

    def _collect(self, generation: int, where: str) -> None:
        a = self._wall.now()
        collected = gc.collect(generation)
        c = Collection(where, generation, self._wall.now() - a, collected)
        self.count += 1
        self.total_s += c.duration_s
        self.max_s = max(self.max_s, c.duration_s)
        if self.on_collect is not None:
            self.on_collect(c)
