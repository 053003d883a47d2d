"""The user study (thesis ch. 6): per trial, one controller runs while the participant makes
as many handshakes as they like; then the five Likert questions.

The trial ends when the operator ends it, or at ``max_trial_s`` or ``max_handshakes``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Annotated, Literal

from orchestrator.api import (
    JSON,
    THESIS_QUESTIONS,
    CheckContext,
    ControllerMode,
    ControlMode,
    Event,
    HandshakeCounter,
    OperateContext,
    Param,
    Path_,
    PhaseCheck,
    PhaseKind,
    PhaseSpec,
    Plan,
    PlanContext,
    PlanDraft,
    Question,
    Roles,
    RunContext,
    TickRecord,
    TrialHandler,
    study_order,
)

KIND_NAME = "user_study"
# a question id is a column of the phase's responses-<phase>.csv, beside these
RESERVED_COLUMNS = frozenset({"participant", "trial", "controller", "time_utc"})
QUESTION = {"type": "object", "description": "a Likert item", "additionalProperties": False,
            "required": ["id", "text", "low", "high"],
            "properties": {
                "id": {"type": "string", "pattern": "^[A-Za-z][A-Za-z0-9_]{0,31}$",
                       "description": "the question's column in responses-<phase>.csv"},
                **{k: {"type": "string", "minLength": 1} for k in ("text", "low", "high")}}}


@dataclass(frozen=True, slots=True, kw_only=True)
class UserStudySpec(PhaseSpec):
    """Controllers x repetitions trials, then the questions after each trial."""

    controllers: Annotated[tuple[str, ...], Param("a controller the study compares",
                                                  controller=True, min_items=1)] = (
        "C1", "C2", "C3", "C4", "C5")
    repetitions: Annotated[int, Param("times each controller", minimum=1, maximum=100)] = 3
    order: Annotated[Literal["blocks", "shuffled", "fixed"], Param("the trial order")] = "blocks"
    # base seed; per participant see schedule.participant_seed
    seed: Annotated[int | None, Param("base seed; null: derived from the participant id",
                                      minimum=0)] = None
    max_trial_s: Annotated[float, Param("a trial ends at the latest after", above=0)] = 120.0
    max_handshakes: Annotated[int, Param("or after this many handshakes", minimum=1)] = 30
    questions: Annotated[tuple[Question, ...], Param(min_items=1, items=QUESTION)] = tuple(
        Question(**q) for q in THESIS_QUESTIONS)
    scale: Annotated[int, Param("answers 1..scale", minimum=2, maximum=11)] = 7
    kind: str = KIND_NAME


class UserStudyTrial(TrialHandler[UserStudySpec]):
    """One controller, many handshakes."""

    keys = (("e", "end the trial (then the questionnaire)"),)

    def __init__(self, ctx: RunContext, plan: Plan, spec: UserStudySpec) -> None:
        super().__init__(ctx, plan, spec)
        assert plan.controller is not None  # the kind plans every trial with a controller
        self.condition = plan.controller
        self.handshakes = HandshakeCounter()

    @cached_property  # asked every tick; the plan and spec never change in a trial
    def total_s(self) -> float | None:
        """``max_trial_s``, or None when only the operator or the handshake limit ends it."""
        return float(self.spec.max_trial_s) if self.spec.max_trial_s else None

    def start(self, t: float) -> ControlMode:
        self.t_start = t
        self.ctx.set_delay(self.ctx.protocol.delay_s)
        return ControllerMode(self.ctx.controller(self.condition), self.ctx.force_map,
                              self.ctx.q0_for(self.condition), waiting_q=0,
                              f_limit_n=self.ctx.protocol.safety.f_h_trip_n)

    def on_tick(self, rec: TickRecord) -> str | None:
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

    def on_event(self, event: Event, t: float) -> str | None:
        if event.kind == "end_trial":
            return self._end("operator")
        return None

    def _end(self, how: str) -> str:
        self.outcome.details.update(handshakes=self.handshakes.count, ended_by=how)
        return "finish"

    def status(self) -> str:
        return "handshaking" if self.handshakes.in_handshake else "waiting"


class UserStudyKind(PhaseKind[UserStudySpec, UserStudyTrial]):
    """The user study: controllers in a per-participant order, a questionnaire after each."""

    name = KIND_NAME
    title = "user study (ch. 6)"
    thesis_section = "6"
    spec = UserStudySpec
    handler = UserStudyTrial
    roles = Roles(q0="needs", questionnaire=True, conditions=True, analysis="handshakes",
                  behaviour="handshakes", planned=True)

    def check_spec(self, spec: UserStudySpec, at: PhaseCheck) -> None:
        if spec.max_trial_s:
            at.check_reach_q0(spec.max_trial_s, "max_trial_s")
        seen: set[str] = set()
        for j, ref in enumerate(spec.controllers):
            if ref in seen:
                at.add(at.at("controllers", j) if "controllers" in at.written
                       else (*at.path, "kind"), f"controller '{ref}' is listed twice in "
                       f"{at.label}.controllers; allowed: each once (use repetitions)")
            seen.add(ref)
        if spec.order == "shuffled" and spec.seed is None:
            at.add(at.at("order"), f"{at.label} has order: shuffled but no seed; allowed: "
                   "seed: <integer >= 0> (the per-participant order is derived from it), or "
                   "order: blocks")

    def check(self, ctx: CheckContext, ph: Mapping[str, JSON], path: Path_) -> None:
        """The declared checks and ``check_spec``; then each question's id on its own, so one
        bad question does not hide another's problem."""
        super().check(ctx, ph, path)
        questions = ph.get("questions")
        ids: list[str] = []
        for j, q in enumerate(questions if isinstance(questions, list) else []):
            qid = q.get("id") if isinstance(q, Mapping) else None
            if not isinstance(qid, str):
                continue
            where: Path_ = (*path, "questions", j, "id")
            if qid in ids:
                ctx.add(where, f"question id '{qid}' is used twice; allowed: an id no other "
                        f"question uses (taken: {', '.join(ids)})")
            elif qid in RESERVED_COLUMNS:
                ctx.add(where, f"question id '{qid}' is a column the responses file already "
                        "has; allowed: any other id, e.g. Q1 or comfort")
            ids.append(qid)

    def plans(self, spec: UserStudySpec, ctx: PlanContext) -> list[PlanDraft]:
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

    def operate(self, op: OperateContext[UserStudyTrial], rec: TickRecord) -> None:
        """End the trial once the participant has made the handshakes they meant to."""
        if op.participant.wants_trial_end(rec.inputs.t):
            op.send("end_trial")
            op.wait(1.0)


KIND = UserStudyKind()
