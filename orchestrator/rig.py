"""The real rig: opening the devices named by the protocol (or the command line), the pre-run
checklist, and the operator's terminal (live panel + key reader) around a run."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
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
    from hardware.urls import register as register_url_handlers

    # a protocol may name an emulated port (qbsim://, fsrsim://) or a fault:// drill
    register_url_handlers()

    hand = SoftHand(hand_url or hw.hand.url, clock=clock, device_id=hw.hand.id,
                    baudrate=hw.hand.baudrate, timeout_s=hw.hand.timeout_s,
                    retries=hw.hand.retries)
    board = FsrBoard(sensors_url or hw.sensors.url, clock=clock, baudrate=hw.sensors.baudrate,
                     rate_hz=hw.sensors.rate_hz, channels=hw.sensors.channels)
    return hand, board


def run_checklist(session: Any, *, skip: bool = False, skip_reason: str | None = None,
                  stream_in: Any = None, stream_out: Any = None) -> Checklist:
    """Ask the operator to confirm each item (Enter/y = yes; n, x or anything else = stop)
    before any device is connected, and store every answer in the manifest.

    ``skip`` records the checklist as skipped with ``skip_reason`` (dry runs only: ``handshake
    run`` has no way to ask for it). A refusal raises ``LaunchError`` (exit 1; 3 for ``x``)."""
    from orchestrator.launch import LaunchError
    from orchestrator.runner import EXIT_EMERGENCY, EXIT_FAILED, EXIT_INTERRUPTED

    checklist = Checklist()
    if skip:
        checklist.skip(skip_reason or "--skip-checklist (dry run)")
        session.journal("operator", "checklist_skipped", reason=checklist.skipped_reason)
    else:
        stream_in = stream_in or sys.stdin
        out = stream_out or sys.stderr
        print("Before the hand moves, confirm each item:", file=out, flush=True)
        for n, item in enumerate(checklist.items, start=1):
            print(f"[{n}/{len(checklist.items)}] {item.text}? (Enter = yes, n = stop) ",
                  end="", flush=True, file=out)
            try:
                answer = stream_in.readline()
            except KeyboardInterrupt:  # Ctrl-C at the checklist: nothing moved, say so
                answer = "\x03"
            word = answer.strip().lower()
            if answer == "" or word not in ("", "y", "yes", "c"):
                code = {"x": EXIT_EMERGENCY, "\x03": EXIT_INTERRUPTED}.get(word, EXIT_FAILED)
                session.update_manifest(checklist=checklist.as_manifest(), status="aborted",
                                        reason=f"checklist not confirmed: {item.id}")
                session.journal("operator", "checklist_refused", item=item.id,
                                answer=word[:20] if answer else "EOF")
                raise LaunchError(f"\nnot started: checklist item '{item.text}' not "
                                  f"confirmed; the hand was not activated", code)
            checklist.confirm(item.id)
            session.journal("operator", "checklist_confirmed", item=item.id)
    session.update_manifest(checklist=checklist.as_manifest())
    return checklist


@contextmanager
def operator_terminal(inputs: OperatorInput, box: SnapshotBox, keys: bool | None = None, *,
                      protocol: Any = None, console: Any = None,
                      renderer: Callable[[Any], Any] | None = None,
                      stream: Any = None) -> Iterator[None]:
    """Live panel and key reader for the length of a run; the terminal is restored after.

    ``keys`` defaults to "stdin is a terminal". With ``protocol`` the jog and delay keys follow
    each phase's own steps. ``console``, ``renderer`` and ``stream`` (the key reader's input)
    default to the process's terminal; tests pass a pty and a renderer that freezes."""
    from orchestrator.operator.display import LiveDisplay
    from orchestrator.operator.keys import KeyReader, phase_keymaps

    stream = stream if stream is not None else sys.stdin
    with ExitStack() as stack:
        reader = None
        if keys if keys is not None else _is_tty(stream):
            reader = KeyReader(inputs, stream=stream, box=box,
                               phase_keymaps=phase_keymaps(protocol) if protocol else None)
            reader.start()
            stack.callback(reader.stop)
        extra: dict[str, Any] = {} if renderer is None else {"renderer": renderer}
        display = LiveDisplay(box, console=console,
                              note_text=(lambda: reader.note_text) if reader else None, **extra)
        display.start()
        stack.callback(display.stop)
        yield


def _is_tty(stream: Any) -> bool:
    try:
        return os.isatty(stream if isinstance(stream, int) else stream.fileno())
    except (OSError, ValueError, AttributeError):  # closed or fake stdin: no keys
        return False
