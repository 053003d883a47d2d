"""The force map (2.3, 4.5, 4.6): ``q_ref - q0 = cubic(F_r)`` and its exact inverse.

Pure: no I/O. The map is calibration data; one that is not strictly increasing over the
force range would give two closures for one force and is refused.
"""

from __future__ import annotations

import math

from hardware.fsr.model import THESIS_FORCE_MAP, OriginCubic


class ForceMap:
    """Robot force ``F_r`` (N) <-> closure ``q`` (ticks), for a hand first touched at ``q0``."""

    def __init__(self, cubic: OriginCubic = THESIS_FORCE_MAP, f_range_n: float = 60.0) -> None:
        if not (math.isfinite(f_range_n) and f_range_n > 0.0):
            raise ValueError(f"force range must be a positive number of newtons, got {f_range_n!r}")
        if not cubic.is_increasing_on(0.0, f_range_n):
            raise ValueError(
                f"force map {cubic.a3:g}*F^3 + {cubic.a2:g}*F^2 + {cubic.a1:g}*F is not strictly "
                f"increasing on [0, {f_range_n:g}] N, so one force would map to several closures; "
                "refit it or narrow the range"
            )
        self.cubic = cubic
        self.f_range_n = float(f_range_n)
        self.span_ticks = cubic(self.f_range_n)

    def ticks(self, F_r: float) -> float:
        """``q_ref - q0`` for ``F_r`` (clamped to ``[0, f_range_n]``, where the map is valid)."""
        if not F_r > 0.0:  # also NaN -> 0: a bad force never closes the hand
            return 0.0
        return self.cubic(min(F_r, self.f_range_n))

    def q_ref(self, F_r: float, q0: float) -> float:
        """The closure applying ``F_r`` to a hand touched at ``q0``; ``F_r <= 0`` gives ``q0``."""
        return q0 + self.ticks(F_r)

    def force(self, q: float, q0: float) -> float:
        """The force ``F_r`` at closure ``q``: 0 at or below ``q0``, inverse of :meth:`q_ref`."""
        dq = q - q0
        if not dq > 0.0:
            return 0.0
        return self.cubic.inverse(dq, self.f_range_n, tol=1e-12)
