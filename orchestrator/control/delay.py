"""A time-based delay line (4.3.3): what the controller would have seen ``tau`` seconds ago.

Samples are kept by their own time stamps, not by count, so late, early, uneven or
out-of-order arrivals still give the value that was current at ``t - tau`` (zero-order hold).
"""

from __future__ import annotations

import math
from bisect import bisect_right


class DelayLine:
    """Zero-order-hold delay in time. Before any sample at or before ``t - tau`` it reads 0.0."""

    def __init__(self, tau_s: float = 0.12, history_s: float = 5.0) -> None:
        if not history_s > 0.0:
            raise ValueError(f"history must be > 0 s, got {history_s!r}")
        self._history_s = float(history_s)
        self._t: list[float] = []
        self._v: list[float] = []
        self._tau = 0.0
        self.tau_s = tau_s

    @property
    def tau_s(self) -> float:
        """The delay in seconds; settable while running (delay-preference trials)."""
        return self._tau

    @tau_s.setter
    def tau_s(self, value: float) -> None:
        if not (math.isfinite(value) and 0.0 <= value <= self._history_s):
            raise ValueError(f"delay must be in [0, {self._history_s:g}] s, got {value!r}")
        self._tau = float(value)

    def push(self, t: float, value: float) -> None:
        """Record ``value`` as measured at time ``t`` (any order)."""
        ts = self._t
        if ts and t < ts[-1]:
            i = bisect_right(ts, t)
            ts.insert(i, t)
            self._v.insert(i, value)
        else:
            ts.append(t)
            self._v.append(value)
        if len(ts) > 64 and ts[32] < ts[-1] - self._history_s:  # a whole block is past history
            self._prune()

    def value_at(self, t: float) -> float:
        """The latest value measured at or before ``t - tau``; 0.0 if there is none."""
        i = bisect_right(self._t, t - self._tau)
        return self._v[i - 1] if i else 0.0

    def clear(self) -> None:
        """Forget every sample (a new handshake or run)."""
        self._t.clear()
        self._v.clear()

    def __len__(self) -> int:
        return len(self._t)

    def _prune(self) -> None:
        # Keep one sample older than the horizon: it is the held value at the horizon.
        i = bisect_right(self._t, self._t[-1] - self._history_s) - 1
        if i > 0:
            del self._t[:i]
            del self._v[:i]
