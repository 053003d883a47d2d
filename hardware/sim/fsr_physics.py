"""The sensors run backwards: a force on the palm -> the ADC counts the board would read.

Model (documented for the tests and the analysis):

- The palm sensors see ``F_palm`` (N): the participant's squeeze plus a share of the robot's
  grip that presses the hand onto the palm (``SimWorld.palm_coupling``).
- ``x = THESIS_FSR_CUBIC^-1(F_palm)`` is the gram-force sum FSR1 + FSR2 the orchestrator's
  forward chain (2.5, 2.6) expects; FSR1 takes ``share1 * x``, FSR2 the rest. FSR3 sits at
  the edge of the palm and takes ``share3 * x``: it mostly tells contact, it is not in F_h.
- Each sensor's gram-force goes through the inverse of the maker's conversion
  (``FsrConversion.counts_for_gram_force``) to an ADC count, so the forward chain recovers
  ``F_palm`` up to the ADC's quantisation (about 1 % at 2 N, far less above).
- Saturation: an FSR 402 stops responding near 20-25 N (docs/hardware.md, "The FSR 402").
  Each sensor's gram-force is clipped at ``saturation_gf`` (1600 gf of the maker's fit, about
  790 counts). With the default shares the estimate of F_h is exact up to about 55 N (the
  first sensor saturates), reads low above, and is flat at about 61 N once both sensors are
  clipped. The load cell does not saturate below its full scale (1023 counts).

Only the tables are built with numpy; the per-sample path is plain Python.
"""

from __future__ import annotations

import random
import struct
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hardware.fsr.model import ADC_MAX, FsrConversion, OriginCubic


class TabulatedInverse:
    """``x`` for ``y = cubic(x)`` on ``[0, y_max]``, from a table with linear interpolation.

    OriginCubic.inverse iterates; this answers in a few float operations, which is what the
    per-sample path of a fast dry run can afford. Beyond ``y_max`` it falls back to iterating.
    """

    def __init__(self, cubic: OriginCubic, y_max: float, y_step: float) -> None:
        if not (y_max > 0.0 and y_step > 0.0):
            raise ValueError(f"need y_max > 0 and y_step > 0, got {y_max!r}, {y_step!r}")
        x_hi = 1.0
        while cubic(x_hi) < y_max:
            x_hi *= 2.0
            if x_hi > 1e12:
                raise ValueError(f"{cubic} never reaches {y_max}")
        if not cubic.is_increasing_on(0.0, x_hi):
            raise ValueError(f"{cubic} is not increasing on [0, {x_hi:g}]; it has no inverse")
        self.cubic = cubic
        self.y_step = float(y_step)
        self._x_hi = x_hi
        n = int(np.ceil(y_max / y_step)) + 1
        self.y_max = (n - 1) * self.y_step
        xs = np.linspace(0.0, x_hi, 400_001)
        ys = ((cubic.a3 * xs + cubic.a2) * xs + cubic.a1) * xs
        self._table: list[float] = np.interp(np.arange(n) * self.y_step, ys, xs).tolist()
        self._inv_step = 1.0 / self.y_step
        self._last = n - 1

    def __call__(self, y: float) -> float:
        if y <= 0.0:
            return 0.0
        pos = y * self._inv_step
        i = int(pos)
        if i >= self._last:
            if y <= self.y_max:
                return self._table[self._last]
            hi = self._x_hi
            while self.cubic(hi) < y:
                hi *= 2.0
            return self.cubic.inverse(y, hi=hi)
        lo = self._table[i]
        return lo + (self._table[i + 1] - lo) * (pos - i)


def _float_at(bits: int) -> float:
    return float(struct.unpack("<d", struct.pack("<q", bits))[0])


def _bits_of(x: float) -> int:
    return int(struct.unpack("<q", struct.pack("<d", x))[0])


_TABLE_FROM_GF = 1e-6  # the table starts here: below, the product with the slope underflows


class StepTable:
    """A non-decreasing integer function of a float on ``[start, limit]`` as its thresholds:
    ``table(x) == fn(x)`` bit for bit, found by one C-level bisection instead of the float
    work of ``fn``. Each threshold is the smallest float where ``fn`` reaches a value, found by
    bisecting the floats themselves; so it is exact wherever ``fn`` does not decrease.
    ``monotone`` says whether it does not on the whole range (checked at every threshold and
    between them on a fine grid); when it does decrease somewhere, use ``fn`` itself."""

    def __init__(self, fn: Callable[[float], int], start: float, limit: float) -> None:
        lo_bits, hi_bits = _bits_of(float(start)), _bits_of(float(limit))
        first, last = fn(float(start)), fn(float(limit))
        self.start, self.limit = float(start), float(limit)
        self.values = list(range(first, last + 1))
        self.thresholds: list[float] = []
        for value in self.values:
            lo, hi = lo_bits, hi_bits  # fn(hi) >= value; the smallest such float is wanted
            while lo < hi:
                mid = (lo + hi) // 2
                if fn(_float_at(mid)) >= value:
                    hi = mid
                else:
                    lo = mid + 1
            self.thresholds.append(_float_at(lo))
        grid = np.linspace(self.start, self.limit, 20_001).tolist()
        self.monotone = first <= last and all(
            self(x) == fn(x) for x in [*self.thresholds, *grid])

    def __call__(self, x: float) -> int:
        """``fn(x)`` for ``start <= x <= limit``."""
        return self.values[bisect_right(self.thresholds, x) - 1]


