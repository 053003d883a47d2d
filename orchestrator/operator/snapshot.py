"""What the display sees: an immutable snapshot the loop publishes each tick.

The loop replaces ``SnapshotBox.value`` (one reference assignment, no lock); the display reads
it at its own pace, so a slow or frozen display can never delay the loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class Snapshot:
    """The state of the run at one tick."""

    t: float = 0.0
    state_path: tuple[str, ...] = ()  # e.g. ("user_study", "trial 3/15", "C4", "handshaking")
    phase: str = ""
    trial_index: int = 0  # 1-based, 0 when not in a trial
    trial_count: int = 0
    controller: str | None = None
    F_h: float = 0.0
    F_r: float | None = None
    q_ref: int = 0
    q_output: int = 0
    current_ma: int = 0
    contact: bool = False
    handshakes: int = 0
    phase_elapsed_s: float = 0.0
    phase_total_s: float | None = None  # None when the phase is not timed
    delay_s: float = 0.0
    late_ticks: int = 0
    dropped_frames: int = 0
    corrupt_frames: int = 0
    warnings: tuple[str, ...] = ()
    keys: tuple[tuple[str, str], ...] = ()  # (key, what it does) valid now
    prompt: str | None = None  # a question waiting for the operator, if any
    answers: tuple[int | None, ...] = ()  # Likert answers so far in the current questionnaire
    trace: tuple[tuple[float, float, float], ...] = field(default=())  # (t, F_h, F_r) recent
    status: str = "running"  # running | completed | aborted
    message: str | None = None


class SnapshotBox:
    """A single-slot mailbox between the loop (writer) and the display (reader)."""

    def __init__(self) -> None:
        self.value: Snapshot = Snapshot()
