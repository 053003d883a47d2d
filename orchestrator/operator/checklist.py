"""The pre-run checklist of ``handshake run``: what the operator confirms before the hand moves.

Pure state: the orchestrator turns the operator's ``confirm`` events into ``confirm()`` calls
and stores ``as_manifest()`` in the session manifest's ``checklist`` key. The UTC time of each
confirmation comes from an injectable ``utc_now`` so tests and dry runs are deterministic.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any


@dataclass(frozen=True, slots=True)
class ChecklistItem:
    """One thing to confirm: a stable id for the manifest and the text the operator reads."""

    id: str
    text: str


DEFAULT_ITEMS: tuple[ChecklistItem, ...] = (
    ChecklistItem("consent", "Participant's informed consent is recorded"),
    ChecklistItem(
        "emergency_button",
        "Hardware emergency button is within reach and was tested just now",
    ),
    ChecklistItem("hand_in_place", "Participant's hand is in place inside the robot hand"),
    ChecklistItem("calibration", "Calibration is loaded (q0 and the FSR cubic for this rig)"),
)


# When the protocol calibrates q0 itself, q0 cannot be "loaded" before the run: the item asks
# only for what exists before the hand moves, and the q0 phase's own confirm covers q0.
CALIBRATED_IN_RUN = ChecklistItem(
    "calibration", "The FSR cubic for this rig is loaded (q0 is set in this run's calibrate_q0 "
    "phase, after this checklist)")


# A resumed session's hand may have been closed when the last run died: it was sent open
# and its motor switched off before this checklist, and the item asks for the hand as it is.
RESUMED_HAND = ChecklistItem(
    "hand_in_place", "The robot hand is open (sent open, motor off), the participant's hand "
    "is free and unhurt, and back in place inside it for the next trial")


def defers_calibration(protocol: Any) -> bool:
    """True when the protocol has a calibrate_q0 phase: its q0 exists only after it."""
    return any(kind.roles.q0 == "provides" for kind in getattr(protocol, "kinds", ()))


def items_for(protocol: Any, resuming: bool = False) -> tuple[ChecklistItem, ...]:
    """The checklist in the order the protocol's phases need it (``resuming``: for a hand
    that may have been closed when the last run died)."""
    items = DEFAULT_ITEMS
    if resuming:
        items = tuple(RESUMED_HAND if i.id == "hand_in_place" else i for i in items)
    if defers_calibration(protocol):
        return tuple(CALIBRATED_IN_RUN if i.id == "calibration" else i for i in items)
    return items


def _utc_now() -> datetime:
    return datetime.now(UTC)


class Checklist:
    """Items confirmed one by one (in any order); the run may start once ``all_confirmed``."""

    def __init__(
        self,
        items: Iterable[ChecklistItem] = DEFAULT_ITEMS,
        *,
        utc_now: Callable[[], datetime] = _utc_now,
    ) -> None:
        self.items: tuple[ChecklistItem, ...] = tuple(items)
        ids = [item.id for item in self.items]
        if len(set(ids)) != len(ids):
            raise ValueError(f"checklist ids must be unique, got {ids}")
        self._utc_now = utc_now
        self._confirmed: dict[str, str] = {}
        self.skipped_reason: str | None = None

    @property
    def pending(self) -> tuple[ChecklistItem, ...]:
        """Items not confirmed yet, in their order."""
        return tuple(item for item in self.items if item.id not in self._confirmed)

    @property
    def current(self) -> ChecklistItem | None:
        """The first pending item: what a bare ``confirm()`` (Enter / c) confirms."""
        pending = self.pending
        return pending[0] if pending else None

    @property
    def all_confirmed(self) -> bool:
        """True when every item is confirmed (or the checklist was skipped for a dry run)."""
        return self.skipped_reason is not None or not self.pending

    def confirm(self, item: str | int | None = None) -> ChecklistItem:
        """Confirm ``item`` (id, 0-based index, or None for the current one) and return it.

        Confirming an item twice keeps the first time: the manifest says when it was checked.
        """
        target = self._find(item)
        self._confirmed.setdefault(target.id, self._utc_now().isoformat())
        return target

    def skip(self, reason: str = "--skip-checklist (dry run)") -> None:
        """Record that the checklist was skipped (dry runs only; the caller enforces that)."""
        self.skipped_reason = reason

    def as_manifest(self) -> dict[str, Any]:
        """The manifest's ``checklist`` value: each item with the UTC time it was confirmed."""
        return {
            "skipped": self.skipped_reason,
            "items": [
                {"id": item.id, "text": item.text, "confirmed_utc": self._confirmed.get(item.id)}
                for item in self.items
            ],
        }

    def _find(self, item: str | int | None) -> ChecklistItem:
        if item is None:
            current = self.current
            if current is None:
                raise ValueError("every checklist item is already confirmed")
            return current
        if isinstance(item, int) and not isinstance(item, bool):
            if not 0 <= item < len(self.items):
                raise ValueError(f"checklist has {len(self.items)} items, no index {item}")
            return self.items[item]
        for candidate in self.items:
            if candidate.id == item:
                return candidate
        raise ValueError(f"no checklist item {item!r}; known: {[i.id for i in self.items]}")
