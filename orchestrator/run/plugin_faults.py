"""A run's faults in code it calls: whose code it was, one line for the operator, the
tracebacks in the session's ``traceback.txt``, and the end of a run whose loop thread is stuck.

Used by :class:`orchestrator.run.orchestrator.Orchestrator`. A trial handler hook or a control
mode that raises, returns what its hook may not, or overruns its wall-clock bound ends the
run: the hand is opened first, the journal gets a ``plugin_failed`` (or ``plugin_stalled``)
event naming the package, its version and the place, and the operator gets one line, the
session path and the resume hint. When the loop's thread does not come back at all (a call
that never returns), the tick watchdog calls :func:`take_over`, which writes the session's
end from its own thread and ends the process (docs/plugins.md, "Bounds on plug-in code").
"""

from __future__ import annotations

import os
import sys
import termios
from collections.abc import Callable
from pathlib import Path
from typing import Any

from orchestrator.control.modes import ControllerMode
from orchestrator.control.plugin_calls import STEP, PluginFault
from orchestrator.control.where import raised_at
from orchestrator.phases.base import TrialHandler
from orchestrator.protocol.registry import Registry

TRACEBACK_FILE = "traceback.txt"


def namer(protocol: Any, reg: Registry) -> Callable[[object], str]:
    """``owner -> words`` naming the code behind a mode or a handler, with its package."""
    source = {(e.what, e.name): f"{e.package} {e.version}".strip() for e in reg.entries()}

    def name(owner: object) -> str:
        if isinstance(owner, ControllerMode):
            spec = protocol.controllers.get(owner.name)
            ctype = getattr(spec, "type", None) or "?"
            return (f"controller {owner.name} (type '{ctype}' from "
                    f"{source.get(('controller type', ctype), 'an unknown package')})")
        if isinstance(owner, type) and issubclass(owner, TrialHandler):
            return f"handler class {owner.__name__} ({_module_package(owner)})"
        if isinstance(owner, TrialHandler):
            kind = str(getattr(owner.plan, "kind", "?"))
            return (f"phase kind '{kind}' (from "
                    f"{source.get(('phase kind', kind), 'an unknown package')})")
        if callable(getattr(owner, "evaluate", None)):  # the sensor kind's ForceModel
            return _model_name(protocol)
        label = getattr(owner, "name", None)
        if isinstance(label, str) and callable(getattr(owner, STEP, None)):
            return f"control mode {label} ({_module_package(type(owner))})"
        return f"{type(owner).__name__} ({_module_package(type(owner))})"

    return name


def _model_name(protocol: Any) -> str:
    """``force sensor 'NAME' model (from PACKAGE VERSION)`` for the run's sensor kind."""
    from orchestrator.devices import SENSOR_WHAT, device_registry
    from orchestrator.devices.chosen import rig_devices

    kind = rig_devices(protocol).sensor_kind
    try:
        package, version = device_registry().source(SENSOR_WHAT, kind)
    except KeyError:
        package, version = "an unknown package", ""
    return f"force sensor '{kind}' model (from {package} {version})".replace(" )", ")")


def _module_package(cls: type) -> str:
    """``from PACKAGE VERSION`` for the distribution that holds ``cls``'s module."""
    from importlib import metadata

    top = cls.__module__.split(".", 1)[0]
    names = metadata.packages_distributions().get(top) or []
    if not names:
        return f"module {cls.__module__}"
    try:
        return f"from {names[0]} {metadata.version(names[0])}"
    except metadata.PackageNotFoundError:
        return f"from {names[0]}"


def trigger_check(events: Any) -> Callable[[object], str | None]:
    """A return check for ``on_tick``/``on_event``: None or one of the machine's triggers."""
    def check(value: object) -> str | None:
        if value is None or (isinstance(value, str) and value in events):
            return None
        return "None or a trigger name such as 'finish'"
    return check


