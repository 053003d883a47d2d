"""The real rig: opening the devices named by the protocol (or the command line), the pre-run
checklist, and the operator's terminal (live panel + key reader) around a run."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator, Mapping
from contextlib import ExitStack, contextmanager
from typing import Any

from hardware.base import Clock
from orchestrator.operator.checklist import Checklist
from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.snapshot import SnapshotBox

SIMULATED_SCHEMES = ("qbsim://", "fsrsim://")


def check_real_ports(hw: Any, *, hand_url: str | None, sensors_url: str | None,
                     command: str = "run", where: Mapping[str, str] | None = None) -> None:
    """LaunchError (exit 2) before anything opens when a device would be the simulated rig's:
    ``handshake run`` needs the real ports (the shipped sim rig names ``qbsim://rig``).
    ``where``: option -> the ``file:line`` the port came from (``rigfile.layers``)."""
    from orchestrator.run.launch import LaunchError

    for option, given, url, what in (("--hand", hand_url, hw.hand.url, "hand's"),
                                     ("--sensors", sensors_url, hw.sensors.url,
                                      "sensor board's")):
        # an explicit simulated URL is the caller's choice; the rig's default is not
        if not given and (not url or url.startswith(SIMULATED_SCHEMES)):
            at = (where or {}).get(option)
            source = (f"the {what} port ({url}{', from ' + at if at else ''}) is the simulated "
                      "rig" if url else "the rig profile names none")
            raise LaunchError(
                f"handshake {command} needs the {what} port: {source}; "
                f"pass {option} PORT (find it with `handshake ports`) or --rig FILE with the "
                "rig's ports (`handshake rig init` writes one), or try the protocol on the "
                "simulated rig with `handshake dry-run`")


def open_devices(protocol: Any, clock: Clock, *, hand_url: str | None = None,
                 sensors_url: str | None = None) -> tuple[Any, Any]:
    """The drivers of the protocol's rig, through their device kinds (nothing is opened
    yet); ``hand_url`` / ``sensors_url`` (the command line) replace the rig's ports."""
    from orchestrator.devices.chosen import open_rig_devices, rig_devices

    d = rig_devices(protocol)
    return open_rig_devices(d.hand_kind, hand_url or d.hand_url, d.hand_settings,
                            d.sensor_kind, sensors_url or d.sensor_url, d.sensor_settings,
                            clock)


def run_checklist(session: Any, *, skip: bool = False, skip_reason: str | None = None,
                  stream_in: Any = None, stream_out: Any = None,
                  protocol: Any = None, late: Any = None, resuming: bool = False
                  ) -> Checklist:
    """Ask the operator to confirm each item, one key each (y/Enter = yes, n = no, x = stop
    at the key press), before the hand is activated, and store every answer in the manifest.

    ``skip`` records the checklist as skipped with ``skip_reason`` (dry runs only: ``handshake
    run`` has no way to ask for it). A refusal raises ``LaunchError`` (exit 1; 3 for ``x``, 130
    for Ctrl-C); the session folder made for the run is removed, as nothing was recorded."""
    from orchestrator.operator.checklist import items_for
    from orchestrator.operator.checklist_keys import PROMPT, KeyAnswers

    items = items_for(protocol, resuming)
    if late is not None:  # asked after its phase (operator.late_checklist), not now
        items = tuple(late.item if i.id == late.item.id else i for i in items)
    checklist = Checklist(items)
    asked = [i for i in checklist.items if late is None or i.id != late.item.id]
    if skip:
        checklist.skip(skip_reason or "--skip-checklist (dry run)")
        session.journal("operator", "checklist_skipped", reason=checklist.skipped_reason)
        session.update_manifest(checklist=checklist.as_manifest())
        return checklist
    out = stream_out or sys.stderr
    current = asked[0] if asked else None
    try:  # Ctrl-C may land anywhere in here (a print, a wait): always the same answer
        print("Before the hand moves, confirm each item:", file=out, flush=True)
        with KeyAnswers(stream_in if stream_in is not None else sys.stdin) as keys:
            for n, item in enumerate(asked, start=1):
                current = item
                print(f"[{n}/{len(asked)}] {item.text}? {PROMPT} ", end="", flush=True,
                      file=out)
                answer = keys.ask()
                print(answer, file=out, flush=True)
                if answer != "yes":
                    _refuse(session, item, answer)
                checklist.confirm(item.id)
                session.journal("operator", "checklist_confirmed", item=item.id)
    except KeyboardInterrupt:  # nothing moved: say so, like any refusal
        print(file=out, flush=True)
        _refuse(session, current, "ctrl-c")
    session.update_manifest(checklist=checklist.as_manifest())
    if late is not None:
        late.checklist = checklist
    return checklist


def _refuse(session: Any, item: Any, answer: str) -> None:
    """End the checklist with ``answer`` at ``item``: LaunchError (1; 3 for x, 130 Ctrl-C)."""
    from orchestrator.core.exit_codes import ExitCode
    from orchestrator.run.launch import LaunchError

    code = {"x": ExitCode.EMERGENCY, "ctrl-c": ExitCode.INTERRUPTED}.get(answer,
                                                                      ExitCode.FAILED)
    why = {"x": "x pressed", "ctrl-c": "interrupted (Ctrl-C)"}.get(answer, "not confirmed")
    item_id = item.id if item is not None else "checklist"
    text = item.text if item is not None else "checklist"
    kept = _discard_unstarted(session, item_id, answer)
    raise LaunchError(f"not started: checklist item '{text}' {why}; the hand was not "
                      f"activated{kept}", code)


def _discard_unstarted(session: Any, item: str, answer: str) -> str:
    """Remove the session folder of a run that never started; the tail of the message."""
    from orchestrator.recording.storage import discard_unstarted

    try:
        session.journal("operator", "checklist_refused", item=item, answer=answer)
        session.update_manifest(status="aborted", reason=f"checklist not confirmed: {item}")
    except OSError:
        pass
    if discard_unstarted(session):
        return "; no session folder was kept"
    return f"; the session folder is kept: {session.path}"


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
    from orchestrator.operator.terminal_watch import OutputWatch, lost_terminal

    stream = stream if stream is not None else sys.stdin
    on_lost = lost_terminal(inputs)  # the keys, the display and the output: one way out
    with ExitStack() as stack:
        reader = None
        if keys if keys is not None else _is_tty(stream):
            reader = KeyReader(inputs, stream=stream, box=box, on_lost=on_lost,
                               phase_keymaps=phase_keymaps(protocol) if protocol else None)
            reader.start()
            stack.callback(reader.stop)
        extra: dict[str, Any] = {} if renderer is None else {"renderer": renderer}
        display = LiveDisplay(box, console=console, on_lost=on_lost,
                              note_text=(lambda: reader.note_text) if reader else None, **extra)
        if console is None:  # the process's own stdout (tests pass a console of their own)
            stack.enter_context(OutputWatch(on_lost))
        display.start()
        stack.callback(display.stop)
        yield


def _is_tty(stream: Any) -> bool:
    try:
        return os.isatty(stream if isinstance(stream, int) else stream.fileno())
    except (OSError, ValueError, AttributeError):  # closed or fake stdin: no keys
        return False
