"""Which signal does what while the hand is on (docs/safety.md, "Signals").

Every signal whose default action would end or stop the process either takes the emergency
path (the hand is opened first, the reason recorded, an exit code of its own, the session
resumable) or is deliberately ignored:

- emergency: SIGHUP (the terminal went away: "terminal lost"), SIGINT (Ctrl-C), SIGTERM,
  SIGQUIT (Ctrl-\\), SIGTSTP (Ctrl-Z: a run never suspends with the hand closed), SIGUSR1,
  SIGUSR2, SIGALRM, SIGVTALRM, SIGPROF, SIGXCPU, SIGXFSZ, SIGIO, SIGPWR, SIGSTKFLT and the
  real-time signals;
- ignored: SIGPIPE (a write to a closed pipe fails with EPIPE instead, which the display
  reports as "terminal lost"), SIGTTIN and SIGTTOU (a run in the background reads EIO and
  writes through instead of stopping with the hand closed; the key reader treats the
  background as a lost terminal);
- left to the guardian process: SIGSEGV, SIGBUS, SIGILL, SIGFPE, SIGABRT, SIGSYS, SIGTRAP
  (raised by a fault in the process itself: a handler cannot resume the faulting code, so the
  process dies at once and the guardian opens the hand), SIGKILL and SIGSTOP (uncatchable).

The signals are not acted on in the handler: ``signal.set_wakeup_fd`` makes the C-level
handler write the signal's number to a pipe at once, and a thread blocked on that pipe takes
the emergency path. So the open command does not wait for the main thread (the control loop)
to reach its next bytecode, and never waits on a lock the interrupted thread holds. SIGCONT
(after SIGSTOP and ``fg``) calls the continue listeners: the key reader puts the terminal
back in single-key mode, as a shell's ``fg`` leaves it in line mode.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from orchestrator.core.exit_codes import ExitCode

EMERGENCY = "emergency"
IGNORED = "ignored"
FAULT = "fault"  # left at its default action: the guardian process covers it

TERMINAL_LOST = "terminal lost"
_FAULTS = ("SIGSEGV", "SIGBUS", "SIGILL", "SIGFPE", "SIGABRT", "SIGSYS", "SIGTRAP")
_IGNORED = ("SIGPIPE", "SIGTTIN", "SIGTTOU")
_NAMED_REASONS = {
    "SIGINT": "interrupted (Ctrl-C)",
    "SIGTERM": "interrupted (SIGTERM)",
    "SIGHUP": f"{TERMINAL_LOST} (SIGHUP)",
    "SIGQUIT": "interrupted (Ctrl-\\, SIGQUIT)",
    "SIGTSTP": "stopped by Ctrl-Z (SIGTSTP): a run is never suspended with the hand closed",
}
# default action "ignore" or "continue": nothing to do for the hand's sake
_HARMLESS = ("SIGCHLD", "SIGCONT", "SIGURG", "SIGWINCH", "SIGKILL", "SIGSTOP")

_continue_listeners: list[Callable[[], None]] = []
_listeners_lock = threading.Lock()


@dataclass(frozen=True)
class SignalRule:
    """What one signal does during a run."""

    signum: int
    name: str
    action: str  # EMERGENCY | IGNORED | FAULT
    reason: str | None  # the manifest's reason (emergency signals)
    exit_code: int | None


def signal_name(signum: int) -> str:
    """``SIGUSR1``; ``SIGRTMIN+3`` for the real-time ones."""
    rtmin = int(signal.SIGRTMIN)
    if rtmin < signum < int(signal.SIGRTMAX):
        return f"SIGRTMIN+{signum - rtmin}"
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def rules() -> list[SignalRule]:
    """The table: every signal of this platform that would end or stop the process."""
    out = []
    for signum in sorted(int(s) for s in signal.valid_signals()):
        name = signal_name(signum)
        if name in _HARMLESS:
            continue
        if name in _FAULTS:
            out.append(SignalRule(signum, name, FAULT, None, None))
        elif name in _IGNORED:
            out.append(SignalRule(signum, name, IGNORED, None, None))
        else:
            reason = _NAMED_REASONS.get(name, f"signal {name}")
            out.append(SignalRule(signum, name, EMERGENCY, reason, exit_code_for(reason)))
    return out


def reason_for(signum: int) -> str:
    """The reason an emergency signal is recorded with."""
    name = signal_name(signum)
    return _NAMED_REASONS.get(name, f"signal {name}")


def exit_code_for(reason: str) -> ExitCode:
    """The exit code of an emergency stop that ended the run for ``reason``: 128 + the
    signal's number (the shell's convention), 129 for a lost terminal whatever noticed it,
    130 for Ctrl-C and SIGTERM as ever, 3 for ``x``."""
    if reason.startswith(TERMINAL_LOST):
        return ExitCode.TERMINAL_LOST
    if reason.startswith("interrupted (Ctrl-C") or reason.startswith("interrupted (SIGTERM"):
        return ExitCode.INTERRUPTED
    for name, text in _NAMED_REASONS.items():
        if reason.startswith(text):
            return ExitCode(128 + int(getattr(signal, name)))
    if reason.startswith("signal SIG"):
        name = reason.split()[1]
        rtmin = int(signal.SIGRTMIN)
        if name.startswith("SIGRTMIN+"):
            return ExitCode(128 + rtmin + int(name.split("+", 1)[1]))
        if hasattr(signal, name):
            return ExitCode(128 + int(getattr(signal, name)))
    if "interrupt" in reason:  # older callers' wording
        return ExitCode.INTERRUPTED
    return ExitCode.EMERGENCY


def add_continue_listener(listener: Callable[[], None]) -> None:
    """Call ``listener()`` (from the signal thread) each time the process is continued."""
    with _listeners_lock:
        _continue_listeners.append(listener)


def remove_continue_listener(listener: Callable[[], None]) -> None:
    """Stop calling ``listener`` (no error when it was not added)."""
    with _listeners_lock:
        if listener in _continue_listeners:
            _continue_listeners.remove(listener)


def _continued() -> None:
    with _listeners_lock:
        listeners = list(_continue_listeners)
    for listener in listeners:
        try:
            listener()
        except Exception:  # noqa: BLE001 - a terminal gone meanwhile: the reader reports it
            pass


def _no_op(_signum: int, _frame: Any) -> None:
    """The Python-level handler: the work is done by the wake-up thread."""


@contextmanager
def signals_to_emergency(emergency: Callable[[str, str], None]) -> Iterator[list[int]]:
    """For the length of a run: emergency signals call ``emergency(reason, "operator")``
    from a thread of their own, the ignored ones are ignored, SIGCONT calls the continue
    listeners. Yields the list the received signal numbers are appended to. Outside the
    main thread (a test's run) nothing is installed."""
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    old: dict[int, Any] = {}
    caught = [r.signum for r in rules() if r.action == EMERGENCY]
    try:
        old_wakeup = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    except ValueError:  # not the main interpreter
        os.close(read_fd)
        os.close(write_fd)
        yield received
        return

    def watch() -> None:
        while True:
            try:
                data = os.read(read_fd, 64)
            except OSError:
                return
            for signum in data:
                if signum == 0:  # the stop byte written below
                    return
                received.append(signum)
                if signum == signal.SIGCONT:
                    _continued()
                elif signum in caught:
                    emergency(reason_for(signum), "operator")

    thread = threading.Thread(target=watch, name="signal-watch", daemon=True)
    thread.start()
    try:
        for signum in caught + [int(signal.SIGCONT)]:
            old[signum] = signal.signal(signum, _no_op)
        for rule in rules():
            if rule.action == IGNORED:
                old[rule.signum] = signal.signal(rule.signum, signal.SIG_IGN)
        yield received
    finally:
        for signum, handler in old.items():
            try:
                signal.signal(signum, handler)
            except (OSError, ValueError, TypeError):
                pass
        signal.set_wakeup_fd(old_wakeup)
        try:
            os.write(write_fd, b"\0")
        except OSError:
            pass
        thread.join(timeout=1.0)
        os.close(write_fd)
        os.close(read_fd)


class Terminated(KeyboardInterrupt):
    """SIGTERM outside a run's own handling: the command ends as for Ctrl-C (every cleanup
    that Ctrl-C gets runs), with one line and exit 130."""


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """For the length of a command, in this process only: SIGTERM raises :class:`Terminated`
    in the main thread (a run replaces this with its emergency path while the hand is on). A
    process forked meanwhile (a worker pool) inherits the handler, so there it puts the
    default action back and dies of the signal, as a worker is expected to."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    parent = os.getpid()

    def on_sigterm(signum: int, _frame: Any) -> None:
        if os.getpid() != parent:
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        raise Terminated

    old = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old if old is not None else signal.SIG_DFL)
