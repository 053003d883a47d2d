"""What every phase module provides: a trial handler the orchestrator drives tick by tick.

A handler never touches hardware: it returns control modes for the loop, trigger names for the
state machine (``"finish"``), and values for the trial's CSV row. The orchestrator owns the
loop, the machine, the session files and the operator input.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from orchestrator.control.modes import ControlMode
    from orchestrator.control.record import TickRecord
    from orchestrator.operator.inputs import OperatorEvent
    from orchestrator.phases.context import RunContext


@dataclass
class TrialOutcome:
    """What a finished trial leaves behind for the journal and the manifest."""

    details: dict[str, Any] = field(default_factory=dict)


class TrialHandler:
    """Base class: one instance per trial, alive while the trial is ``running``."""

    extra_columns: tuple[str, ...] = ()
    keys: tuple[tuple[str, str], ...] = ()

    def __init__(self, ctx: RunContext, plan: Any, spec: Any) -> None:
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
        return getattr(self.plan, "controller", None)

    def start(self, t: float) -> ControlMode:
        """The trial begins at ``t``: return the loop's first mode."""
        raise NotImplementedError

    def on_tick(self, rec: TickRecord) -> str | None:
        """Called every tick while running; return ``"finish"`` to end the trial."""
        return None

    def on_event(self, event: OperatorEvent, t: float) -> str | None:
        """An operator event while running; return a trigger name or None."""
        return None

    def extra(self, rec: TickRecord) -> tuple[Any, ...]:
        """Values of ``extra_columns`` for this tick's row."""
        return ()

    def status(self) -> str:
        """A few words for the display's state path (e.g. ``handshaking``)."""
        return "running"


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