@dataclass(frozen=True, slots=True)
class LoadCell:
    """The sensorized palm's load cell as a 4th ADC channel: ``counts = F / newton_per_count``.

    The default matches the FSR-calibration example in docs/design.md (0.1 N per count, so
    full scale is 102.3 N).
    """

    newton_per_count: float = 0.1
    offset_counts: int = 0
    noise_counts: float = 0.0

    def counts(self, force_n: float, rng: random.Random | None = None) -> int:
        """ADC count for ``force_n`` newtons on the palm (clipped to 0..1023)."""
        c = force_n / self.newton_per_count + self.offset_counts
        if self.noise_counts and rng is not None:
            c += rng.gauss(0.0, self.noise_counts)
        return min(ADC_MAX, max(0, round(c)))

    def force(self, counts: int) -> float:
        """Newtons for an ADC count (what the calibration fit reads)."""
        return (counts - self.offset_counts) * self.newton_per_count


class InverseFsrChain:
    """F_palm (N) and the hand's placement -> ADC counts of FSR1, FSR2, FSR3."""

    def __init__(
        self,
        conversion: FsrConversion,
        cubic: OriginCubic,
        saturation_gf: float = 1600.0,
        f_max: float = 150.0,
        f_step: float = 0.005,
        *,
        tabulated: bool = False,
    ) -> None:
        """``tabulated``: look each count up in a threshold table (:class:`StepTable`), built
        here (about 0.1 s), which gives the same counts faster: for the fast path, which
        builds one chain per process and asks it millions of times."""
        self.conversion = conversion
        self.cubic = cubic
        self.saturation_gf = float(saturation_gf)
        self.x_of_force = TabulatedInverse(cubic, f_max, f_step)
        self._to_counts = (self._counts_of_grams() if tabulated
                           else conversion.counts_for_gram_force)

    def counts(
        self,
        F_palm: float,
        share1: float,
        share3: float,
        noise_counts: float = 0.0,
        rng: random.Random | None = None,
    ) -> tuple[int, int, int]:
        """ADC counts (FSR1, FSR2, FSR3) for ``F_palm`` newtons on the palm; 0 when unloaded."""
        if not F_palm > 0.0:
            return (0, 0, 0)
        x = self.x_of_force(F_palm)
        sat = self.saturation_gf
        to_counts = self._to_counts
        c1 = to_counts(min(share1 * x, sat))
        c2 = to_counts(min((1.0 - share1) * x, sat))
        c3 = to_counts(min(share3 * x, sat))
        if noise_counts and rng is not None:
            c1, c2, c3 = (_jitter(c, noise_counts, rng) for c in (c1, c2, c3))
        return (c1, c2, c3)

    def _counts_of_grams(self) -> Callable[[float], int]:
        """The conversion's inverse on ``[0, saturation_gf]``: a threshold table when the
        inverse does not decrease there (the maker's fit: it only does past its branch, at
        about 2600 gf), else the conversion's own method."""
        exact = self.conversion.counts_for_gram_force
        start = _TABLE_FROM_GF
        table = (StepTable(exact, start, self.saturation_gf) if self.saturation_gf > start
                 else None)
        if table is not None and table.monotone:  # below start (and 0): the method itself
            values, thresholds = table.values, table.thresholds

            def to_counts(g: float) -> int:  # StepTable.__call__, one frame less a call
                return values[bisect_right(thresholds, g) - 1] if g >= start else exact(g)

            return to_counts
        return exact

    def saturation_force(self, share1: float) -> float:
        """F_h above which the forward chain's estimate stops rising (first sensor saturates)."""
        x = self.saturation_gf / max(share1, 1.0 - share1)
        return self.cubic(x)


def _jitter(counts: int, sd: float, rng: random.Random) -> int:
    """ADC noise on a loaded sensor, kept in range."""
    if counts == 0:
        return 0
    return min(ADC_MAX, max(0, round(counts + rng.gauss(0.0, sd))))
