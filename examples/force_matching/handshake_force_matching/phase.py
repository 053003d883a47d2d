"""``force_matching``: the participant squeezes the hand (held at their q0) to match each target
force shown for ``hold_s``, or gives up after ``timeout_s``; report: analysis.py."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from handshake_force_matching.analysis import report
from orchestrator import api


@dataclass(frozen=True, slots=True, kw_only=True)
class ForceMatchingSpec(api.PhaseSpec):
    """Targets (N) shown one after another in a seeded order, each held ``hold_s``."""

    targets_n: Annotated[tuple[float, ...], api.Param(
        "a target grip force", unit="N", above=0, min_items=1, max_items=50)] = (5, 10, 15, 20)
    hold_s: Annotated[float, api.Param("seconds a target must be held", above=0)] = 2.0
    tolerance_n: Annotated[float, api.Param("matched while |F_h - target| <= this", above=0)] = 1.5
    timeout_s: Annotated[float, api.Param("a target is given up after", unit="s", above=0)] = 12.0
    repeats: Annotated[int, api.Param("passes over the targets", minimum=1, maximum=100)] = 1
    seed: Annotated[int, api.Param("fixes the targets' order for all", minimum=0, required=True)]
    rest_s: Annotated[float, api.Param("open hand before and after", unit="s", minimum=0)] = 1.0


class ForceMatchingTrial(api.TrialHandler[ForceMatchingSpec]):
    """One pass over the targets; ``plan.levels`` are their indices in the order shown."""
    extra_columns = ("target_n", "error_n", "matched")
    keys = (("(none)", "the trial advances by itself"),)

    def __init__(self, ctx: api.RunContext, plan: api.Plan, spec: ForceMatchingSpec) -> None:
        super().__init__(ctx, plan, spec)
        self.order = [float(spec.targets_n[i]) for i in plan.levels]
        self.k, self.k_since, self.matched = -1, 0.0, False  # k: -1 or len(order): resting
        self.held_since: float | None = None
        self.settle_s: list[float | None] = []

    @property
    def target(self) -> float | None:  # the force shown now, None while resting
        return self.order[self.k] if 0 <= self.k < len(self.order) else None

    def start(self, t: float) -> api.ControlMode:
        self.t_start = self.k_since = t
        return api.HoldPosition(self.ctx.require_q0(), name="force-matching")

    def on_tick(self, rec: api.TickRecord) -> str | None:
        t, spec, target = rec.inputs.t, self.spec, self.target
        if target is None:  # resting before the first target or after the last
            if t - self.k_since < spec.rest_s:
                return None
            return "finish" if self.k >= 0 else self._next(t)
        self.matched = abs(rec.inputs.F_h - target) <= spec.tolerance_n
        if not self.matched or self.held_since is None:
            self.held_since = t if self.matched else None
        if self.held_since is not None and t - self.held_since >= spec.hold_s:
            self.settle_s.append(round(self.held_since - self.k_since, 3))
        elif t - self.k_since >= spec.timeout_s:
            self.settle_s.append(None)
            self.ctx.note("loop", "target_timeout", target_n=target)
        else:
            return None
        return self._next(t)

    def _next(self, t: float) -> str | None:  # the next target; the trial goes on
        self.k, self.k_since, self.held_since, self.matched = self.k + 1, t, None, False
        if self.target is not None:
            self.ctx.note("loop", "target_shown", target_n=self.target, n=self.k + 1)
        else:
            self.outcome.details.update(targets=self.order, settle_s=self.settle_s)
        return None

    def extra(self, rec: api.TickRecord) -> tuple[api.Cell, ...]:
        t = self.target
        return (0.0, "", 0) if t is None else (t, round(rec.inputs.F_h - t, 4), int(self.matched))

    def status(self) -> str:
        return "rest" if self.target is None else f"squeeze to {self.target:.1f} N"


class ForceMatchingKind(api.PhaseKind[ForceMatchingSpec, ForceMatchingTrial]):
    """Grip-force matching: targets in a seeded order, the same for every participant."""
    name = "force_matching"
    title = "grip-force matching (example plug-in)"
    spec = ForceMatchingSpec
    handler = ForceMatchingTrial
    roles = api.Roles(q0="needs", behaviour="aim")

    def check_spec(self, spec: ForceMatchingSpec, at: api.PhaseCheck) -> None:
        for j, target in enumerate(spec.targets_n):
            if at.f_h_trip_n is not None and target >= (trip := at.f_h_trip_n):
                at.add(at.at("targets_n", j), f"{at.label}.targets_n[{j}] is {target:g} N, at or "
                       f"above safety.f_h_trip_n ({trip:g} N): the hand would open on every "
                       f"match; allowed: below {trip:g}")
        if spec.hold_s >= spec.timeout_s:
            at.add("timeout_s", f"{at.label}: timeout_s {spec.timeout_s:g} leaves no time to "
                   f"settle before a {spec.hold_s:g} s hold; allowed: more than hold_s")

    def plans(self, spec: ForceMatchingSpec, ctx: api.PlanContext) -> list[api.PlanDraft]:
        order = np.random.default_rng(spec.seed).permutation(len(spec.targets_n))
        return [api.PlanDraft(levels=tuple(int(i) for i in order), repetition=r)
                for r in range(1, spec.repeats + 1)]

    def operate(self, op: api.OperateContext[ForceMatchingTrial], rec: api.TickRecord) -> None:
        # the participant corrects the squeeze towards the target shown (integral feedback)
        target = op.trial.target
        aim = 0.0 if target is None else float(op.scratch.get("aim", target))
        if target is not None:
            aim = max(0.0, aim + 2.0 * (target - rec.inputs.F_h) * op.dt_s)
        op.scratch["aim"] = aim
        op.participant.set_aim(aim)

    report = staticmethod(report)


KIND = ForceMatchingKind()
