"""Bounds on plug-in code on the fast path, as a dry run has them (``control.plugin_calls``).

A plug-in kind's handler hooks and ``operate``, and a plug-in controller's ``step``, are called
through one :class:`~orchestrator.control.plugin_calls.Calls` per participant: a raise, or a
return its hook may not give, is a :class:`PluginFault` whose message is one line naming the
package, the hook and the file:line. Built-in code is called directly (it is ours, and it runs
every tick of every simulated participant). A call that does not come back within its bound
(the protocol's sensor watchdog, wall-clock time per call) cannot be interrupted: a watchdog
thread, one per process, notices it and ends the process with the one line through
:data:`on_stuck`, which a pool's worker sets to hand the line to its parent.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable
from typing import Any

from orchestrator.control.modes import ControllerMode
from orchestrator.control.plugin_calls import Calls, PluginFault, built_in
from orchestrator.core.exit_codes import ExitCode

__all__ = ["PluginFault", "calls_for", "on_stuck", "ours", "trigger_check", "watch"]

def ours(obj: object) -> bool:
    """Whether ``obj`` (a class, or an object by its class) comes with handshake; a controller
    mode only with its controller."""
    if not built_in(obj):
        return False
    return not isinstance(obj, ControllerMode) or ours(obj.controller)


def trigger_check(value: object) -> str | None:
    """What an ``on_tick`` or ``on_event`` may return on the fast path: None or a trigger."""
    return None if value is None or isinstance(value, str) else \
        "None or a trigger name such as 'finish'"


def _print_and_exit(line: str) -> None:
    """The default end of a process stuck in plug-in code: the one line, then exit 1."""
    print(f"handshake: {line}", file=sys.stderr, flush=True)
    os._exit(ExitCode.FAILED)


on_stuck: Callable[[str], None] = _print_and_exit  # called once, from the watchdog's thread
_watched: list[Calls] = []  # the participant whose plug-in calls are watched now
_lock = threading.Lock()
_thread: threading.Thread | None = None


def _watch() -> None:
    ended = threading.Event()
    while not ended.wait(_watched[0].limit_s / 4 if _watched else 0.05):
        calls = _watched[0] if _watched else None
        line = calls.overrun() if calls is not None else None
        if line is not None:
            on_stuck(line)
            return


def watch(calls: Calls) -> None:
    """From now on the process's watchdog watches ``calls`` (one participant at a time)."""
    global _thread
    with _lock:
        _watched[:] = [calls]
        if _thread is None:
            _thread = threading.Thread(target=_watch, name="fast-path-watchdog", daemon=True)
            _thread.start()


def calls_for(protocol: Any) -> Calls:
    """A participant's record of plug-in calls, naming code as a dry run's journal does."""
    from orchestrator.run import plugin_faults

    return Calls(protocol.safety.sensor_watchdog_s,
                 plugin_faults.namer(protocol, protocol.plugins))
