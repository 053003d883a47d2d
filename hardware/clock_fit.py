"""A device clock on the host's clock: offset and drift by a minimum-delay (lower-envelope) fit.

Pure maths, no I/O. A device that stamps each frame with its own clock (the sensor board's
``micros()``) gives pairs ``(b, h)``: ``b`` the device's time of the sample, ``h`` the host's
monotonic time the frame arrived. Every arrival is late by the transmission plus a random
USB/scheduling delay that is never negative, so the points lie on or above the line

    h = offset_s + b / (1 + drift_ppm * 1e-6)

and the frames that came through fastest trace it from below. As NTP keeps the exchanges of
least delay, the fit keeps, per block of ``block_s``, the one frame of least delay; over a
sliding window of ``window_s`` it takes the line that lies under every kept point and is closest
to them in sum (the lower convex hull's edge above their mean device time), so it cannot be
pulled up by the delayed frames (docs/model.md, "One clock: the board's time on the host's").

A delay every frame has (the line's own transmission time) cannot be told from an offset by
one-way stamps: it stays in ``offset_s``. The uncertainty is the split-half disagreement: the
window's two halves are fitted on their own, and how far their lines part at the newest frame
is the offset's uncertainty, the difference of their slopes the drift's; where the line's
standard errors from the kept points' scatter about it are larger, they are taken instead.
"""

from __future__ import annotations

import heapq
import math
from collections import deque
from dataclasses import dataclass

PPM = 1e-6
MIN_SLOPE_SPAN_S = 1.0  # below this span of device time only the offset is fitted
BELOW_S = 1e-6  # a frame this far under the line moves it at once (finer is rounding noise)
REFIT_BLOCKS = 4  # the window's line is refitted every this many blocks (a frame below it: at once)
KEEP = 2  # frames of least delay kept per block
LOW_FRACTION = 0.05  # of the kept points (each block's fastest), this many may lie under the line
SEARCH_PPM = 50.0  # the robust line's slope is sought this far either side of the hull's
SEARCH_TOL = 5e-8  # ... to this (0.05 ppm)
NEAR_S = 1e-3  # only points this close above the hull shape the robust line
STARTUP_BLOCKS = 8  # until then every frame under the line moves it at once


@dataclass(frozen=True, slots=True)
class ClockFit:
    """One fit: ``host = offset_s + device / (1 + drift_ppm * 1e-6)`` in seconds.

    ``offset_s`` is the host time of the device's time zero; ``drift_ppm`` how much faster the
    device's clock runs than the host's (positive: fast); ``jitter_ms`` the standard deviation
    of the frames' delays above the line; the two uncertainties are split-half disagreements
    (0 while the window is too short to split)."""

    offset_s: float
    drift_ppm: float
    jitter_ms: float
    offset_uncertainty_ms: float
    drift_uncertainty_ppm: float
    frames: int
    window_s: float

    def host_time(self, device_s: float) -> float:
        """The host-clock time of device time ``device_s``."""
        return self.offset_s + device_s / (1.0 + self.drift_ppm * PPM)

    def as_record(self) -> dict[str, float | int]:
        """The fit as the manifest keeps it (rounded to what the numbers mean)."""
        return {
            "offset_s": round(self.offset_s, 9),
            "drift_ppm": round(self.drift_ppm, 3),
            "jitter_ms": round(self.jitter_ms, 4),
            "offset_uncertainty_ms": round(self.offset_uncertainty_ms, 4),
            "drift_uncertainty_ppm": round(self.drift_uncertainty_ppm, 3),
            "frames": self.frames,
            "window_s": round(self.window_s, 3),
        }


@dataclass(frozen=True, slots=True)
class _Line:
    """``h = a + s * b``."""

    a: float
    s: float

    def at(self, b: float) -> float:
        return self.a + self.s * b


