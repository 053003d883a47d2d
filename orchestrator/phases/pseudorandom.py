"""Pseudorandom trial (thesis 4.3): 44 distinct references in a seeded order, 3 s each.

The order comes from the frozen schedule (``orchestrator.protocol.schedule``), written into
the session before the first trial, and is the same for every participant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from orchestrator.api import (
    DEVICE_Q_MAX,
    HoldSequence,
    Param,
    PhaseCheck,
    PhaseKind,
    PhaseSpec,
    PlanContext,
    PlanDraft,
    Roles,
    pseudorandom_levels,
)

KIND_NAME = "pseudorandom"


@dataclass(frozen=True, slots=True, kw_only=True)
class PseudorandomSpec(PhaseSpec):
    """``count`` distinct levels in [q_min, q_max], order fixed by ``seed`` for everybody."""

    count: Annotated[int, Param("distinct levels", minimum=1, maximum=DEVICE_Q_MAX + 1)] = 44
    q_min: Annotated[int, Param("lowest admissible level", closure=True)] = 4000
    q_max: Annotated[int, Param("highest admissible level", closure=True)] = 17000
    hold_s: Annotated[float, Param("seconds per level", above=0)] = 3.0
    repeats: Annotated[int, Param("trials", minimum=1, maximum=1000)] = 5
    seed: Annotated[int, Param(
        "fixes the order; the same for every participant", minimum=0,
        absent="<integer >= 0> so every participant gets the same order (thesis: 44)")]
    rest_s: Annotated[float, Param("q_ref = 0 before and after", minimum=0)] = 1.0
    kind: str = KIND_NAME


class PseudorandomTrial(HoldSequence[PseudorandomSpec]):
    """One pseudorandom trial: ``plan.levels`` in the schedule's order."""


class PseudorandomKind(PhaseKind[PseudorandomSpec, PseudorandomTrial]):
    """The pseudorandom trial: the force map is fitted from it (4.5)."""

    name = KIND_NAME
    title = "pseudorandom trial (4.3)"
    thesis_section = "4.3"
    spec = PseudorandomSpec
    handler = PseudorandomTrial
    # needs q0: the force map is fitted on closures shifted by each participant's q0
    roles = Roles(q0="needs", behaviour="mirror", analysis="holds")

    def check_spec(self, spec: PseudorandomSpec, at: PhaseCheck) -> None:
        lo, hi, where = spec.q_min, spec.q_max, at.label
        if lo >= hi:
            at.add("q_max", f"{where}: q_min {lo} is not below q_max {hi}; allowed: "
                   "q_min < q_max")
        elif spec.count > hi - lo + 1:
            at.add("count", f"{where}: count {spec.count} exceeds the {hi - lo + 1} distinct "
                   f"levels in {lo}..{hi}; allowed: at most {hi - lo + 1}")
        else:
            at.check_holds(pseudorandom_levels(spec.count, lo, hi, spec.seed), spec.hold_s)

    def plans(self, spec: PseudorandomSpec, ctx: PlanContext) -> list[PlanDraft]:
        levels = tuple(pseudorandom_levels(spec.count, spec.q_min, spec.q_max, spec.seed))
        return [PlanDraft(levels=levels, hold_s=spec.hold_s, repetition=r)
                for r in range(1, spec.repeats + 1)]


KIND = PseudorandomKind()
