"""What one tick of the control loop leaves behind: the row the session writer stores.

Kept apart from the loop so that the session files (and the analysis that reads their
columns) depend on the record's shape, not on the loop that produces it.
"""

from __future__ import annotations

from dataclasses import dataclass

from orchestrator.control.modes import TickInputs
from orchestrator.control.safety import Trip


@dataclass(slots=True)
class TickRecord:
    """What one tick saw and sent; ``q_ref`` is the command that left the envelope."""

    inputs: TickInputs
    q_ref: int
    F_r: float | None
    trip: Trip | None
    late_s: float