def envelope_line(points: list[tuple[float, float]], slope: float = 1.0) -> _Line | None:
    """The line under every ``(b, h)`` point (sorted by ``b``) closest to them in sum: the
    lower hull's edge over their mean ``b``. With fewer than two points, or a span under
    ``MIN_SLOPE_SPAN_S``, the line of slope ``slope`` through the lowest point."""
    if not points:
        return None
    if len(points) < 2 or points[-1][0] - points[0][0] < MIN_SLOPE_SPAN_S:
        return _Line(min(h - slope * b for b, h in points), slope)
    hull: list[tuple[float, float]] = []
    for p in points:  # Andrew's monotone chain, lower half (the points come sorted by b)
        while len(hull) >= 2:
            (ob, oh), (pb, ph) = hull[-2], hull[-1]  # _cross inline: it runs per point
            if (pb - ob) * (p[1] - oh) - (ph - oh) * (p[0] - ob) > 0.0:
                break
            hull.pop()
        hull.append(p)
    mean_b = sum(b for b, _ in points) / len(points)
    for p, q in zip(hull, hull[1:], strict=False):
        if q[0] >= mean_b:
            s = (q[1] - p[1]) / (q[0] - p[0])
            return _Line(p[1] - s * p[0], s)
    return _Line(hull[-1][1] - slope * hull[-1][0], slope)  # unreachable: mean_b <= max b


def _below_cost(points: list[tuple[float, float]], s: float, m: int) -> tuple[float, float]:
    """For slope ``s``: the offset that leaves ``m`` points under the line, and the quantile
    regression's loss there (``tau`` = the share of points under it)."""
    r = [h - s * b for b, h in points]
    low = heapq.nsmallest(m + 1, r)
    a = low[m]
    tau = (m + 0.5) / len(r)
    # sum of tau * (x - a) over all x, plus (a - x) over the m under the line
    return tau * (sum(r) - len(r) * a) + (m * a - sum(low[:m])), a


def robust_line(points: list[tuple[float, float]], below: int, slope: float = 1.0) -> _Line | None:
    """The lower envelope that lets ``below`` points lie under it: a low-quantile regression
    line, so one frame that came through unusually fast (the host's latency floor dips for a
    moment) cannot tilt it, as it tilts the hull's edge. Found by golden-section search of the
    slope near the hull's (the loss is convex in it); the hull's line is kept unless the
    search beats it, so points on one line give that line exactly."""
    hull = envelope_line(points, slope)
    if hull is None or below < 1 or points[-1][0] - points[0][0] < MIN_SLOPE_SPAN_S:
        return hull
    # only points near the floor have a say: a stretch of late frames (a USB hiccup) has none
    points = [p for p in points if p[1] - hull.at(p[0]) <= NEAR_S]
    if len(points) <= 4 * below or points[-1][0] - points[0][0] < MIN_SLOPE_SPAN_S:
        return hull
    best_cost, _ = _below_cost(points, hull.s, below)
    lo, hi = hull.s - SEARCH_PPM * PPM, hull.s + SEARCH_PPM * PPM
    g = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = _below_cost(points, x1, below)[0], _below_cost(points, x2, below)[0]
    while hi - lo > SEARCH_TOL:
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = _below_cost(points, x1, below)[0]
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = _below_cost(points, x2, below)[0]
    s = (lo + hi) / 2.0
    cost, a = _below_cost(points, s, below)
    return _Line(a, s) if cost < best_cost * (1.0 - 1e-9) else hull


def _standard_errors(points: list[tuple[float, float]], line: _Line,
                      at_b: float) -> tuple[float, float]:
    """(offset at ``at_b`` in ms, drift in ppm): a regression line's standard errors, from the
    points' scatter about ``line``."""
    n = len(points)
    mean_b = sum(b for b, _ in points) / n
    sxx = sum((b - mean_b) ** 2 for b, _ in points)
    rms = math.sqrt(sum((h - line.at(b)) ** 2 for b, h in points) / (n - 2))
    return (rms * math.sqrt(1.0 / n + (at_b - mean_b) ** 2 / sxx) * 1e3,
            rms / math.sqrt(sxx) / line.s / line.s / PPM)


