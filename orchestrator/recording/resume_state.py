"""Resuming after an unclean death: how the previous run ended, as found, and the hand opened
before anything else.

A process that died (SIGKILL, the OOM killer, a power loss, a crash in C code) wrote no end:
its manifest still says ``running``. The guardian process, when it opened the hand for it,
left ``guardian.json`` in the session folder. ``previous_end`` reads the manifest's own
reason first, then the guardian's record, and otherwise says it does not know. Such a hand may
still be closed on the participant's hand: ``open_at_once`` opens it and switches its motor
off before ``resume`` does anything else on the real rig, and ``release_before_checklist``
again right after the run's own connect, before the board is connected and before the
checklist is asked; the checklist is worded for a hand that may have been closed.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from hardware.base import Clock, DeviceError, Hand

GUARDIAN_RECORD = "guardian.json"
UNKNOWN = "unknown: the process died without a record"
# the statuses of a run that never wrote its end (``resuming``: a resume of an older version
# that died at its checklist)
UNCLEAN = frozenset({"running", "resuming", "created", None})


def guardian_record(folder: str | Path) -> dict[str, Any] | None:
    """The guardian's record of what it did, or None (none, or unreadable)."""
    try:
        value = json.loads((Path(folder) / GUARDIAN_RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def previous_end(folder: str | Path, manifest: dict[str, Any]) -> tuple[str, str]:
    """``(previous_status, previous_reason)`` as found: the manifest's, or for a run that
    died without its end, the guardian's record, or ``UNKNOWN``."""
    status = manifest.get("status")
    reason = manifest.get("reason")
    if status not in UNCLEAN and reason:
        return str(status), str(reason)
    found = "running" if status in (None, "resuming") else str(status)
    record = guardian_record(folder)
    if reason:
        return found, str(reason)
    if record is not None and record.get("acted"):
        cause = record.get("cause", "the main process stopped")
        silence = record.get("silence_ms")
        at = record.get("opened_at_wall")
        text = f"{cause}; the guardian opened the hand"
        if silence is not None:
            text += f" after {float(silence):.0f} ms of silence"
        if at:
            text += f" at {at}"
        return found, text
    return found, UNKNOWN


def release_before_checklist(hand: Hand, clock: Clock, session: Any) -> bool:
    """Open the hand, wait until it reports itself open, switch the motor off, and journal
    what was found. True when it reported itself open."""
    from orchestrator.control.release import open_and_release

    try:
        hand.open()  # first of all: one frame, no round trip before it
        found = hand.read_state().q_output
    except DeviceError as exc:
        found = None
        session.journal("safety", "open_failed", error=str(exc))
    opened = open_and_release(hand, clock, session.journal)
    session.journal("safety", "hand_released_before_checklist", q_output_found=found,
                    hand_opened=opened, motor="off")
    at = "" if found is None else f" (it was at q_output {found})"
    print(f"resuming: the hand was sent open{at} and its motor is off"
          + ("" if opened else "; it did NOT report itself open: check it by hand"),
          file=sys.stderr, flush=True)
    return opened


def open_at_once(hand: Any, clock: Clock) -> bool:
    """The first thing ``handshake resume`` does on the real rig, before the host checks and
    before the session is read: connect the hand alone, open it, switch its motor off, let
    the port go. A hand a live run holds (the port is locked) is left to that run. True when
    it reported itself open."""
    from hardware.exclusive import PortBusyError
    from orchestrator.control.release import open_and_release

    try:
        hand.connect()
        return open_and_release(hand, clock, lambda *_a, **_k: None)
    except PortBusyError:
        return False  # a live run owns it; resume refuses that session below
    except DeviceError:
        return False  # said again, with the way to check it, when the run connects
    finally:
        hand.close()
