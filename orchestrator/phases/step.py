"""Step trial (thesis 4.2): q_ref = 8000 for 3 s, then 15000 for 3 s, repeated per participant."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from orchestrator.api import (
    HoldSequence,
    Param,
    PhaseCheck,
    PhaseKind,
    PhaseSpec,
    PlanContext,
    PlanDraft,
    Roles,
)

KIND_NAME = "step"


@dataclass(frozen=True, slots=True, kw_only=True)
class StepSpec(PhaseSpec):
    """Each repeat: q_ref = levels[0] for hold_s, levels[1] for hold_s, ...; 0 for rest_s
    before and after."""

    levels: Annotated[tuple[int, ...], Param("q_ref level", closure=True, min_items=1)] = (
        8000, 15000)
    hold_s: Annotated[float, Param("seconds per level", above=0)] = 3.0
    repeats: Annotated[int, Param("trials", minimum=1, maximum=1000)] = 5
    rest_s: Annotated[float, Param("q_ref = 0 before and after", minimum=0)] = 1.0
    kind: str = KIND_NAME


class StepTrial(HoldSequence[StepSpec]):
    """One step trial: the protocol's levels (default 8000, 15000) held ``hold_s`` each."""


class StepKind(PhaseKind[StepSpec, StepTrial]):
    """The step trial: open-loop holds the participant squeezes back against."""

    name = KIND_NAME
    title = "step trial (4.2)"
    thesis_section = "4.2"
    spec = StepSpec
    handler = StepTrial
    roles = Roles(behaviour="mirror", analysis="holds")

    def check_spec(self, spec: StepSpec, at: PhaseCheck) -> None:
        at.check_holds(spec.levels, spec.hold_s)

    def plans(self, spec: StepSpec, ctx: PlanContext) -> list[PlanDraft]:
        return [PlanDraft(levels=spec.levels, hold_s=spec.hold_s, repetition=r)
                for r in range(1, spec.repeats + 1)]


KIND = StepKind()
