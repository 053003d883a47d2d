"""The user study (thesis ch. 6): per trial, one controller runs while the participant makes
as many handshakes as they like; then the five Likert questions.

The trial ends when the operator ends it, or at ``max_trial_s`` or ``max_handshakes``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

from orchestrator.control.modes import ControllerMode, ControlMode
from orchestrator.phases.base import HandshakeCounter, TrialHandler
from orchestrator.phases.kind import CheckContext, PhaseKind, PlanContext, PlanDraft
from orchestrator.spec.draws import study_order
from orchestrator.spec.fragments import CONTROLLER_NAME, integer, obj, positive
from orchestrator.spec.questions import THESIS_QUESTIONS, Question
from orchestrator.spec.yamldoc import Path_, label

KIND_NAME = "user_study"
# a question id is a column of the phase's responses-<phase>.csv, beside these
RESERVED_COLUMNS = frozenset({"participant", "trial", "controller", "time_utc"})
QUESTION_ID = {"type": "string", "pattern": "^[A-Za-z][A-Za-z0-9_]{0,31}$",
               "description": "the question's column in responses-<phase>.csv"}


@dataclass(frozen=True, slots=True)
class UserStudySpec:
    """Controllers x repetitions trials, then the questions after each trial."""

    name: str
    controllers: tuple[str, ...]
    repetitions: int
    order: str  # blocks | shuffled | fixed
    seed: int | None  # base seed; per participant see schedule.participant_seed
    max_trial_s: float
    max_handshakes: int
    questions: tuple[Question, ...]
    scale: int
    kind: str = KIND_NAME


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
                              self.ctx.q0_for(self.plan.controller), waiting_q=0,
                              f_limit_n=self.ctx.protocol.safety.f_h_trip_n)

    def on_tick(self, rec: Any) -> str | None:
        was_in = self.handshakes.in_handshake
        if self.handshakes.update(rec.inputs.t, rec.inputs.contact):
            self.ctx.note("loop", "handshake_started", n=self.handshakes.count)
        elif was_in and not self.handshakes.in_handshake:  # contact gone for longer than gap_s
            self.ctx.note("loop", "handshake_ended", n=self.handshakes.count)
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


class UserStudyKind(PhaseKind):
    """The user study: controllers in a per-participant order, a questionnaire after each."""

    name = KIND_NAME
    title = "user study (ch. 6)"
    thesis_section = "6"
    spec = UserStudySpec
    defaults = {"controllers": ["C1", "C2", "C3", "C4", "C5"], "repetitions": 3,
                "order": "blocks", "seed": None, "max_trial_s": 120.0, "max_handshakes": 30,
                "questions": THESIS_QUESTIONS, "scale": 7}
    handler = UserStudyTrial
    questionnaire = True
    needs_q0 = True
    participant = "handshakes"
    analysis_role = "handshakes"

    def properties(self) -> dict[str, Any]:
        us = self.defaults
        return {
            "controllers": {"type": "array", "items": CONTROLLER_NAME, "minItems": 1,
                            "default": us["controllers"]},
            "repetitions": integer("times each controller", us["repetitions"], minimum=1,
                                   maximum=100),
            "order": {"enum": ["blocks", "shuffled", "fixed"], "default": us["order"]},
            "seed": {"type": ["integer", "null"], "minimum": 0,
                     "description": "base seed; null: derived from the participant id"},
            "max_trial_s": positive("a trial ends at the latest after", us["max_trial_s"]),
            "max_handshakes": integer("or after this many handshakes", us["max_handshakes"],
                                      minimum=1),
            "questions": {
                "type": "array",
                "minItems": 1,
                "default": us["questions"],
                "items": obj(
                    {"id": QUESTION_ID,
                     **{k: {"type": "string", "minLength": 1} for k in ("text", "low", "high")}},
                    "a Likert item",
                    ("id", "text", "low", "high"),
                ),
            },
            "scale": integer("answers 1..scale", us["scale"], minimum=2, maximum=11),
        }

    def check(self, ctx: CheckContext, ph: dict[str, Any], p: Path_) -> None:
        dflt = self.defaults
        ctrls = ph.get("controllers", dflt["controllers"])
        cp: Path_ = (*p, "controllers")
        if isinstance(ctrls, list):
            seen: set[str] = set()
            for j, ref in enumerate(ctrls):
                where = (*cp, j) if "controllers" in ph else (*p, "kind")
                ctx.controller(ref, where)
                if isinstance(ref, str) and ref in seen:
                    ctx.add(where, f"controller '{ref}' is listed twice in "
                            f"{label(cp)}; allowed: each once (use repetitions)")
                if isinstance(ref, str):
                    seen.add(ref)
        if ph.get("order", dflt["order"]) == "shuffled" and ph.get("seed") is None:
            ctx.add((*p, "order"), f"{label(p)} has order: shuffled but no seed; "
                    "allowed: seed: <integer >= 0> (the per-participant order is "
                    "derived from it), or order: blocks")
        qs = ph.get("questions")
        if isinstance(qs, list):
            ids: set[str] = set()
            for j, q in enumerate(qs):
                qid = q.get("id") if isinstance(q, dict) else None
                if isinstance(qid, str) and qid in ids:
                    ctx.add((*p, "questions", j, "id"), f"question id '{qid}' is used "
                            "twice; allowed: unique ids (Q1..Q5)")
                elif isinstance(qid, str) and qid in RESERVED_COLUMNS:
                    ctx.add((*p, "questions", j, "id"), f"question id '{qid}' is a column "
                            "the responses file already has; allowed: any other id, e.g. Q1 or "
                            "comfort")
                if isinstance(qid, str):
                    ids.add(qid)

    def build(self, values: dict[str, Any]) -> UserStudySpec:
        v = values
        return UserStudySpec(
            name=v["name"], controllers=tuple(v["controllers"]), repetitions=v["repetitions"],
            order=v["order"], seed=v["seed"], max_trial_s=float(v["max_trial_s"]),
            max_handshakes=v["max_handshakes"],
            questions=tuple(Question(**q) for q in v["questions"]), scale=v["scale"],
        )

    def plans(self, spec: Any, ctx: PlanContext) -> list[PlanDraft]:
        if ctx.controller_order is not None:  # a study's frozen, counterbalanced order
            order = [str(c) for c in ctx.controller_order]
        else:
            seed = ctx.seed_override
            if seed is None:
                seed = ctx.participant_seed(spec.seed or 0, ctx.participant_id)
            ctx.seeds[spec.name] = seed
            order = study_order(spec.controllers, spec.repetitions, spec.order, seed)
        count: dict[str, int] = {}
        drafts = []
        for c in order:
            count[c] = count.get(c, 0) + 1
            drafts.append(PlanDraft(controller=c, repetition=count[c]))
        return drafts

    def operate(self, op: Any, orch: Any, rec: Any) -> None:
        """End the trial once the participant has made the handshakes they meant to."""
        if op.participant.wants_trial_end(rec.inputs.t):
            op.send("end_trial")
            op.wait(1.0)

    def participant_task(self, orch: Any, plan: Any) -> dict[str, Any]:
        return {"planned": True}


KIND = UserStudyKind()
