"""The one operator-input interface: the keyboard, scripts, tests and the dry run's simulated
operator all put ``OperatorEvent``s here, and the orchestrator takes them off between ticks.

The emergency stop does not queue: ``emergency()`` calls the registered handler at once, from
the caller's thread, so the open command reaches the wire without waiting for the loop.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

# The event kinds the orchestrator understands.
KINDS = frozenset(
    {
        "start",  # start / next: begin the phase or trial that waits for the operator
        "end_trial",  # end the running trial (user study) or the current run
        "jog",  # value: signed ticks (coarse/fine steps are the caller's choice)
        "confirm",  # confirm q0, a questionnaire, a checklist item, a suspension
        "delay",  # value: signed seconds to add to the live delay
        "pause",
        "resume",
        "note",  # value: free text for the journal
        "answer",  # value: int 1..7 for the current Likert question
        "answer_number",  # value: a whole Likert answer (a script; 10- and 11-point scales)
        "correct",  # go back one Likert question before confirming
        "suspend",  # the participant pulled out: open the hand, hold the trial for a redo
        "quit",  # end the run normally at the next safe point
    }
)


@dataclass(frozen=True, slots=True)
class OperatorEvent:
    """One thing the operator (or a script acting as one) did."""

    kind: str
    value: Any = None
    source: str = "operator"
    details: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown operator event {self.kind!r}; known: {sorted(KINDS)}")


class OperatorInput:
    """Thread-safe queue of operator events plus the immediate emergency path."""

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[OperatorEvent] = queue.SimpleQueue()
        self._emergency_handler: Callable[[str, str], None] | None = None
        self._emergency_reason: str | None = None
        self._lock = threading.Lock()

    def put(self, event: OperatorEvent) -> None:
        """Queue an event for the orchestrator."""
        self._queue.put(event)

    def send(self, kind: str, value: Any = None, source: str = "operator") -> None:
        """Shorthand for ``put(OperatorEvent(kind, value, source))``."""
        self.put(OperatorEvent(kind, value, source))

    def drain(self) -> list[OperatorEvent]:
        """All events waiting, oldest first (never blocks)."""
        if self._queue.empty():  # the usual tick: no key pressed, no queue.Empty raised
            return []
        events: list[OperatorEvent] = []
        while True:
            try:
                events.append(self._queue.get_nowait())
            except queue.Empty:
                return events

    def on_emergency(self, handler: Callable[[str, str], None]) -> None:
        """Register ``handler(reason, source)``; called at once on ``emergency()``."""
        with self._lock:
            self._emergency_handler = handler
            pending = self._emergency_reason
        if pending is not None:
            handler(pending, "operator")

    def emergency(self, reason: str = "operator pressed x", source: str = "operator") -> None:
        """The ``x`` key: open the hand now and stop the run. Safe from any thread, repeatable."""
        with self._lock:
            if self._emergency_reason is None:
                self._emergency_reason = reason
            handler = self._emergency_handler
        if handler is not None:
            handler(reason, source)

    @property
    def emergency_reason(self) -> str | None:
        """Why the emergency stop was pressed, or None."""
        return self._emergency_reason
