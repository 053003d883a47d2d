"""q0 calibration (thesis 6.1): find the closure where the robot hand just meets the
participant's hand.

Modes: ``manual`` — the operator jogs the hand closed in coarse and fine steps and confirms;
``auto`` — the hand closes slowly until Contact = 1; ``hand_size`` — the original rig's table
from hand-size code to q0.
"""

from __future__ import annotations

from typing import Any

from orchestrator.control.modes import ControlMode, HoldPosition, Ramp
from orchestrator.phases.base import TrialHandler


class CalibrateQ0(TrialHandler):
    """Finds q0 and hands it to the run context (which stores it for later phases)."""

    extra_columns = ("q_jog",)

    def __init__(self, ctx: Any, plan: Any, spec: Any) -> None:
        super().__init__(ctx, plan, spec)
        self.q = float(spec.start_q)
        self.mode_name = spec.mode

    @property
    def keys(self) -> tuple[tuple[str, str], ...]:  # type: ignore[override]
        if self.mode_name == "manual":
            return (("] / [", f"close / open {self.spec.coarse_step}"),
                    ("} / {", f"close / open {self.spec.fine_step}"), ("c", "confirm q0"))
        return ()

    def start(self, t: float) -> ControlMode:
        self.t_start = t
        if self.mode_name == "hand_size":
            return HoldPosition(0)
        if self.mode_name == "auto":
            speed = float(self.spec.auto_speed_ticks_per_s)
            return Ramp(self.q, float(self.spec.q_limit), speed, t)
        return HoldPosition(self.q)

    def on_tick(self, rec: Any) -> str | None:
        if self.mode_name == "hand_size":
            size = self.spec.hand_size
            self._found(int(self.ctx.protocol.calibration.q0_by_hand_size[size]), "hand_size")
            return "finish"
        if self.mode_name == "auto":
            if rec.inputs.contact:
                self._found(int(rec.inputs.q_output), "auto")
                return "finish"
            if rec.inputs.q_output >= self.spec.q_limit - 50:
                self.ctx.fail(f"automatic q0 calibration reached q = {self.spec.q_limit} "
                              "without contact; is the participant's hand in the robot hand?")
        return None

    def on_event(self, event: Any, t: float) -> str | None:
        if self.mode_name != "manual":
            return None
        if event.kind == "jog":
            self.q = min(max(self.q + float(event.value), 0.0), float(self.spec.q_limit))
            self.ctx.set_mode(HoldPosition(self.q))
            self.ctx.note("operator", "jog", q=self.q, step=event.value)
        elif event.kind == "confirm":
            self._found(int(round(self.q)), "manual")
            return "finish"
        return None

    def extra(self, rec: Any) -> tuple[Any, ...]:
        return (round(self.q),)

    def _found(self, q0: int, how: str) -> None:
        self.outcome.details.update(q0=q0, method=how)
        self.ctx.set_q0(q0, how)

    def status(self) -> str:
        return f"{self.mode_name} q={self.q:.0f}"
