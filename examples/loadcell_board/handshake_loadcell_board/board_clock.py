"""The board's clock on the host's: pure arithmetic, no I/O.

The board stamps each sample with its ``micros()``; the host sees the frame some time later
(the USB path adds 0..a few ms, never less than nothing). So ``host - board`` is the true
offset plus a delay that is never negative, and its smallest value over the last few seconds
is the offset the host can trust. A window of ``window_s`` keeps the board's drift (crystal
tolerance, tens of ppm) from piling up: at 100 ppm a 2 s window is off by at most 0.2 ms.
"""

from __future__ import annotations

import collections

from handshake_loadcell_board.codec import T_MOD


class BoardClock:
    """Board microseconds (32-bit, wrapping) -> seconds on the host's clock."""

    __slots__ = ("_epoch", "_last_raw", "_mins", "window_s")

    def __init__(self, window_s: float = 2.0) -> None:
        if not window_s > 0:
            raise ValueError(f"the clock window must be > 0 s, not {window_s}")
        self.window_s = float(window_s)
        self._epoch = 0
        self._last_raw: int | None = None
        # (board seconds, host - board) with increasing offsets: a monotonic queue of minima
        self._mins: collections.deque[tuple[float, float]] = collections.deque()

    def reset(self) -> None:
        """The board reset: its ``micros()`` starts from zero again."""
        self._epoch = 0
        self._last_raw = None
        self._mins.clear()

    def unwrap(self, t_us: int) -> int:
        """The board's time in microseconds since its reset, across ``micros()`` wraps."""
        last = self._last_raw
        if last is not None and t_us < last and last - t_us > T_MOD // 2:
            self._epoch += T_MOD
        self._last_raw = t_us
        return self._epoch + t_us

    def add(self, board_us: int, host_s: float) -> float:
        """Take one (unwrapped board time, arrival on the host) pair; the sample's time on
        the host's clock."""
        board_s = board_us * 1e-6
        offset = host_s - board_s
        mins = self._mins
        while mins and mins[-1][1] >= offset:
            mins.pop()
        mins.append((board_s, offset))
        while mins[0][0] < board_s - self.window_s:
            mins.popleft()
        return board_s + mins[0][1]
