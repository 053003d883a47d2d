"""Delay preference (thesis 4.3.3): with the follower (C1) running, the participant moves a
slider that sets the sensor delay while shaking hands, and settles on the most comfortable
value. The delay moves live in the loop's delay line; the choice is recorded.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

from orchestrator.control.modes import ControllerMode, ControlMode
from orchestrator.phases.base import HandshakeCounter, TrialHandler
from orchestrator.phases.kind import CheckContext, PhaseKind, PlanContext, PlanDraft
from orchestrator.spec.fragments import CONTROLLER_NAME, number, positive
from orchestrator.spec.yamldoc import Path_, label

KIND_NAME = "delay_preference"


@dataclass(frozen=True, slots=True)
class DelayPreferenceSpec:
    """The participant moves the delay live in [min_s, max_s] while ``controller`` runs."""

    name: str
    controller: str
    min_s: float
    max_s: float
    step_s: float
    start_s: float
    max_duration_s: float
    kind: str = KIND_NAME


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
                              self.ctx.require_q0(), waiting_q=0,
                              f_limit_n=self.ctx.protocol.safety.f_h_trip_n)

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


class DelayPreferenceKind(PhaseKind):
    """The delay-preference test: its mean over participants is the controllers' tau."""

    name = KIND_NAME
    title = "delay preference (4.3.3)"
    thesis_section = "4.3.3"
    spec = DelayPreferenceSpec
    defaults = {"controller": "C1", "min_s": 0.0, "max_s": 0.5, "step_s": 0.01,
                "start_s": 0.0, "max_duration_s": 300.0}
    handler = DelayPreference
    needs_q0 = True
    participant = "handshakes"
    analysis_role = "delays"

    def properties(self) -> dict[str, Any]:
        dp = self.defaults
        return {
            "controller": {**CONTROLLER_NAME, "default": dp["controller"]},
            "min_s": number("lowest delay", dp["min_s"], minimum=0, maximum=5),
            "max_s": number("highest delay", dp["max_s"], minimum=0, maximum=5),
            "step_s": positive("one key press moves the delay by", dp["step_s"]),
            "start_s": number("delay at start", dp["start_s"], minimum=0, maximum=5),
            "max_duration_s": positive("time limit", dp["max_duration_s"]),
        }

    def check(self, ctx: CheckContext, ph: dict[str, Any], p: Path_) -> None:
        dflt = self.defaults
        ctx.controller(ph.get("controller", dflt["controller"]),
                       (*p, "controller") if "controller" in ph else (*p, "kind"))
        lo, hi = ctx.num(ph, "min_s", dflt["min_s"]), ctx.num(ph, "max_s", dflt["max_s"])
        start = ctx.num(ph, "start_s", dflt["start_s"])
        step = ctx.num(ph, "step_s", dflt["step_s"])
        if None not in (lo, hi) and lo >= hi:
            ctx.add((*p, "max_s") if "max_s" in ph else p,
                    f"{label(p)}: max_s {hi} is not above min_s {lo}; allowed: min_s < max_s")
        elif None not in (lo, hi, start) and not lo <= start <= hi:
            ctx.add((*p, "start_s") if "start_s" in ph else p,
                    f"{label(p)}: start_s {start} is outside min_s..max_s; allowed: "
                    f"{lo} to {hi}")
        elif None not in (lo, hi, step) and step > 0 and step > hi - lo:
            ctx.add((*p, "step_s") if "step_s" in ph else p,
                    f"{label(p)}: step_s {step} is wider than min_s..max_s; allowed: "
                    f"more than 0, at most {hi - lo:g}")

    def build(self, values: dict[str, Any]) -> DelayPreferenceSpec:
        v = values
        return DelayPreferenceSpec(
            name=v["name"], controller=v["controller"], min_s=float(v["min_s"]),
            max_s=float(v["max_s"]), step_s=float(v["step_s"]), start_s=float(v["start_s"]),
            max_duration_s=float(v["max_duration_s"]),
        )

    def plans(self, spec: Any, ctx: PlanContext) -> list[PlanDraft]:
        return [PlanDraft(controller=spec.controller)]

    def operate(self, op: Any, orch: Any, rec: Any) -> None:
        """Move the slider the way the participant asks; confirm once they are satisfied."""
        current = orch.delay.tau_s
        move = op.participant.delay_slider(current)
        if move:
            op.send("delay", move * float(orch.handler.spec.step_s))
        elif op.participant.satisfied_with_delay(current):
            op.send("confirm")
        op.wait(op.slider_interval_s)


KIND = DelayPreferenceKind()
