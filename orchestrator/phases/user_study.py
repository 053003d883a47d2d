"""The user study (thesis ch. 6): per trial, one controller runs while the participant makes
as many handshakes as they like; then the five Likert questions.

The trial ends when the operator ends it, or at ``max_trial_s`` or ``max_handshakes``.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

from orchestrator.control.modes import ControllerMode, ControlMode
from orchestrator.phases.base import HandshakeCounter, TrialHandler


class UserStudyTrial(TrialHandler):
    """One controller, many handshakes."""

    keys = (("e", "end the trial (then the questionnaire)"),)

    def __init__(self, ctx: Any, plan: Any, spec: Any) -> None:
        super().__init__(ctx, plan, spec)
        self.handshakes = HandshakeCounter()

    @cached_property  # asked every tick; the plan and spec never change in a trial
    def total_s(self) -> float | None:
        """``max_trial_s``, or None when only the operator or the handshake limit ends it."""
        return float(self.spec.max_trial_s) if self.spec.max_trial_s else None

    def start(self, t: float) -> ControlMode:
        self.t_start = t
        self.ctx.set_delay(self.ctx.protocol.delay_s)
        return ControllerMode(self.ctx.controller(self.plan.controller), self.ctx.force_map,
                              self.ctx.q0_for(self.plan.controller), waiting_q=0)

    def on_tick(self, rec: Any) -> str | None:
        if self.handshakes.update(rec.inputs.t, rec.inputs.contact):
            self.ctx.note("loop", "handshake_started", n=self.handshakes.count)
        elapsed = rec.inputs.t - self.t_start
        if self.total_s is not None and elapsed >= self.total_s:
            return self._end("time limit")
        limit = self.spec.max_handshakes
        if limit and self.handshakes.count >= limit and not self.handshakes.in_handshake:
            return self._end("handshake limit")
        return None

    def on_event(self, event: Any, t: float) -> str | None:
        if event.kind == "end_trial":
            return self._end("operator")
        return None

    def _end(self, how: str) -> str:
        self.outcome.details.update(handshakes=self.handshakes.count, ended_by=how)
        return "finish"

    def status(self) -> str:
        return "handshaking" if self.handshakes.in_handshake else "waiting"