def mode_check(value: object) -> str | None:
    """A return check for ``start``: something with a ``step`` to call."""
    return None if callable(getattr(value, STEP, None)) else f"a control mode (with {STEP})"


def status_check(value: object) -> str | None:
    """A return check for ``status``: the few words the panel's state path shows."""
    return None if isinstance(value, str) else "a str"


def count_check(value: object) -> str | None:
    """A return check for ``handshake_count``: a whole number, not negative."""
    ok = isinstance(value, int) and not isinstance(value, bool) and value >= 0
    return None if ok else "an int >= 0"


def escaped(orch: Any, exc: Exception) -> str:
    """The one line for an exception that ended the loop (a PluginFault already is one); its
    traceback is kept with the others, and the journal gets a ``plugin_failed`` event."""
    calls = orch.loop.calls
    if isinstance(exc, PluginFault):
        line = str(exc)
    else:  # the run's own code: no plug-in to blame, but the same one line
        line = f"{type(exc).__name__} at {raised_at(exc)}: {str(exc)[:120]}"
        calls.failures.append((line, "".join(_format(exc))))
    orch.note("loop", "plugin_failed", error=line, traceback=TRACEBACK_FILE)
    return f"{line} (traceback: {TRACEBACK_FILE} in the session)"


def _format(exc: BaseException) -> list[str]:
    import traceback

    return traceback.format_exception(exc)


def write_tracebacks(orch: Any) -> Path | None:
    """Write every kept traceback into the session's ``traceback.txt`` (None when none)."""
    failures = orch.loop.calls.failures
    if not failures:
        return None
    path = Path(orch.session.path) / TRACEBACK_FILE
    text = "".join(f"{line}\n{trace}\n" for line, trace in failures)
    if orch._safely(lambda: path.write_text(text)) is None:
        orch._safely(lambda: orch.session.update_manifest(traceback=TRACEBACK_FILE))
    return path


def take_over(orch: Any, why: str) -> None:
    """End the run for a loop thread that does not come back: the hand is open already (the
    stop request's emergency path opened it); park that thread for when it returns, write
    the session's end from here, say it in one line, and end the process."""
    calls = orch.loop.calls
    calls.park()
    calls.failures.append((f"{why} ({orch._end_reason})", calls.stack()))
    orch.note("safety", "loop_abandoned", reason=why, stop_reason=orch._end_reason,
              traceback=TRACEBACK_FILE)
    try:
        outcome = orch._finish(None)
        _dismiss_guardian(orch)
        _restore_terminal()
        print(f"run {outcome.status}: {outcome.reason}", file=sys.stderr)
        print(f"the loop's thread was stuck; its stack is in {outcome.session_path}/"
              f"{TRACEBACK_FILE}; every file recorded so far is kept; continue with: "
              f"handshake resume {outcome.session_path}", file=sys.stderr)
        print(outcome.session_path, flush=True)
        sys.stderr.flush()
        code = int(outcome.exit_code)
    except BaseException as exc:  # the end must come: say why it is incomplete, then exit
        print(f"run aborted; its end could not be written ({type(exc).__name__}: {exc}); "
              f"session {orch.session.path}", file=sys.stderr, flush=True)
        code = 1
    os._exit(code)


def _dismiss_guardian(orch: Any) -> None:
    """The hand is open and the session's end is written: the guardian need not act on the
    exit that follows (it would journal a death that was an orderly end)."""
    guardian = getattr(orch, "guardian", None)
    if guardian is not None:
        guardian.disarm(orch.loop)
        guardian.close()


def _restore_terminal() -> None:
    """Echo and line mode back on, cursor shown: the panel cannot undo its raw mode now."""
    try:
        if os.isatty(0):
            attrs = termios.tcgetattr(0)
            attrs[3] |= termios.ECHO | termios.ICANON
            termios.tcsetattr(0, termios.TCSANOW, attrs)
        if sys.stdout.isatty():
            sys.stdout.write("\x1b[?25h")
            sys.stdout.flush()
    except (OSError, termios.error, ValueError):
        pass
