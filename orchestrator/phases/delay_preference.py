"""Delay preference (thesis 4.3.3): with the follower (C1) running, the participant moves a
slider that sets the sensor delay while shaking hands, and settles on the most comfortable
value. The delay moves live in the loop's delay line; the choice is recorded.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Annotated

from orchestrator.api import (
    Cell,
    ControllerMode,
    ControlMode,
    Event,
    HandshakeCounter,
    OperateContext,
    Param,
    PhaseCheck,
    PhaseKind,
    PhaseSpec,
    Plan,
    PlanContext,
    PlanDraft,
    Roles,
    RunContext,
    TickRecord,
    TrialHandler,
)

KIND_NAME = "delay_preference"


@dataclass(frozen=True, slots=True, kw_only=True)
class DelayPreferenceSpec(PhaseSpec):
    """The participant moves the delay live in [min_s, max_s] while ``controller`` runs."""

    controller: Annotated[str, Param("the controller that runs", controller=True)] = "C1"
    min_s: Annotated[float, Param("lowest delay", minimum=0, maximum=5)] = 0.0
    max_s: Annotated[float, Param("highest delay", minimum=0, maximum=5)] = 0.5
    step_s: Annotated[float, Param("one key press moves the delay by", above=0)] = 0.01
    start_s: Annotated[float, Param("delay at start", minimum=0, maximum=5)] = 0.0
    max_duration_s: Annotated[float, Param("time limit", above=0)] = 300.0
    kind: str = KIND_NAME


class DelayPreference(TrialHandler[DelayPreferenceSpec]):
    """Run the controller with an operator-adjustable delay until the choice is confirmed."""

    extra_columns = ("delay_s",)
    keys = (("+ / -", "longer / shorter delay"), ("c", "confirm the preferred delay"))

    def __init__(self, ctx: RunContext, plan: Plan, spec: DelayPreferenceSpec) -> None:
        super().__init__(ctx, plan, spec)
        self.delay_s = float(spec.start_s)
        self.handshakes = HandshakeCounter()

    @property
    def controller(self) -> str | None:
        return self.spec.controller

    @cached_property  # asked every tick; the plan and spec never change in a trial
    def total_s(self) -> float | None:
        """``max_duration_s``."""
        return self.spec.max_duration_s

    def start(self, t: float) -> ControlMode:
        self.t_start = t
        self.ctx.set_delay(self.delay_s)
        return ControllerMode(self.ctx.controller(self.spec.controller), self.ctx.force_map,
                              self.ctx.require_q0(), waiting_q=0,
                              f_limit_n=self.ctx.protocol.safety.f_h_trip_n)

    def on_tick(self, rec: TickRecord) -> str | None:
        self.handshakes.update(rec.inputs.t, rec.inputs.contact)
        limit = self.total_s
        if limit is not None and rec.inputs.t - self.t_start >= limit:
            self._choose("time limit")
            return "finish"
        return None

    def on_event(self, event: Event, t: float) -> str | None:
        if event.kind == "delay":
            step = float(event.value or 0.0)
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

    def extra(self, rec: TickRecord) -> tuple[Cell, ...]:
        return (self.delay_s,)

    def status(self) -> str:
        return f"delay {self.delay_s * 1000:.0f} ms"


class DelayPreferenceKind(PhaseKind[DelayPreferenceSpec, DelayPreference]):
    """The delay-preference test: its mean over participants is the controllers' tau."""

    name = KIND_NAME
    title = "delay preference (4.3.3)"
    thesis_section = "4.3.3"
    spec = DelayPreferenceSpec
    handler = DelayPreference
    roles = Roles(q0="needs", behaviour="handshakes", analysis="delays")

    def check_spec(self, spec: DelayPreferenceSpec, at: PhaseCheck) -> None:
        lo, hi, start, step, where = spec.min_s, spec.max_s, spec.start_s, spec.step_s, at.label
        if lo >= hi:
            at.add("max_s", f"{where}: max_s {hi:g} is not above min_s {lo:g}; allowed: "
                   "min_s < max_s")
        elif not lo <= start <= hi:
            at.add("start_s", f"{where}: start_s {start:g} is outside min_s..max_s; allowed: "
                   f"{lo:g} to {hi:g}")
        elif step > hi - lo:
            at.add("step_s", f"{where}: step_s {step:g} is wider than min_s..max_s; allowed: "
                   f"more than 0, at most {hi - lo:g}")
        at.check_reach_q0(spec.max_duration_s, "max_duration_s")

    def plans(self, spec: DelayPreferenceSpec, ctx: PlanContext) -> list[PlanDraft]:
        return [PlanDraft(controller=spec.controller)]

    def operate(self, op: OperateContext[DelayPreference], rec: TickRecord) -> None:
        """Move the slider the way the participant asks; confirm once they are satisfied."""
        move = op.participant.delay_slider(op.delay_s)
        if move:
            op.send("delay", move * op.trial.spec.step_s)
        elif op.participant.satisfied_with_delay(op.delay_s):
            op.send("confirm")
        op.wait(op.slider_interval_s)


KIND = DelayPreferenceKind()
