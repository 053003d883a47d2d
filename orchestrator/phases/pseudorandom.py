"""Pseudorandom trial (thesis 4.3): 44 distinct references in a seeded order, 3 s each.

The order comes from the frozen schedule (``orchestrator.schedule``), written into the session
before the first trial, and is the same for every participant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from orchestrator.phases.holds import HoldSequence
from orchestrator.phases.kind import CheckContext, PhaseKind, PlanContext, PlanDraft
from orchestrator.spec.draws import pseudorandom_levels
from orchestrator.spec.fragments import DEVICE_Q_MAX, integer, number, positive, tick
from orchestrator.spec.yamldoc import Path_, label

KIND_NAME = "pseudorandom"


@dataclass(frozen=True, slots=True)
class PseudorandomSpec:
    """``count`` distinct levels in [q_min, q_max], order fixed by ``seed`` for everybody."""

    name: str
    count: int
    q_min: int
    q_max: int
    hold_s: float
    repeats: int
    seed: int
    rest_s: float
    kind: str = KIND_NAME


class PseudorandomTrial(HoldSequence):
    """One pseudorandom trial: ``plan.levels`` in the schedule's order."""


class PseudorandomKind(PhaseKind):
    """The pseudorandom trial: the force map is fitted from it (4.5)."""

    name = KIND_NAME
    title = "pseudorandom trial (4.3)"
    thesis_section = "4.3"
    spec = PseudorandomSpec
    defaults = {"count": 44, "q_min": 4000, "q_max": 17000, "hold_s": 3.0, "repeats": 5,
                "rest_s": 1.0}
    handler = PseudorandomTrial
    needs_q0 = True  # the force map is fitted on closures shifted by each participant's q0
    participant = "mirror"
    analysis_role = "holds"

    def properties(self) -> dict[str, Any]:
        pr = self.defaults
        return {
            "count": integer("distinct levels", pr["count"], minimum=1, maximum=DEVICE_Q_MAX + 1),
            "q_min": tick("lowest admissible level", pr["q_min"]),
            "q_max": tick("highest admissible level", pr["q_max"]),
            "hold_s": positive("seconds per level", pr["hold_s"]),
            "repeats": integer("trials", pr["repeats"], minimum=1, maximum=1000),
            "seed": {"type": "integer", "minimum": 0,
                     "description": "fixes the order; the same for every participant"},
            "rest_s": number("q_ref = 0 before and after", pr["rest_s"], minimum=0),
        }

    def check(self, ctx: CheckContext, ph: dict[str, Any], p: Path_) -> None:
        dflt = self.defaults
        if "seed" not in ph:
            ctx.add(p, f"{label(p)} (pseudorandom) has no seed; allowed: seed: <integer "
                    ">= 0> so every participant gets the same order (thesis: 44)")
        for key in ("q_min", "q_max"):
            ctx.tick(ph.get(key), (*p, key))
        lo, hi = ctx.num(ph, "q_min", dflt["q_min"]), ctx.num(ph, "q_max", dflt["q_max"])
        count = ctx.num(ph, "count", dflt["count"])
        if isinstance(lo, int) and isinstance(hi, int):
            if lo >= hi:
                ctx.add((*p, "q_max") if "q_max" in ph else p,
                        f"{label(p)}: q_min {lo} is not below q_max {hi}; allowed: "
                        "q_min < q_max")
            elif isinstance(count, int) and count > hi - lo + 1:
                ctx.add((*p, "count") if "count" in ph else p,
                        f"{label(p)}: count {count} exceeds the {hi - lo + 1} distinct "
                        f"levels in {lo}..{hi}; allowed: at most {hi - lo + 1}")

    def build(self, values: dict[str, Any]) -> PseudorandomSpec:
        v = values
        return PseudorandomSpec(
            name=v["name"], count=v["count"], q_min=v["q_min"], q_max=v["q_max"],
            hold_s=float(v["hold_s"]), repeats=v["repeats"], seed=v["seed"],
            rest_s=float(v["rest_s"]),
        )

    def plans(self, spec: Any, ctx: PlanContext) -> list[PlanDraft]:
        levels = tuple(pseudorandom_levels(spec.count, spec.q_min, spec.q_max, spec.seed))
        return [PlanDraft(levels=levels, hold_s=spec.hold_s, repetition=r)
                for r in range(1, spec.repeats + 1)]


KIND = PseudorandomKind()
