"""Robot vs robot (5.2.1, 5.3.1, 5.7; equations 5.10-5.12): two hands, each running
``F = w*F_other(t - tau) + (1 - w)*F_int`` on what it feels of the other.

Pure: no I/O. Each hand's force follows its target physically: a first-order lag (the
position loop and the hand's compliance) whose speed is bounded (the motor's top speed),
so a step in the target becomes a saturated ramp, as on the SoftHand.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from orchestrator.control.controllers import Controller
from orchestrator.control.delay import DelayLine

HANDSHAKE_S = 1.0  # the thesis's handshake duration for this analysis


@dataclass(frozen=True)
class HandResponse:
    """How fast a hand's force follows its target: lag time constant and top force rate."""

    time_constant_s: float = 0.025  # 1/kp of hardware.sim.motor.MotorPlant (kp = 40 /s)
    max_rate_n_per_s: float = 600.0


@dataclass
class RobotVsRobotResult:
    """Both force histories, the analytic equilibrium and whether the simulation reached it."""

    t: list[float]
    force_a: list[float]
    force_b: list[float]
    equilibrium_a: float
    equilibrium_b: float
    tolerance_a: float
    tolerance_b: float
    converged: bool
    settle_s: float | None = None  # first time after which both stay within tolerance
    notes: list[str] = field(default_factory=list)

    @property
    def final_a(self) -> float:
        return self.force_a[-1]

    @property
    def final_b(self) -> float:
        return self.force_b[-1]


def equilibrium(a: Controller, b: Controller) -> tuple[float, float]:
    """(5.10)-(5.11) in general form: ``F_A = ((1-wA)FiA + wA(1-wB)FiB) / (1 - wA wB)``.

    With ``wA = wB = 1`` (C1 vs C1) every ``F_A = F_B`` balances; from rest that is 0.
    """
    den = 1.0 - a.w * b.w
    if den <= 1e-12:
        return 0.0, 0.0
    fa = ((1.0 - a.w) * a.F_int + a.w * (1.0 - b.w) * b.F_int) / den
    fb = ((1.0 - b.w) * b.F_int + b.w * (1.0 - a.w) * a.F_int) / den
    return fa, fb


def tolerance(eq: float) -> float:
    """Convergence band: 1 % of the equilibrium, but never tighter than 0.1 N."""
    return max(0.01 * abs(eq), 0.1)


def simulate(
    a: Controller,
    b: Controller,
    *,
    delay_s: float = 0.12,
    seconds: float = HANDSHAKE_S,
    dt: float = 0.001,
    response: HandResponse = HandResponse(),  # noqa: B008 - frozen, immutable default
) -> RobotVsRobotResult:
    """Simulate a handshake from rest with contact at t = 0; each hand feels the other late."""
    if not (seconds > 0 and dt > 0 and delay_s >= 0):
        raise ValueError("seconds and dt must be > 0 and the delay >= 0")
    seen_by_b = DelayLine(delay_s, history_s=max(1.0, 2 * delay_s))  # A's force, as B feels it
    seen_by_a = DelayLine(delay_s, history_s=max(1.0, 2 * delay_s))
    alpha = 1.0 - math.exp(-dt / response.time_constant_s)
    max_step = response.max_rate_n_per_s * dt
    fa = fb = 0.0
    ts, fas, fbs = [], [], []
    n = round(seconds / dt)
    for k in range(n + 1):
        t = k * dt
        seen_by_b.push(t, fa)
        seen_by_a.push(t, fb)
        ts.append(t)
        fas.append(fa)
        fbs.append(fb)
        ta = a.target(seen_by_a.value_at(t))
        tb = b.target(seen_by_b.value_at(t))
        fa += min(max(alpha * (ta - fa), -max_step), max_step)
        fb += min(max(alpha * (tb - fb), -max_step), max_step)
    ea, eb = equilibrium(a, b)
    tol_a, tol_b = tolerance(ea), tolerance(eb)
    settle = None
    for i in range(len(ts) - 1, -1, -1):
        if abs(fas[i] - ea) > tol_a or abs(fbs[i] - eb) > tol_b:
            settle = ts[i + 1] if i + 1 < len(ts) else None
            break
    else:
        settle = 0.0
    converged = abs(fas[-1] - ea) <= tol_a and abs(fbs[-1] - eb) <= tol_b
    notes = []
    if a.w * b.w >= 1.0 - 1e-12:
        notes.append("w_A*w_B = 1: any F_A = F_B is an equilibrium; from rest both stay at 0")
    return RobotVsRobotResult(ts, fas, fbs, ea, eb, tol_a, tol_b, converged, settle, notes)
