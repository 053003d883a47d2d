"""The SoftHand's motor as a deterministic plant on any time line (virtual or real).

The device's position controller is proportional with a bounded speed, so a reference step
becomes a saturated ramp followed by an exponential approach::

    dq/dt = clip(kp * (q_ref - q), -speed, +speed)

integrated lazily (only when somebody asks for a time) on a fixed grid of ``step_s``, so the
same sequence of calls always gives the same numbers. The motor current rises with the force
on the hand, which a ``load(q, t) -> newtons`` callback supplies (the simulated participant's
world plugs in there)::

    current = idle + ma_per_newton * load(q, t) + ma_per_tick_per_s * |dq/dt|   (<= limit)

The real mA-per-newton of a SoftHand is not documented (reference/qb-protocol.md: current
meaning UNCONFIRMED); 5 mA/N keeps the model force of the thesis's widest pseudorandom
closures (about 100 N past q0) under the device's 750 mA limit, as the original rig ran them.

Stable API (``hardware/sim/world.py`` builds on it): the constructor's keyword arguments,
``set_reference(q_ref, t)``, ``position(t)``, ``velocity(t)``, ``measure(t)``,
``set_enabled(on, t)``, ``reference``, ``enabled``, ``load``. Units: wire ticks, seconds, mA, N.
"""

from __future__ import annotations

import math
from collections.abc import Callable

LoadFn = Callable[[float, float], float]


class MotorPlant:
    """P-controlled motor at bounded speed; implements ``hardware.sim.registry.HandPhysics``."""

    def __init__(
        self,
        q_max: int = 19000,
        speed_ticks_per_s: float = 20000.0,
        kp: float = 40.0,
        current_idle_ma: float = 40.0,
        ma_per_newton: float = 5.0,
        load: LoadFn | None = None,
        *,
        ma_per_tick_per_s: float = 0.002,
        current_limit_ma: float = 750.0,
        step_s: float = 0.0005,
        q_start: float = 0.0,
        t_start: float = 0.0,
    ) -> None:
        """``speed_ticks_per_s`` bounds |dq/dt|; ``kp`` (1/s) is the controller's gain.

        ``q_max`` bounds the travel (the mechanical end stop; references are clamped by the
        device before they get here). ``load`` defaults to an empty hand (0 N).
        """
        if speed_ticks_per_s <= 0 or kp <= 0 or step_s <= 0:
            raise ValueError("speed, kp and step must be positive")
        self.q_max = float(q_max)
        self.speed = float(speed_ticks_per_s)
        self.kp = float(kp)
        self.current_idle_ma = float(current_idle_ma)
        self.ma_per_newton = float(ma_per_newton)
        self.ma_per_tick_per_s = float(ma_per_tick_per_s)
        self.current_limit_ma = float(current_limit_ma)
        self.step_s = float(step_s)
        self.load: LoadFn = load if load is not None else (lambda q, t: 0.0)
        self._q = min(max(float(q_start), 0.0), self.q_max)
        self._v = 0.0
        self._ref = self._q
        self._enabled = True
        self._k = math.floor(t_start / self.step_s)  # grid index of the state

    # -- time -------------------------------------------------------------------------------

    def _advance(self, t: float) -> None:
        """Integrate on the fixed grid up to the last grid point <= t (never backwards)."""
        k_target = math.floor(t / self.step_s + 1e-9)
        n = k_target - self._k
        if n <= 0:
            return
        self._k = k_target
        if not self._enabled:
            self._v = 0.0
            return
        q, ref, kp, vmax, dt = self._q, self._ref, self.kp, self.speed, self.step_s
        v = 0.0
        for _ in range(n):
            e = ref - q
            if e == 0.0:
                v = 0.0
                break  # settled: the remaining steps change nothing
            v = kp * e
            if v > vmax:
                v = vmax
            elif v < -vmax:
                v = -vmax
            dq = v * dt
            # no overshoot and no endless exponential tail: snap within a hundredth of a tick
            if abs(dq) >= abs(e) or abs(e - dq) < 0.01:
                q = ref
            else:
                q += dq
        self._q = min(max(q, 0.0), self.q_max)
        self._v = v

    # -- HandPhysics ------------------------------------------------------------------------

    def set_reference(self, q_ref: int | float, t: float) -> None:
        """From ``t`` on, follow ``q_ref`` (ticks; kept within [0, q_max])."""
        self._advance(t)
        self._ref = min(max(float(q_ref), 0.0), self.q_max)

    def measure(self, t: float) -> tuple[int, int]:
        """(q_output ticks, motor current mA), both rounded as the device reports them."""
        q = self.position(t)
        return round(q), round(self.current(t))

    # -- more of the state ------------------------------------------------------------------

    def position(self, t: float) -> float:
        """Closure in ticks at ``t`` (0 open, q_max closed)."""
        self._advance(t)
        return self._q

    def velocity(self, t: float) -> float:
        """dq/dt in ticks/s over the last grid step before ``t``."""
        self._advance(t)
        return self._v

    def current(self, t: float) -> float:
        """Motor current in mA at ``t``: idle + force on the hand + motion, up to the limit."""
        q = self.position(t)
        if not self._enabled:
            return 0.0
        force = max(0.0, float(self.load(q, t)))
        ma = self.current_idle_ma + self.ma_per_newton * force
        ma += self.ma_per_tick_per_s * abs(self._v)
        return min(ma, self.current_limit_ma)

    def set_enabled(self, on: bool, t: float) -> None:
        """Motor power on/off; off holds the closure where it is and draws no current."""
        self._advance(t)
        if on and not self._enabled:
            self._ref = self._q
        self._enabled = bool(on)

    @property
    def enabled(self) -> bool:
        """Whether the motor is powered."""
        return self._enabled

    @property
    def reference(self) -> float:
        """The reference being followed (ticks)."""
        return self._ref
