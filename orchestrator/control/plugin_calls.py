"""Bounds on the code a run calls but does not own: a control mode's ``step`` and a trial
handler's hooks, built-in or from a plug-in package.

Every such call is timed on the wall clock, whatever clock the run uses, so a dry run on the
virtual clock holds plug-in code to the same bound as a run on the rig. The loop's thread
records what it is calling (``enter``/``leave``); the tick watchdog
(``orchestrator.control.stall_watch``) reads that from its own thread and takes the emergency
path when a call overruns. A call that raises, or returns what its hook may not return,
becomes a :class:`PluginFault` whose message is one line naming the code and where it failed;
the traceback is kept for the session's ``traceback.txt``.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
from collections.abc import Callable
from typing import TypeVar

from orchestrator.control.modes import Command, ControlMode, TickInputs
from orchestrator.control.where import defined_at, raised_at, where

T = TypeVar("T")
STEP = ControlMode.step.__name__  # the hook a mode has, by the method's own name
Check = Callable[[object], str | None]  # what a hook returned -> why it is refused, or None


BUILT_IN = ("orchestrator", "hardware")  # the top-level packages whose code is handshake's


def built_in(obj: object) -> bool:
    """Whether ``obj`` (a class, or an object by its class) comes with handshake rather than
    from a plug-in package: hot paths call built-in code directly, plug-in code through
    :class:`Calls`."""
    module = obj.__module__ if isinstance(obj, type) else type(obj).__module__
    return module.split(".", 1)[0] in BUILT_IN


class PluginFault(Exception):
    """Code the run called raised, or returned what its hook may not; ``str()`` is one line."""


def default_name(owner: object) -> str:
    """``control mode NAME`` or the owner's class name, when nothing better is known."""
    name = getattr(owner, "name", None)
    return f"control mode {name}" if isinstance(name, str) else type(owner).__name__


class Calls:
    """The one call into outside code the loop's thread is in, if any, since when (wall)."""

    def __init__(self, limit_s: float, name_of: Callable[[object], str] = default_name) -> None:
        self.limit_s = float(limit_s)
        self.name_of = name_of
        self.current: tuple[object, str, float] | None = None  # (owner, hook, wall start)
        self.thread_id: int | None = None  # the loop's thread, for its stack when stuck
        self.failures: list[tuple[str, str]] = []  # (one line, traceback text), in order
        self._parked = threading.Event()  # set once another thread ended the run for it

    # -- on the loop's thread --------------------------------------------------------------
    def enter(self, owner: object, hook: str) -> None:
        """The loop's thread is about to call ``owner.hook``."""
        self.thread_id = threading.get_ident()
        self.current = (owner, hook, time.monotonic())

    def leave(self) -> None:
        """The call returned. When the run was ended for the stuck thread meanwhile, the
        thread stops here: the watchdog owns the session's last writes and ends the process."""
        self.current = None
        if self._parked.is_set():
            threading.Event().wait()  # forever: the process is about to exit

    def call(self, owner: object, hook: str, fn: Callable[..., T], *args: object,
             check: Check | None = None) -> T:
        """``fn(*args)`` as ``owner.hook``: a raise or a refused return is a PluginFault."""
        self.enter(owner, hook)
        try:
            result = fn(*args)
        except (PluginFault, OSError):  # an OSError: a session write failed (run_record.py)
            raise
        except Exception as exc:
            raise PluginFault(self.failed(owner, hook, exc)) from exc
        finally:
            self.leave()
        why = check(result) if check is not None else None
        if why is not None:
            line = (f"{self.name_of(owner)} returned {result!r:.60} from {hook}; allowed: {why} "
                    f"(returned by {defined_at(fn)})")
            self.failures.append((line, ""))
            raise PluginFault(line)
        return result

    def step(self, mode: ControlMode, inputs: TickInputs) -> Command:
        """One tick's command from ``mode``; a raise, a non-Command or an overrun of the bound
        is a faulted command (the envelope trips on it and the hand opens)."""
        self.enter(mode, STEP)
        started = self.current[2] if self.current is not None else time.monotonic()
        try:
            wanted = mode.step(inputs)
        except Exception as exc:
            return Command(0.0, None, False, self.failed(mode, STEP, exc))
        finally:
            self.leave()
        if not isinstance(wanted, Command):
            line = (f"{self.name_of(mode)} returned {wanted!r:.60} from {STEP}; allowed: a "
                    f"Command (returned by {defined_at(mode.step)})")
            self.failures.append((line, ""))
            return Command(0.0, None, False, line)
        if wanted.error is not None:  # a controller's raise, turned into a fault by its mode
            return Command(0.0, None, False, self.failed(mode, STEP, wanted.error))
        if wanted.fault is not None:  # its mode refused what it returned: name its package
            short, full = f"controller {getattr(mode, 'name', '')} ", self.name_of(mode)
            if wanted.fault.startswith(short) and full.startswith(short):
                law = getattr(getattr(mode, "controller", None), STEP, None)
                return Command(0.0, None, False, full + wanted.fault[len(short) - 1:] + (
                    f" (returned by {defined_at(law)})" if law is not None else ""))
        took = time.monotonic() - started
        if took > self.limit_s and wanted.fault is None:
            return Command(0.0, None, False, f"{self.name_of(mode)} took {took:.2f} s in one "
                           f"call to {STEP} (limit: {self.limit_s:g} s of wall-clock time)")
        return wanted

    def failed(self, owner: object, hook: str, exc: BaseException) -> str:
        """The one line for ``exc`` raised by ``owner.hook``; its traceback is kept."""
        line = (f"{self.name_of(owner)} raised {type(exc).__name__} in {hook} at "
                f"{raised_at(exc)}: {str(exc)[:120]}")
        self._keep(line, exc)
        return line

    def _keep(self, line: str, exc: BaseException) -> None:
        self.failures.append((line, "".join(traceback.format_exception(exc))))

    # -- on the watchdog's thread ----------------------------------------------------------
    def overrun(self) -> str | None:
        """The one line for a call past the bound, with the stuck thread's stack kept; None
        while every call is within it."""
        current = self.current
        if current is None or time.monotonic() - current[2] <= self.limit_s:
            return None
        stuck = self.in_call()
        if stuck is None or self.current is not current:
            return None
        line = f"{stuck} (limit: {self.limit_s:g} s of wall-clock time per call)"
        self.failures.append((line, self.stack()))
        return line

    def in_call(self) -> str | None:
        """Which outside code the loop's thread is in now, for how long and where, or None
        (the guardian names it when it opened the hand during that call)."""
        current = self.current
        if current is None:
            return None
        owner, hook, started = current
        frame = sys._current_frames().get(self.thread_id or -1)
        return (f"{self.name_of(owner)} stuck in {hook} for {time.monotonic() - started:.2f} s "
                f"at {where(frame)}")

    def stack(self) -> str:
        """The loop thread's stack now (most recent call last), or an empty string."""
        frame = sys._current_frames().get(self.thread_id or -1)
        if frame is None:
            return ""
        return "Stack of the stuck thread (most recent call last):\n" + "".join(
            traceback.format_stack(frame))

    @property
    def parked(self) -> bool:
        """Another thread ended the run for a stuck loop thread: call no outside code now."""
        return self._parked.is_set()

    def park(self) -> None:
        """From now on the loop's thread stops when it comes back from outside code."""
        self._parked.set()
