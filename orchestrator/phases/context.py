"""What a trial handler may use of the run: the :class:`RunContext` the orchestrator gives it.

A handler never touches hardware. Through this context it swaps the loop's control mode,
moves the delay, writes journal notes, reads and sets q0, looks up controllers and the
protocol, and ends the run on a fault — and nothing else.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from orchestrator.control.controllers import ControllerLaw
    from orchestrator.control.force_map import ForceMap
    from orchestrator.control.modes import ControlMode
    from orchestrator.protocol.model import Protocol as ProtocolSpec


class RunContext(Protocol):
    """The run as a trial handler sees it (``orchestrator.orchestrator.Orchestrator``)."""

    protocol: ProtocolSpec
    force_map: ForceMap

    def set_mode(self, mode: ControlMode) -> None:
        """Swap the loop's control mode (takes effect next tick)."""

    def set_delay(self, seconds: float) -> None:
        """Move the sensorimotor delay live."""

    def note(self, source: str, event: str, **details: Any) -> None:
        """Write a journal line (``source``: operator, loop, safety, machine or timer)."""

    def update_manifest(self, **changes: Any) -> None:
        """Change the session manifest (replaced atomically)."""

    def controller(self, name: str) -> ControllerLaw:
        """The controller the protocol defines under ``name``."""

    def require_q0(self) -> int:
        """The participant's q0; ends the run with a clear reason when there is none."""

    def q0_for(self, controller: str) -> int:
        """q0 for a controller (0 for one that does not use it)."""

    def set_q0(self, q0: int, how: str) -> None:
        """Keep a newly calibrated q0 for this run and the participant's later sessions."""

    def fail(self, reason: str) -> None:
        """End the run as aborted because of ``reason``."""
