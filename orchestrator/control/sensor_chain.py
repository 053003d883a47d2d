"""The FSR chain (2.1, 2.5, 2.6): ADC counts -> per-sensor force -> ``F_h`` and contact.

Pure: no I/O. Per-sensor gram-force comes from ``hardware.fsr.model.FsrConversion`` (the
maker's conversion by default, replaceable by calibration data); ``x = g1 + g2`` goes through
the calibrated cubic to give ``F_h`` in newtons.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hardware.base import ForceReading
from hardware.fsr.model import ADC_MAX, THESIS_FSR_CUBIC, FsrConversion, OriginCubic

# the sensor model's reading is the device API's ForceReading (orchestrator.api): one type
ChainReading = ForceReading


def _split_exact(F_h: float, g1: float, g2: float, scale: float) -> tuple[float, float]:
    """FSR1, FSR2 in newtons with ``FSR1 + FSR2 == F_h`` bit for bit (the rig's file meaning)."""
    f1 = g1 * scale
    # a + (b - a) can miss b by an ulp, and a tie can skip it for every f2; nudging f1 by
    # an ulp or two changes the rounding, so a few tries always find an exact pair.
    for _ in range(8):
        f2 = F_h - f1
        for cand in (f2, math.nextafter(f2, math.inf), math.nextafter(f2, -math.inf)):
            if f1 + cand == F_h:
                return f1, cand
        f1 = math.nextafter(f1, -math.inf)
    return F_h - f2, f2  # unreachable in practice; keeps the sum as close as floats allow


class SensorChain:
    """ADC counts of FSR1..3 (and an optional 4th load-cell channel, ignored) -> ChainReading.

    Per-sensor newtons are each sensor's gram-force times ``F_h / x``, so FSR1 + FSR2 equals
    ``F_h``; with ``x == 0`` the cubic's slope at the origin is used, so FSR3 alone still reads.
    Contact (2.1) is any of FSR1..3 at or above ``contact_threshold_n``.
    """

    def __init__(
        self,
        conversion: FsrConversion = FsrConversion(),  # noqa: B008 - frozen, immutable default
        cubic: OriginCubic = THESIS_FSR_CUBIC,
        contact_threshold_n: float = 0.1,
    ) -> None:
        if not contact_threshold_n > 0.0:
            raise ValueError(f"contact threshold must be > 0 N, got {contact_threshold_n!r}")
        if not cubic.a1 > 0.0:
            raise ValueError(f"FSR cubic must rise from the origin (a1 > 0), got a1={cubic.a1!r}")
        self.conversion = conversion
        self.cubic = cubic
        self.contact_threshold_n = float(contact_threshold_n)
        # every count the 10-bit ADC can send, converted once: the same numbers, no call a tick
        self._gram = tuple(conversion.gram_force(a) for a in range(ADC_MAX + 1))

    def evaluate(self, raw: Sequence[int]) -> ChainReading:
        """Evaluate one sample's raw counts ``(FSR1, FSR2, FSR3[, load cell])``."""
        if len(raw) < 3:
            raise ValueError(f"sensor sample needs 3 FSR channels, got {len(raw)}: {tuple(raw)!r}")
        a1, a2, a3 = raw[0], raw[1], raw[2]
        table = self._gram
        if type(a1) is int and type(a2) is int and type(a3) is int and (
            0 <= a1 <= ADC_MAX and 0 <= a2 <= ADC_MAX and 0 <= a3 <= ADC_MAX
        ):
            g1, g2, g3 = table[a1], table[a2], table[a3]
        else:  # counts from elsewhere (floats, numpy, out of range): convert each
            gram = self.conversion.gram_force
            g1, g2, g3 = gram(a1), gram(a2), gram(a3)
        x = g1 + g2
        if x > 0.0:
            F_h = self.cubic(x)
            scale = F_h / x
            f1, f2 = _split_exact(F_h, g1, g2, scale)
        else:
            F_h = 0.0
            scale = self.cubic.a1
            f1 = f2 = 0.0
        f3 = g3 * scale
        thr = self.contact_threshold_n
        contact = f1 >= thr or f2 >= thr or f3 >= thr
        return ChainReading((f1, f2, f3), F_h, contact)
