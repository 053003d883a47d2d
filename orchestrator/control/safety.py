"""The safety envelope: every command to the hand passes here (docs/safety.md).

It clamps ``q_ref`` to ``[0, min(device q_max, protocol q_max, participant ceiling)]`` where
the ceiling is ``q0 + force_map(f_max_n)`` (controller commands only: an open-loop hold that
the protocol fixed is clamped to the device and protocol limits), limits the closing rate,
and trips on ``F_h``, motor current, a stale sensor heartbeat or a non-finite number. A trip
latches: from then on every command is 0 until a new envelope (a new run) or
:meth:`SafetyEnvelope.reset`.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, fields

from hardware.base import DEVICE_Q_MAX, MOTOR_TOP_SPEED_TICKS_PER_S, HandLimits
from orchestrator.control.force_map import ForceMap
from orchestrator.control.modes import Command, TickInputs

TRIP_SOURCES = frozenset({"safety", "operator", "loop"})

# The hard bounds of a protocol's safety block: no protocol may set a limit above these, and
# the reason is given with the refusal (docs/safety.md, "Limits and their bounds").
HARD_BOUNDS: dict[str, tuple[float, str]] = {
    "f_h_trip_n": (140, "the ISO/TS 15066 quasi-static force limit for the hand and fingers"),
    "current_trip_ma": (750, "the SoftHand's factory motor current limit (device parameter 13); "
                        "the device's own limit, read at connect, bounds it further"),
    "sensor_watchdog_s": (1, "a hand that acts on sensor data older than a second is not "
                          "closed-loop any more"),
    "guardian_timeout_s": (1, "the guardian opens a frozen run's hand no later than the "
                           "sensor watchdog would open a running one's"),
    "rate_limit_ticks_per_s": (MOTOR_TOP_SPEED_TICKS_PER_S, "the motor's top speed: the hand "
                               "cannot follow a faster command ramp, so q_ref would run ahead "
                               "of it"),
}


@dataclass(frozen=True)
class SafetyLimits:
    """The protocol's ``safety`` block."""

    q_max: int = DEVICE_Q_MAX
    f_max_n: float = 40.0
    rate_limit_ticks_per_s: float = MOTOR_TOP_SPEED_TICKS_PER_S
    f_h_trip_n: float = 80.0
    current_trip_ma: int = 740
    sensor_watchdog_s: float = 0.25

    def __post_init__(self) -> None:
        for limit in fields(self):
            value = getattr(self, limit.name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"safety limit {limit.name} must be > 0, got {value!r}")


@dataclass(frozen=True)
class Trip:
    """Why and when the envelope latched, and who caused it."""

    reason: str
    source: str
    t: float


