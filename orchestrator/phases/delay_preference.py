"""Delay preference (thesis 4.3.3): with the follower (C1) running, the participant moves a
slider that sets the sensor delay while shaking hands, and settles on the most comfortable
value. The delay moves live in the loop's delay line; the choice is recorded.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

from orchestrator.control.modes import ControllerMode, ControlMode
from orchestrator.phases.base import HandshakeCounter, TrialHandler


class DelayPreference(TrialHandler):
    """Run the controller with an operator-adjustable delay until the choice is confirmed."""

    extra_columns = ("delay_s",)
    keys = (("+ / -", "longer / shorter delay"), ("c", "confirm the preferred delay"))

    def __init__(self, ctx: Any, plan: Any, spec: Any) -> None:
        super().__init__(ctx, plan, spec)
        self.delay_s = float(spec.start_s)
        self.handshakes = HandshakeCounter()

    @property
    def controller(self) -> str | None:
        return self.spec.controller

    @cached_property  # asked every tick; the plan and spec never change in a trial
    def total_s(self) -> float | None:
        """``max_duration_s`` if the protocol sets one."""
        return getattr(self.spec, "max_duration_s", None)

    def start(self, t: float) -> ControlMode:
        self.t_start = t
        self.ctx.set_delay(self.delay_s)
        return ControllerMode(self.ctx.controller(self.spec.controller), self.ctx.force_map,
                              self.ctx.require_q0(), waiting_q=0)

    def on_tick(self, rec: Any) -> str | None:
        self.handshakes.update(rec.inputs.t, rec.inputs.contact)
        limit = self.total_s
        if limit is not None and rec.inputs.t - self.t_start >= limit:
            self._choose("time limit")
            return "finish"
        return None

    def on_event(self, event: Any, t: float) -> str | None:
        if event.kind == "delay":
            step = float(event.value)
            new = min(max(self.delay_s + step, self.spec.min_s), self.spec.max_s)
            self.delay_s = round(new, 6)
            self.ctx.set_delay(self.delay_s)
            self.ctx.note(event.source, "delay_changed", delay_s=self.delay_s)
        elif event.kind == "confirm":
            self._choose("confirmed")
            return "finish"
        return None

    def _choose(self, how: str) -> None:
        self.outcome.details.update(delay_s=self.delay_s, how=how,
                                    handshakes=self.handshakes.count)
        self.ctx.note("operator", "delay_chosen", delay_s=self.delay_s, how=how)
        self.ctx.update_manifest(preferred_delay_s=self.delay_s)

    def extra(self, rec: Any) -> tuple[Any, ...]:
        return (self.delay_s,)

    def status(self) -> str:
        return f"delay {self.delay_s * 1000:.0f} ms"
