"""A plug-in kind with a questionnaire but no conditions to counterbalance: the participant
holds the hand closed at q0 for ``hold_s``, then answers the questions. Built by the tests of
roles (tests/test_plugins_roles.py) against orchestrator.api alone."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from orchestrator import api


@dataclass(frozen=True, slots=True, kw_only=True)
class GripSurveySpec(api.PhaseSpec):
    hold_s: Annotated[float, api.Param("seconds of the grip", unit="s", above=0)] = 1.0
    questions: Annotated[tuple[api.Question, ...], api.Param(min_items=1)] = (
        api.Question("G1", "How firm was the grip?", "very soft", "very firm"),)
    scale: Annotated[int, api.Param("answers 1..scale", minimum=2, maximum=11)] = 5


class GripSurveyTrial(api.TrialHandler[GripSurveySpec]):
    @property
    def total_s(self) -> float:
        return self.spec.hold_s

    def start(self, t: float) -> api.ControlMode:
        self.t_start = t
        return api.OpenHand()

    def on_tick(self, rec: api.TickRecord) -> str | None:
        return "finish" if rec.inputs.t - self.t_start >= self.spec.hold_s else None


class GripSurveyKind(api.PhaseKind[GripSurveySpec, GripSurveyTrial]):
    name = "grip_survey"
    spec = GripSurveySpec
    handler = GripSurveyTrial
    roles = api.Roles(questionnaire=True, behaviour="still")


KIND = GripSurveyKind()