class SafetyEnvelope:
    """Clamp, rate-limit and trip. ``lock`` is held around (command + set_reference) by the loop
    and around (trip + hand.open) by the emergency path, so no stale command follows an open."""

    def __init__(self, limits: SafetyLimits, hand_limits: HandLimits) -> None:
        self.limits = limits
        self.hand_limits = hand_limits
        self.lock = threading.Lock()
        self._trip_lock = threading.Lock()  # separate: trip() is called with ``lock`` held
        self.tripped: Trip | None = None
        self.ceiling: float | None = None
        self._last_q = 0.0
        self._last_t: float | None = None
        self._armed_t: float | None = None
        self._update_upper()

    # -- configuration -------------------------------------------------------------------
    def set_participant(self, q0: float | None, force_map: ForceMap | None) -> None:
        """Set the participant ceiling ``q0 + force_map(f_max_n)``; ``None`` removes it."""
        if q0 is None or force_map is None:
            self.ceiling = None
        else:
            if not math.isfinite(q0):
                raise ValueError(f"q0 must be a finite closure, got {q0!r}")
            self.ceiling = float(q0) + force_map.ticks(self.limits.f_max_n)
        self._update_upper()

    @property
    def upper(self) -> float:
        """The highest closure any command may have now."""
        return self._upper

    def _update_upper(self) -> None:
        upper = float(min(self.hand_limits.q_max, self.limits.q_max))
        self._device_upper = max(0.0, upper)
        if self.ceiling is not None:
            upper = min(upper, self.ceiling)
        self._upper = max(0.0, upper)

    # -- trips ---------------------------------------------------------------------------
    def trip(self, reason: str, source: str, t: float) -> Trip:
        """Latch a trip (first one wins); returns the latched trip. Safe from any thread."""
        if source not in TRIP_SOURCES:
            raise ValueError(f"trip source must be one of {sorted(TRIP_SOURCES)}, got {source!r}")
        with self._trip_lock:
            if self.tripped is None:
                self.tripped = Trip(reason, source, t)
            return self.tripped

    def reset(self) -> None:
        """Clear the latch and the rate limiter: only for the start of a new run."""
        with self._trip_lock:
            self.tripped = None
        self._last_q = 0.0
        self._last_t = None
        self._armed_t = None

    def check(self, inp: TickInputs, heartbeat_age_s: float) -> Trip | None:
        """Trip on a bad or excessive reading; returns the latched trip (new or old) or None."""
        if self.tripped is not None:
            return self.tripped
        lim = self.limits
        t = inp.t
        if self._armed_t is None:
            self._armed_t = t
        f1, f2, f3 = inp.fsr_n
        isfinite = math.isfinite
        if not (isfinite(inp.F_h) and isfinite(inp.F_h_delayed) and isfinite(f1)
                and isfinite(f2) and isfinite(f3)):  # every tick: no generator
            forces = (inp.F_h, inp.F_h_delayed, *inp.fsr_n)
            return self.trip(f"non-finite force reading {forces!r}", "safety", t)
        if inp.F_h > lim.f_h_trip_n:
            return self.trip(
                f"F_h {inp.F_h:.1f} N above the {lim.f_h_trip_n:g} N limit", "safety", t
            )
        if abs(inp.current_ma) > lim.current_trip_ma:  # a hand with several: the largest
            motor = next((f"motor {k} " for k, m in enumerate(inp.motors, 1)
                          if abs(m.current_ma) > lim.current_trip_ma), "motor ")
            return self.trip(
                f"{motor}current {inp.current_ma} mA above the {lim.current_trip_ma} mA limit",
                "safety",
                t,
            )
        # Before the first frame the age is inf: count the watchdog from the first check.
        age = heartbeat_age_s if math.isfinite(heartbeat_age_s) else t - self._armed_t
        if not age <= lim.sensor_watchdog_s:  # also NaN
            return self.trip(
                f"sensor heartbeat {age * 1000:.0f} ms old (watchdog {lim.sensor_watchdog_s:g} s)",
                "safety",
                t,
            )
        return None

    # -- the one path to the hand ----------------------------------------------------------
    def command(self, wanted: Command, t: float) -> int:
        """The closure to send for ``wanted`` at time ``t``: clamped, rate-limited, 0 if latched.

        Opening is never slowed: releasing the participant is always the safe direction.
        """
        if wanted.fault is not None and self.tripped is None:
            self.trip(wanted.fault, "safety", t)
        if self.tripped is None and not (
            math.isfinite(wanted.q_ref) and (wanted.F_r is None or math.isfinite(wanted.F_r))
        ):
            self.trip(f"non-finite command q_ref={wanted.q_ref!r} F_r={wanted.F_r!r}", "safety", t)
        if self.tripped is not None:
            self._last_q, self._last_t = 0.0, t
            return 0
        q = min(max(wanted.q_ref, 0.0), self._device_upper if wanted.open_loop else self._upper)
        if self._last_t is None:
            step = 0.0  # the first command of a run starts from open
        else:
            step = self.limits.rate_limit_ticks_per_s * max(0.0, t - self._last_t)
        if q > self._last_q + step:
            q = self._last_q + step
        self._last_q, self._last_t = q, t
        return int(q)  # floor: rounding up could exceed the ceiling
