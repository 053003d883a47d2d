"""The pseudo-terminal an emulated device is served on (``handshake emulate``), open to any
number of successive clients.

qbrobotics' host library sets ``TIOCEXCL`` on the port it opens. On a real USB adapter the
flag goes away with the last close; on a pty it stays as long as the pty exists, so for a
non-root user every later open fails with ``EBUSY``. The link therefore keeps its own slave
descriptor and watches the device node with inotify: when the last client has closed it, it
resets the port and then clears the flag (``TIOCNXCL``) so the next client can open the port,
as with the real device. A client's exclusivity holds while it has the port open. The
emulators sleep on ``watch`` so the clear follows the close within microseconds; an open in
that window still gets EBUSY (docs/hardware.md, "Reconnecting to an emulator").
"""

from __future__ import annotations

import ctypes
import ctypes.util
import fcntl
import os
import struct
import termios
import tty

_IN_OPEN, _IN_CLOSE_WRITE, _IN_CLOSE_NOWRITE = 0x20, 0x08, 0x10
_EVENT = struct.Struct("iIII")


class PtyLink:
    """A raw pty: ``master`` is the device's end, ``path`` the one clients open."""

    def __init__(self) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line discipline: the wire is binary
        self._raw = termios.tcgetattr(self._slave)
        self.path = os.ttyname(self._slave)
        self.clients = 0  # client descriptors open on ``path`` now
        self.opens = 0  # every open so far
        self.watch = _watch(self.path)  # an inotify fd to select on, or None

    @property
    def connected(self) -> bool:
        """True while a client has the port open."""
        return self.clients > 0

    def update(self) -> None:
        """Take the open/close events that arrived; after the last close, let the next
        client in (call it whenever ``watch`` is readable)."""
        if self.watch is None:
            return
        try:
            data = os.read(self.watch, 4096)
        except (BlockingIOError, InterruptedError):
            return
        for offset in range(0, len(data) - _EVENT.size + 1, _EVENT.size):
            _wd, mask, _cookie, length = _EVENT.unpack_from(data, offset)
            if length:  # events on a file carry no name; skip one defensively
                continue
            if mask & _IN_OPEN:
                self.clients += 1
                self.opens += 1
            if mask & (_IN_CLOSE_WRITE | _IN_CLOSE_NOWRITE):
                self.clients = max(0, self.clients - 1)
                if self.clients == 0:
                    self._let_next_in()

    def _let_next_in(self) -> None:
        # reset first, while the flag still keeps everyone out: done after the clear, it could
        # flush what a client that got in at once had already written (TCOFLUSH on the slave
        # empties the master's input) or undo its settings
        try:
            if termios.tcgetattr(self._slave) != self._raw:  # a client changed the settings
                termios.tcsetattr(self._slave, termios.TCSANOW, self._raw)
            termios.tcflush(self._slave, termios.TCIOFLUSH)  # the next one starts clean
        except (OSError, termios.error):
            pass
        try:
            fcntl.ioctl(self._slave, termios.TIOCNXCL)
        except OSError:
            pass

    def close(self) -> None:
        """Close every descriptor (idempotent)."""
        for fd in (self.master, self._slave, self.watch):
            if fd is not None and fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.master = self._slave = -1
        self.watch = None


def _watch(path: str) -> int | None:
    """An inotify descriptor reporting opens and closes of ``path`` (None off Linux)."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name, use_errno=True)
        fd = libc.inotify_init1(os.O_NONBLOCK | os.O_CLOEXEC)
    except (OSError, AttributeError):
        return None
    if fd < 0:
        return None
    mask = _IN_OPEN | _IN_CLOSE_WRITE | _IN_CLOSE_NOWRITE
    if libc.inotify_add_watch(fd, os.fsencode(path), mask) < 0:
        os.close(fd)
        return None
    return fd
