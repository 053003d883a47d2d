"""What a kind's trials run: a :class:`TrialHandler` the orchestrator drives tick by tick, the
handshake counter the user study and the delay test share, and the open-loop
:class:`HoldSequence` of the step and pseudorandom trials (thesis 4.2, 4.3).

A handler never touches hardware: it returns control modes for the loop, trigger names for the
state machine (``"finish"``), and values for the trial's CSV row. The orchestrator owns the
loop, the machine, the session files and the operator input.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Generic, Protocol, TypeVar

from orchestrator.api.context import Cell, Event, Plan, RunContext
from orchestrator.api.params import JSON
from orchestrator.control.modes import ControlMode, HoldPosition
from orchestrator.control.record import TickRecord

S = TypeVar("S")


@dataclass
class TrialOutcome:
    """What a finished trial leaves behind for the journal and the manifest."""

    details: dict[str, JSON] = field(default_factory=dict)


class TrialHandler(Generic[S]):
    """Base class: one instance per trial, alive while the trial is ``running``; ``S`` is the
    kind's spec."""

    extra_columns: tuple[str, ...] = ()
    keys: tuple[tuple[str, str], ...] = ()

    def __init__(self, ctx: RunContext, plan: Plan, spec: S) -> None:
        self.ctx = ctx
        self.plan = plan
        self.spec = spec
        self.t_start = 0.0
        self.outcome = TrialOutcome()

    @property
    def total_s(self) -> float | None:
        """The trial's planned length in seconds, or None when the operator ends it."""
        return None

    @property
    def controller(self) -> str | None:
        """The controller this trial runs, if any (for the CSV name and the display)."""
        return self.plan.controller

    def start(self, t: float) -> ControlMode:
        """The trial begins at ``t``: return the loop's first mode."""
        raise NotImplementedError

    def on_tick(self, rec: TickRecord) -> str | None:
        """Called every tick while running; return ``"finish"`` to end the trial."""
        return None

    def on_event(self, event: Event, t: float) -> str | None:
        """An operator event while running; return a trigger name or None."""
        return None

    def extra(self, rec: TickRecord) -> tuple[Cell, ...]:
        """Values of ``extra_columns`` for this tick's row."""
        return ()

    def status(self) -> str:
        """A few words for the display's state path (e.g. ``handshaking``)."""
        return "running"

    def handshake_count(self) -> int:
        """The trial's handshakes so far, for the panel's count (kept on the questions screen).
        It reads a :class:`HandshakeCounter` kept as ``self.handshakes``, as the built-in
        kinds keep theirs; a handler that counts otherwise overrides this; else 0."""
        counter = getattr(self, "handshakes", None)
        return counter.count if isinstance(counter, HandshakeCounter) else 0


class HandshakeCounter:
    """Counts handshakes online: a handshake is a run of Contact = 1 (thesis 6.1.1).

    A drop of contact shorter than ``gap_s`` does not end the handshake, so a flicker of one
    sensor at the threshold is not counted twice.
    """

    def __init__(self, gap_s: float = 0.1) -> None:
        self.gap_s = gap_s
        self.count = 0
        self.in_handshake = False
        self._last_contact_t = -1e9
        self.started_t: float | None = None

    def update(self, t: float, contact: bool) -> bool:
        """Feed one sample; True when a new handshake starts at ``t``."""
        started = False
        if contact:
            if not self.in_handshake:
                self.in_handshake = True
                if t - self._last_contact_t > self.gap_s:
                    self.count += 1
                    self.started_t = t
                    started = True
            self._last_contact_t = t
        elif self.in_handshake and t - self._last_contact_t > self.gap_s:
            self.in_handshake = False
        return started


class RestSpec(Protocol):
    """A spec with a rest at ``q_ref = 0`` before and after its holds."""

    @property
    def rest_s(self) -> float: ...


R = TypeVar("R", bound=RestSpec)


class HoldSequence(TrialHandler[R]):
    """Hold ``plan.levels`` one after another, ``plan.hold_s`` each, on the loop's clock; the
    trial starts and ends with ``q_ref = 0`` for ``spec.rest_s``."""

    extra_columns = ("level",)

    def __init__(self, ctx: RunContext, plan: Plan, spec: R) -> None:
        super().__init__(ctx, plan, spec)
        self.levels = [int(q) for q in plan.levels]
        self.hold_s = float(plan.hold_s or 0.0)
        self.rest_s = float(spec.rest_s or 0.0)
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

    def on_tick(self, rec: TickRecord) -> str | None:
        elapsed = rec.inputs.t - self.t_start
        if elapsed >= self.total_s - 1e-9:
            return "finish"
        k, level = self._level_at(elapsed + 1e-9)
        self._k = k
        if level != self._mode_level:
            self._mode_level = level
            self.ctx.set_mode(HoldPosition(level))
        return None

    def extra(self, rec: TickRecord) -> tuple[Cell, ...]:
        return (self._mode_level if self._mode_level is not None else 0,)

    def status(self) -> str:
        if 0 <= self._k < len(self.levels):
            return f"hold {self._k + 1}/{len(self.levels)} q={self.levels[self._k]}"
        return "rest"
