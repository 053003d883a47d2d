"""Pure maths of the FSR 402 in its voltage divider, and the cubic-through-origin fits.

No I/O, standard library only. The orchestrator's sensor chain uses the forward direction
(ADC counts -> gram-force -> F_h); the simulator uses the inverse (F_h -> counts), so the
orchestrator's estimate recovers the simulated force.

Divider (docs/hardware.md, "The voltage divider"): FSR between 5 V and the ADC node, RM to
ground, ``V = Vcc * RM / (RM + R_fsr)``, so ``R_fsr = RM * (1023 / a - 1)`` for ADC count ``a``.
Maker's conversion (docs/model.md, "Per-sensor conversion"): ``G = 1/R_fsr``; gram-force
``G / 6.42857e-7`` when ``R_fsr > 600 ohm``, else ``(G - 0.00075) / 3.2639e-7``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

RM_OHM = 3300.0
ADC_MAX = 1023
LOW_FORCE_SLOPE = 6.42857e-7  # S per gram-force, R_fsr > 600 ohm
HIGH_FORCE_SLOPE = 3.2639e-7  # S per gram-force, R_fsr <= 600 ohm
HIGH_FORCE_OFFSET = 0.00075  # S
BRANCH_OHM = 600.0
NEWTON_PER_GRAM_FORCE = 9.80665e-3


@dataclass(frozen=True, slots=True)
class FsrConversion:
    """Per-sensor conversion ADC count -> gram-force (the maker's rough fit by default)."""

    rm_ohm: float = RM_OHM
    noise_counts: int = 3
    low_slope: float = LOW_FORCE_SLOPE
    high_slope: float = HIGH_FORCE_SLOPE
    high_offset: float = HIGH_FORCE_OFFSET
    branch_ohm: float = BRANCH_OHM

    def resistance(self, counts: int) -> float:
        """FSR resistance in ohm for an ADC count (inf at 0 counts, 0 at full scale)."""
        if counts <= 0:
            return math.inf
        if counts >= ADC_MAX:
            return 0.0
        return self.rm_ohm * (ADC_MAX / counts - 1.0)

    def gram_force(self, counts: int) -> float:
        """Gram-force on one FSR from its ADC count; a few counts of noise read as 0."""
        if counts <= self.noise_counts:
            return 0.0
        r = self.resistance(counts)
        if r == 0.0:
            r = self.rm_ohm * (ADC_MAX / (ADC_MAX - 0.5) - 1.0)  # half a count below full scale
        g = 1.0 / r
        if r > self.branch_ohm:
            return g / self.low_slope
        return max(0.0, (g - self.high_offset) / self.high_slope)

    def counts_for_gram_force(self, grams: float) -> int:
        """The ADC count whose reading is closest to ``grams`` (the inverse, for simulation)."""
        if not grams > 0.0:
            return 0
        g = grams * self.low_slope
        if g <= 0.0 or 1.0 / g <= self.branch_ohm:
            g = grams * self.high_slope + self.high_offset
        r = 1.0 / g
        counts = round(ADC_MAX * self.rm_ohm / (self.rm_ohm + r))
        counts = min(ADC_MAX, max(0, counts))
        return counts if counts > self.noise_counts else self.noise_counts + 1


@dataclass(frozen=True, slots=True)
class OriginCubic:
    """``y = a3*x**3 + a2*x**2 + a1*x``: a cubic through the origin, used increasing on x >= 0.

    Both the FSR calibration (2.6, x = gram-force sum -> F_h in N) and the force map
    (4.6, F_r in N -> q_ref - q0 in ticks) have this shape.
    """

    a3: float
    a2: float
    a1: float

    def __call__(self, x: float) -> float:
        return ((self.a3 * x + self.a2) * x + self.a1) * x

    def derivative(self, x: float) -> float:
        """dy/dx at ``x``."""
        return (3.0 * self.a3 * x + 2.0 * self.a2) * x + self.a1

    def is_increasing_on(self, lo: float, hi: float) -> bool:
        """True when the derivative is positive everywhere on ``[lo, hi]``."""
        points = [lo, hi]
        if self.a3 > 0.0:  # convex derivative: its minimum may lie inside the interval
            points.append(min(max(-self.a2 / (3.0 * self.a3), lo), hi))
        return all(self.derivative(p) > 0.0 for p in points)

    def inverse(self, y: float, hi: float, tol: float = 1e-9) -> float:
        """The x in ``[0, hi]`` with ``self(x) == y`` (bisection + Newton); clamps outside."""
        if y <= 0.0:
            return 0.0
        if y >= self(hi):
            return hi
        lo_x, hi_x = 0.0, hi
        x = y / self.a1 if self.a1 > 0 else hi / 2
        x = min(max(x, lo_x), hi_x)
        for _ in range(100):
            fx = self(x) - y
            if abs(fx) <= tol * max(1.0, abs(y)):
                return x
            if fx > 0:
                hi_x = x
            else:
                lo_x = x
            d = self.derivative(x)
            nx = x - fx / d if d > 0 else (lo_x + hi_x) / 2
            x = nx if lo_x < nx < hi_x else (lo_x + hi_x) / 2
        return x


# Thesis defaults (docs/model.md: 2.6 and 4.6).
THESIS_FSR_CUBIC = OriginCubic(2.86e-9, -1.85e-5, 0.049)  # gram-force sum -> F_h [N]
THESIS_FORCE_MAP = OriginCubic(0.02, -2.86, 157.2)  # F_r [N] -> q_ref - q0 [ticks]
