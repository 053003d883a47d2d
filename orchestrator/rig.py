"""The real rig: opening the devices named by the protocol (or the command line), the pre-run
checklist, and the operator's terminal (live panel + key reader) around a run."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from typing import Any

from hardware.base import Clock
from orchestrator.operator.checklist import Checklist
from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.snapshot import SnapshotBox


def open_devices(hw: Any, clock: Clock, *, hand_url: str | None = None,
                 sensors_url: str | None = None) -> tuple[Any, Any]:
    """The production drivers for the protocol's hardware (nothing is opened yet)."""
    from hardware.fsr.driver import FsrBoard
    from hardware.qb.driver import SoftHand

    hand = SoftHand(hand_url or hw.hand.url, clock=clock, device_id=hw.hand.id,
                    baudrate=hw.hand.baudrate, timeout_s=hw.hand.timeout_s,
                    retries=hw.hand.retries)
    board = FsrBoard(sensors_url or hw.sensors.url, clock=clock, baudrate=hw.sensors.baudrate,
                     rate_hz=hw.sensors.rate_hz, channels=hw.sensors.channels)
    return hand, board


def run_checklist(session: Any, *, skip: bool, stream_in: Any = None) -> Checklist:
    """Ask the operator to confirm each item (Enter = yes, anything else = stop); store it."""
    from orchestrator.launch import LaunchError

    checklist = Checklist()
    if skip:
        checklist.skip()
    else:
        stream_in = stream_in or sys.stdin
        for item in checklist.items:
            print(f"[ ] {item.text}? (Enter to confirm, n to stop) ", end="", flush=True,
                  file=sys.stderr)
            answer = stream_in.readline()
            if answer == "" or answer.strip().lower() not in ("", "y", "yes", "c"):
                session.update_manifest(checklist=checklist.as_manifest(), status="aborted",
                                        reason=f"checklist not confirmed: {item.id}")
                session.journal("operator", "checklist_refused", item=item.id)
                raise LaunchError(f"not started: checklist item '{item.text}' not confirmed", 1)
            checklist.confirm(item.id)
            session.journal("operator", "checklist_confirmed", item=item.id)
    session.update_manifest(checklist=checklist.as_manifest())
    return checklist


@contextmanager
def operator_terminal(inputs: OperatorInput, box: SnapshotBox, keys: bool | None = None
                      ) -> Iterator[None]:
    """Live panel and key reader for the length of a run; the terminal is restored after.

    ``keys`` defaults to "stdin is a terminal"."""
    from orchestrator.operator.display import LiveDisplay
    from orchestrator.operator.keys import KeyReader

    with ExitStack() as stack:
        reader = None
        if keys if keys is not None else sys.stdin.isatty():
            reader = KeyReader(inputs, box=box)
            reader.start()
            stack.callback(reader.stop)
        display = LiveDisplay(box, note_text=reader.note_text if reader else None)
        display.start()
        stack.callback(display.stop)
        yield
