"""grip_hold: the hand closes to ``level`` and holds it ``hold_s``, ``repeats`` times."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from orchestrator import api


@dataclass(frozen=True, slots=True, kw_only=True)
class GripHoldSpec(api.PhaseSpec):
    level: Annotated[int, api.Param("closure to hold", unit="ticks", closure=True)] = 9000
    hold_s: Annotated[float, api.Param("seconds to hold", unit="s", above=0, maximum=60)] = 2.0
    repeats: Annotated[int, api.Param("trials", minimum=1, maximum=100)] = 3
    rest_s: Annotated[float, api.Param("hand open before and after", unit="s", minimum=0)] = 1.0


class GripHoldTrial(api.HoldSequence[GripHoldSpec]):
    """Rest, hold ``level``, rest: the step trial's handler."""


class GripHoldKind(api.PhaseKind[GripHoldSpec, GripHoldTrial]):
    name = "grip_hold"
    title = "grip hold (example)"
    spec = GripHoldSpec
    handler = GripHoldTrial
    roles = api.Roles(behaviour="mirror")

    def check_spec(self, spec: GripHoldSpec, at: api.PhaseCheck) -> None:
        if spec.rest_s > spec.hold_s:  # several fields: code, on the built spec
            at.add("rest_s", f"{at.label}: rest_s {spec.rest_s:g} is longer than the "
                   f"{spec.hold_s:g} s hold; allowed: at most hold_s")

    def plans(self, spec: GripHoldSpec, ctx: api.PlanContext) -> list[api.PlanDraft]:
        return [api.PlanDraft(levels=(spec.level,), hold_s=spec.hold_s, repetition=r)
                for r in range(1, spec.repeats + 1)]


KIND = GripHoldKind()
