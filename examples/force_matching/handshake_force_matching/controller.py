"""``lead_then_follow``: the robot leads at ``F_int``, then follows the participant.

Over the first ``t_switch_s`` of each contact the weight ``w`` rises linearly from 0 to 1, so
``F_r = w*F_h + (1 - w)*F_int`` moves from the open-loop grip (C2-like) to the follower (C1).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar, Literal

from orchestrator.api import JSON, ControllerInputs, ControllerType


@dataclass(frozen=True)
class LeadThenFollow:
    """The controller: pure, and it keeps no state between ticks."""

    name: str
    F_int: float
    t_switch_s: float
    returns: ClassVar[Literal["force", "closure"]] = "force"
    uses_q0: ClassVar[bool] = True

    def weight(self, t_contact_s: float) -> float:
        """``w`` after ``t_contact_s`` seconds of contact."""
        return min(1.0, max(0.0, t_contact_s / self.t_switch_s))

    def step(self, inp: ControllerInputs) -> float:
        w = self.weight(inp.t_contact_s)
        return w * inp.F_h_delayed + (1.0 - w) * self.F_int


def _build(name: str, params: Mapping[str, JSON]) -> LeadThenFollow:
    f_int, t_switch = params["F_int"], params["t_switch_s"]  # validated numbers
    assert isinstance(f_int, int | float) and isinstance(t_switch, int | float)
    return LeadThenFollow(name, float(f_int), float(t_switch))


LEAD_THEN_FOLLOW = ControllerType(
    name="lead_then_follow",
    description="w rises 0 -> 1 over t_switch_s of each contact: lead at F_int, then follow",
    properties={
        "F_int": {"type": "number", "minimum": 0, "maximum": 60,
                  "description": "the force the robot leads with, N"},
        "t_switch_s": {"type": "number", "exclusiveMinimum": 0, "maximum": 10,
                       "description": "seconds of contact until the robot only follows"},
    },
    build=_build,
    required=("F_int", "t_switch_s"),
)
