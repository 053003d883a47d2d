"""The machine's callbacks in a run: what entering each state asks of the loop.

A mixin of :class:`orchestrator.run.orchestrator.Orchestrator`, which is the listener of its
``machine.RunModel``: the machine calls these from its own ``on_enter`` callbacks, transition
callbacks and guards (``machine.RunListener``), so no one parses a state's name. Inside a
trigger they only queue the loop's work; ``_apply_changes`` does it once the trigger has
returned, in the order the machine called them (the journal's ``state`` line first, then the
trial left, the trial entered, the sub-state's own work, and the operator agent's turn).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from orchestrator.control.modes import ControlMode, OpenHand
from orchestrator.operator.prompts import Questionnaire


class RunStates:
    """The machine's listener side of a run (mixed into ``Orchestrator``)."""

    _changes: list[Callable[[float], None]]
    _plans: dict[int, Any]
    _phase_specs: dict[str, Any]
    _sensor_lost: str | None
    _suspended_by: str | None
    _state_since: float
    sub_state: str | None
    plan: Any
    paused: bool
    agent: Any
    questionnaire: Questionnaire | None

    if TYPE_CHECKING:  # the orchestrator's own
        def note(self, source: str, event: str, **details: Any) -> None: ...
        def set_mode(self, mode: ControlMode) -> None: ...
        def _fire(self, trigger: str) -> None: ...
        def _open_trial(self, t: float) -> None: ...
        def _close_trial(self, t: float, completed: bool) -> None: ...

    def before_change(self, source: str, dest: str, trigger: str) -> None:
        def entered(t: float) -> None:
            self.note("machine", "state", src=source, dest=dest, trigger=trigger)
            self._state_since = t
        self._changes.append(entered)

    def trial_left(self, completed: bool) -> None:
        self._changes.append(lambda t: self._close_trial(t, completed=completed))

    def trial_entered(self, index: int) -> None:
        self._changes.append(lambda t: setattr(self, "plan", self._plans[index]))

    def entered(self, sub: str) -> None:
        self.sub_state = sub
        self._changes.append({"ready": self._ready, "running": self._open_trial,
                              "questions": self._ask, "suspended": self._open_hand}[sub])

    def run_stopped(self, final: bool) -> None:
        self.sub_state = None
        self._changes.append(self._open_hand if final else self._halt)

    def after_change(self, source: str, dest: str, trigger: str) -> None:
        sub = self.sub_state  # the agent hears the sub-state entered: on_state(run, sub, plan)
        if self.agent is not None and sub is not None:
            self._changes.append(lambda t: self.agent.on_state(self, sub, self.plan))

    def sensor_present(self) -> bool:
        """A guard of ``begin`` and ``retry``: the sensor board's frames flow."""
        return self._sensor_lost is None

    def not_paused(self) -> bool:
        """A guard of ``begin``: the operator has not paused the run."""
        return not self.paused

    def _apply_changes(self, t: float) -> None:
        while self._changes:
            self._changes.pop(0)(t)

    def _open_hand(self, t: float) -> None:
        self.set_mode(OpenHand())

    def _halt(self, t: float) -> None:  # emergency: the hand opens, then the final aborted
        self._open_hand(t)
        self._fire("halt")

    def _ready(self, t: float) -> None:
        self.set_mode(OpenHand())
        self.questionnaire = None
        self._suspended_by = None

    def _ask(self, t: float) -> None:
        self.set_mode(OpenHand())
        spec = self._phase_specs[self.plan.phase_name]
        self.questionnaire = Questionnaire(spec.questions, scale=spec.scale)
