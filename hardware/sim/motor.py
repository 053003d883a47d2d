"""The SoftHand's motor as a deterministic plant on any time line (virtual or real).

The device's position controller is proportional with a bounded speed, so a reference step
becomes a saturated ramp followed by an exponential approach::

    dq/dt = clip(kp * (q_ref - q), -speed, +speed)

The motor's position does not depend on its load, so this has a closed form, evaluated
exactly at any time asked (no integration grid): from a reference change at ``t_s`` with error
``e_s = q_ref - q(t_s)``, ``|e|`` falls at ``speed`` until it reaches ``speed / kp``, then
decays as ``exp(-kp * dt)``, and snaps to ``q_ref`` once it is under a hundredth of a tick.
Every answer is computed from the segment's start, never from the previous answer, so the
same sequence of calls always gives the same numbers however often the state is asked for.
Time never goes backwards: a question about a time already passed is answered at the latest
time asked (``step_s`` is accepted for compatibility and no longer used).

The motor current rises with the force on the hand, which a ``load(q, t) -> newtons`` callback
supplies (the simulated participant's world plugs in there)::

    current = idle + ma_per_newton * load(q, t) + ma_per_tick_per_s * |dq/dt|   (<= limit)

The real mA-per-newton of a SoftHand is not documented (docs/protocol-qb.md gives
only the mA unit); 5 mA/N keeps the model force of the thesis's widest pseudorandom
closures (about 100 N past q0) under the device's 750 mA limit, as the original rig ran them.

Stable API (``hardware/sim/world.py`` builds on it): the constructor's keyword arguments,
``set_reference(q_ref, t)``, ``position(t)``, ``velocity(t)``, ``measure(t)``,
``set_enabled(on, t)``, ``reference``, ``enabled``, ``load``. Units: wire ticks, seconds, mA, N.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from hardware.base import DEVICE_Q_MAX, MOTOR_TOP_SPEED_TICKS_PER_S

LoadFn = Callable[[float, float], float]


class MotorPlant:
    """P-controlled motor at bounded speed; implements ``hardware.base.HandPhysics``."""

    def __init__(
        self,
        q_max: int = DEVICE_Q_MAX,
        speed_ticks_per_s: float = MOTOR_TOP_SPEED_TICKS_PER_S,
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
        self.step_s = float(step_s)  # kept for the API; the closed form needs no grid
        self.load: LoadFn = load if load is not None else (lambda q, t: 0.0)
        q = min(max(float(q_start), 0.0), self.q_max)
        self._ref = q
        self._enabled = True
        self._t = float(t_start)  # latest time asked: never goes backwards
        self._sat = self.speed / self.kp  # the error below which the speed is no longer bound
        self._start_segment(q, float(t_start))

    # -- time -------------------------------------------------------------------------------

    def _start_segment(self, q: float, t: float) -> None:
        """From ``t`` on, move from ``q`` towards ``self._ref`` (the closed form's origin)."""
        self._seg_t, self._seg_q = t, q
        e = self._ref - q
        a = abs(e)
        self._seg_sign = 1.0 if e > 0.0 else -1.0
        self._seg_err = a
        self._seg_ramp_s = (a - self._sat) / self.speed if a > self._sat else 0.0
        self._seg_exp_err = a if a < self._sat else self._sat
        self._seg_moving = self._enabled and a >= 0.01
        self._last_q, self._last_v, self._last_at = q, 0.0, t

    def _state(self, t: float) -> tuple[float, float]:
        """(q, dq/dt) at ``t`` (or at the latest time asked, if ``t`` is earlier)."""
        if t < self._t:
            t = self._t
        else:
            self._t = t
        if t == self._last_at:
            return self._last_q, self._last_v
        if not self._seg_moving:
            q, v = self._seg_q, 0.0
        else:
            dt = t - self._seg_t
            ramp = self._seg_ramp_s
            if dt < ramp:
                err = self._seg_err - self.speed * dt
                v = self.speed
            else:
                err = self._seg_exp_err * math.exp(-self.kp * (dt - ramp))
                v = self.kp * err
            if err < 0.01:  # no endless exponential tail: settled exactly
                q, v = self._ref, 0.0
                self._seg_t, self._seg_q, self._seg_moving = t, q, False
            else:
                sign = self._seg_sign
                q, v = self._ref - sign * err, sign * v
        self._last_q, self._last_v, self._last_at = q, v, t
        return q, v

    # -- HandPhysics ------------------------------------------------------------------------

    def set_reference(self, q_ref: int | float, t: float) -> None:
        """From ``t`` on, follow ``q_ref`` (ticks; kept within [0, q_max])."""
        ref = min(max(float(q_ref), 0.0), self.q_max)
        if ref == self._ref:
            return  # the same target: the motion under way goes on unchanged
        q, _ = self._state(t)
        self._ref = ref
        self._start_segment(q, self._t)

    def measure(self, t: float) -> tuple[int, int]:
        """(q_output ticks, motor current mA), both rounded as the device reports them."""
        q, v = self._state(t)
        return round(q), round(self._current(q, v, t))

    # -- more of the state ------------------------------------------------------------------

    def position(self, t: float) -> float:
        """Closure in ticks at ``t`` (0 open, q_max closed)."""
        return self._state(t)[0]

    def velocity(self, t: float) -> float:
        """dq/dt in ticks/s at ``t``."""
        return self._state(t)[1]

    def current(self, t: float) -> float:
        """Motor current in mA at ``t``: idle + force on the hand + motion, up to the limit."""
        q, v = self._state(t)
        return self._current(q, v, t)

    def _current(self, q: float, v: float, t: float) -> float:
        if not self._enabled:
            return 0.0
        force = max(0.0, float(self.load(q, t)))
        ma = self.current_idle_ma + self.ma_per_newton * force
        ma += self.ma_per_tick_per_s * abs(v)
        return min(ma, self.current_limit_ma)

    def set_enabled(self, on: bool, t: float) -> None:
        """Motor power on/off; off holds the closure where it is and draws no current."""
        q, _ = self._state(t)
        on = bool(on)
        if on and not self._enabled:
            self._ref = q
        self._enabled = on
        self._start_segment(q, self._t)

    @property
    def enabled(self) -> bool:
        """Whether the motor is powered."""
        return self._enabled

    @property
    def reference(self) -> float:
        """The reference being followed (ticks)."""
        return self._ref
