"""Noticing that the operator's terminal went away, so the run stops instead of going on blind.

The keys (EOF or EIO on the key reader, ``operator.keys``), the display (a write that fails
with EPIPE or EIO) and this watch all report to one ``on_lost(why)``, which takes the
emergency path with the reason "terminal lost (...)". The watch blocks in ``poll`` on the
display's output with no events asked for: the kernel still reports POLLERR when the reader
of a pipe has gone (``handshake run ... | head``) and POLLHUP when a terminal hung up, so the
loss is seen the moment it happens, not at the display's next write. A regular file or
/dev/null never reports either.
"""

from __future__ import annotations

import errno
import os
import select
import sys
import threading
from collections.abc import Callable
from typing import Any

LOST_ERRNOS = frozenset({errno.EPIPE, errno.EIO, errno.ENXIO, errno.ECONNRESET})
_GONE = select.POLLERR | select.POLLHUP | select.POLLNVAL


def is_terminal_loss(exc: BaseException) -> bool:
    """True for the errors a write to a closed pipe or a hung-up terminal raises."""
    return isinstance(exc, OSError) and exc.errno in LOST_ERRNOS


def _fileno(stream: Any) -> int | None:
    try:
        return int(stream.fileno())
    except (AttributeError, OSError, ValueError):
        return None


def gone(fd: int) -> bool:
    """True when ``fd``'s other end is gone (a closed pipe, a hung-up terminal)."""
    poller = select.poll()
    poller.register(fd, 0)
    try:
        return any(ev & _GONE for _, ev in poller.poll(0))
    except OSError:
        return True


def silence_lost_outputs() -> None:
    """Point stdout and stderr at /dev/null where their other end is gone, so the last words
    of a run (and the interpreter's exit) do not fail on them; the session records why."""
    for stream in (sys.stdout, sys.stderr):
        fd = _fileno(stream)
        if fd is None or not gone(fd):
            continue
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, fd)
            os.close(devnull)
        except OSError:
            pass


def lost_terminal(inputs: Any) -> Callable[[str], None]:
    """The ``on_lost`` of a run: the emergency path with "terminal lost (why)", then the dead
    outputs silenced so the run's last words cannot fail on them."""

    def on_lost(why: str) -> None:
        inputs.emergency(f"terminal lost ({why})", "operator")
        silence_lost_outputs()

    return on_lost


class OutputWatch:
    """``with OutputWatch(on_lost):`` calls ``on_lost(why)`` once if stdout goes away."""

    def __init__(self, on_lost: Callable[[str], None], stream: Any = None) -> None:
        self.on_lost = on_lost
        self._fd = _fileno(stream if stream is not None else sys.stdout)
        self._wake_r, self._wake_w = os.pipe()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> OutputWatch:
        if self._fd is not None:
            self._thread = threading.Thread(target=self._watch, name="output-watch",
                                            daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        os.write(self._wake_w, b"\0")
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        os.close(self._wake_r)
        os.close(self._wake_w)

    def _watch(self) -> None:
        assert self._fd is not None
        poller = select.poll()
        poller.register(self._fd, 0)
        poller.register(self._wake_r, select.POLLIN)
        while True:
            try:
                events = poller.poll()
            except InterruptedError:
                continue
            except OSError:
                return
            for fd, ev in events:
                if fd == self._wake_r:
                    return
                if ev & _GONE:
                    what = "hung up" if ev & select.POLLHUP else "closed"
                    self.on_lost(f"display: stdout {what}")
                    return
