"""Open-loop position holds shared by the step and pseudorandom trials (thesis 4.2, 4.3).

The trial starts and ends with ``q_ref = 0`` for ``rest_s``, and holds each level for
``hold_s`` in between; the participant squeezes back with the force they feel.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

from orchestrator.control.modes import ControlMode, HoldPosition
from orchestrator.phases.base import TrialHandler


class HoldSequence(TrialHandler):
    """Hold ``plan.levels`` one after another on the loop's clock."""

    extra_columns = ("level",)

    def __init__(self, ctx: Any, plan: Any, spec: Any) -> None:
        super().__init__(ctx, plan, spec)
        self.levels = [int(q) for q in plan.levels]
        self.hold_s = float(plan.hold_s)
        self.rest_s = float(getattr(spec, "rest_s", 0.5) or 0.0)
        self._k = -1  # index of the level being held; -1 = first rest, len = last rest
        self._mode_level: int | None = None

    @cached_property  # asked every tick; the plan and spec never change in a trial
    def total_s(self) -> float:
        """Both rests and every hold."""
        return 2 * self.rest_s + len(self.levels) * self.hold_s

    def start(self, t: float) -> ControlMode:
        self.t_start = t
        self._mode_level = 0
        return HoldPosition(0)

    def _level_at(self, elapsed: float) -> tuple[int, int]:
        if elapsed < self.rest_s:
            return -1, 0
        k = int((elapsed - self.rest_s) // self.hold_s)
        if k >= len(self.levels):
            return len(self.levels), 0
        return k, self.levels[k]

    def on_tick(self, rec: Any) -> str | None:
        elapsed = rec.inputs.t - self.t_start
        if elapsed >= self.total_s - 1e-9:
            return "finish"
        k, level = self._level_at(elapsed + 1e-9)
        self._k = k
        if level != self._mode_level:
            self._mode_level = level
            self.ctx.set_mode(HoldPosition(level))
        return None

    def extra(self, rec: Any) -> tuple[Any, ...]:
        return (self._mode_level if self._mode_level is not None else 0,)

    def status(self) -> str:
        if 0 <= self._k < len(self.levels):
            return f"hold {self._k + 1}/{len(self.levels)} q={self.levels[self._k]}"
        return "rest"
