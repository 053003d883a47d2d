"""Step trial (thesis 4.2): q_ref = 8000 for 3 s, then 15000 for 3 s, repeated per participant."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from orchestrator.phases.holds import HoldSequence
from orchestrator.phases.kind import CheckContext, PhaseKind, PlanContext, PlanDraft
from orchestrator.spec.fragments import integer, number, positive, tick
from orchestrator.spec.yamldoc import Path_

KIND_NAME = "step"


@dataclass(frozen=True, slots=True)
class StepSpec:
    """Each repeat: q_ref = levels[0] for hold_s, levels[1] for hold_s, ...; 0 for rest_s
    before and after."""

    name: str
    levels: tuple[int, ...]
    hold_s: float
    repeats: int
    rest_s: float
    kind: str = KIND_NAME


class StepTrial(HoldSequence):
    """One step trial: the protocol's levels (default 8000, 15000) held ``hold_s`` each."""


class StepKind(PhaseKind):
    """The step trial: open-loop holds the participant squeezes back against."""

    name = KIND_NAME
    title = "step trial (4.2)"
    thesis_section = "4.2"
    spec = StepSpec
    defaults = {"levels": [8000, 15000], "hold_s": 3.0, "repeats": 5, "rest_s": 1.0}
    handler = StepTrial
    participant = "mirror"
    analysis_role = "holds"

    def properties(self) -> dict[str, Any]:
        st = self.defaults
        return {
            "levels": {"type": "array", "items": tick("q_ref level"), "minItems": 1,
                       "default": st["levels"]},
            "hold_s": positive("seconds per level", st["hold_s"]),
            "repeats": integer("trials", st["repeats"], minimum=1, maximum=1000),
            "rest_s": number("q_ref = 0 before and after", st["rest_s"], minimum=0),
        }

    def check(self, ctx: CheckContext, ph: dict[str, Any], p: Path_) -> None:
        levels = ph.get("levels")
        if isinstance(levels, list):
            for j, lv in enumerate(levels):
                ctx.tick(lv, (*p, "levels", j))

    def build(self, values: dict[str, Any]) -> StepSpec:
        v = values
        return StepSpec(name=v["name"], levels=tuple(v["levels"]), hold_s=float(v["hold_s"]),
                        repeats=v["repeats"], rest_s=float(v["rest_s"]))

    def plans(self, spec: Any, ctx: PlanContext) -> list[PlanDraft]:
        return [PlanDraft(levels=tuple(spec.levels), hold_s=spec.hold_s, repetition=r)
                for r in range(1, spec.repeats + 1)]


KIND = StepKind()