class ClockSync:
    """The online fit of one device clock. ``add(b, h)`` for every frame returns its sample
    time on the host clock, from the fit made so far; ``fit`` is the latest fit."""

    def __init__(self, window_s: float = 30.0, block_s: float = 0.25) -> None:
        if not (block_s > 0.0 and window_s >= 4 * block_s):
            raise ValueError(f"need block_s > 0 and window_s >= 4 blocks, got {block_s!r}, "
                             f"{window_s!r}")
        self.window_s = float(window_s)
        self.block_s = float(block_s)
        self.reset()

    def reset(self) -> None:
        """Forget everything (the device restarted its clock)."""
        self._kept: deque[list[tuple[float, float]]] = deque()  # per block: least delay (b, h)
        self._sums: deque[tuple[int, float, float]] = deque()  # (n, sum r, sum r^2) per block
        self._block: list[tuple[float, float]] = []
        self._block_end = -math.inf
        self._line: _Line | None = None
        self._newest = 0.0
        self._blocks = 0
        self.frames = 0

    @property
    def fit(self) -> ClockFit | None:
        """The latest fit (None before the first frame); made when asked for, since the
        split halves cost two more hulls."""
        return None if self._line is None else self._summary(self._newest)

    def add(self, device_s: float, host_s: float) -> float:
        """Take one frame; return its sample time on the host clock."""
        if device_s >= self._block_end:
            self._close_block()
            self._block_end = (math.floor(device_s / self.block_s) + 1) * self.block_s
        self._block.append((device_s, host_s))
        self.frames += 1
        self._newest = device_s
        line = self._line
        if line is None or (host_s < line.at(device_s) - BELOW_S
                            and len(self._kept) < STARTUP_BLOCKS):  # the line was wrong
            self._refit(extra=(device_s, host_s))
            line = self._line
        assert line is not None
        t = line.at(device_s)
        return t if t <= host_s else host_s  # one of the few under the line: never after it

    # -- the fit --------------------------------------------------------------------------
    def _close_block(self) -> None:
        block = self._block
        if not block:
            return
        self._block = []
        s = self._line.s if self._line is not None else 1.0
        self._kept.append(sorted(sorted(block, key=lambda p: p[1] - s * p[0])[:KEEP]))
        self._sums.append((len(block), 0.0, 0.0))  # its residuals are added below
        newest = block[-1][0]
        while self._kept and self._kept[0][0][0] < newest - self.window_s:
            self._kept.popleft()
            self._sums.popleft()
        self._blocks += 1
        if (self._line is None or self._blocks % REFIT_BLOCKS == 0
                or len(self._kept) < STARTUP_BLOCKS):
            self._refit()  # drift moves the line slowly: a refit per second is enough
        line = self._line
        assert line is not None
        a, s = line.a, line.s
        r = [h - a - s * b for b, h in block]
        self._sums[-1] = (len(r), sum(r), sum(x * x for x in r))

    def _points(self) -> list[tuple[float, float]]:
        return [p for kept in self._kept for p in kept]

    def _below(self, points: list[tuple[float, float]]) -> int:
        """How many of ``points`` the robust line may leave under it (none while starting
        up)."""
        if len(self._kept) < STARTUP_BLOCKS:
            return 0
        return int(LOW_FRACTION * len(points))

    def _refit(self, extra: tuple[float, float] | None = None) -> None:
        points = self._points()
        if extra is not None:
            points.append(extra)
        slope = self._line.s if self._line is not None else 1.0
        self._line = robust_line(points, self._below(points), slope)

    def _summary(self, newest_b: float) -> ClockFit:
        line = self._line
        assert line is not None
        points = self._points() or self._block[:1]
        off_u = drift_u = 0.0
        half = len(points) // 2
        if half >= 2 and points[-1][0] - points[0][0] >= 2 * MIN_SLOPE_SPAN_S:
            first = robust_line(points[:half], self._below(points[:half]), line.s)
            second = robust_line(points[half:], self._below(points[half:]), line.s)
            if first is not None and second is not None:
                off_u = abs(first.at(newest_b) - second.at(newest_b)) / 2 * 1e3
                drift_u = abs(1.0 / first.s - 1.0 / second.s) / 2 / PPM
            # the two halves can agree and both be off (a floor that moves within the window):
            # the line's standard error from the kept points' scatter about it bounds them
            se_off, se_drift = _standard_errors(points, line, newest_b)
            off_u, drift_u = max(off_u, se_off), max(drift_u, se_drift)
        n = sum(k for k, _, _ in self._sums)
        if n > 1:
            mean = sum(m for _, m, _ in self._sums) / n
            var = max(0.0, sum(q for _, _, q in self._sums) / n - mean * mean)
            jitter_ms = math.sqrt(var * n / (n - 1)) * 1e3
        else:
            jitter_ms = 0.0
        span = points[-1][0] - points[0][0] if points else 0.0
        return ClockFit(line.a, (1.0 / line.s - 1.0) / PPM, jitter_ms, off_u, drift_u,
                        self.frames, span)
