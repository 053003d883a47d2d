"""The pseudo-terminal an emulated device is served on (``handshake emulate``), open to any
number of successive clients, optionally reachable through a symlink (``--link``) and opened
up to other users (``--mode``).

qbrobotics' host library sets ``TIOCEXCL`` on the port it opens. On a real USB adapter the
flag goes with the tty at the last close; a pty's slave tty lives as long as its master, and
the flag with it, so for a non-root user every later open would fail with ``EBUSY``. The link
therefore keeps a slave descriptor of its own, the only way for an unprivileged emulator to
clear the flag (``TIOCNXCL``; opening the slave again is refused while it is set), and watches
the device node with inotify: when the last client has closed, it drops the bytes that client
left unread and clears the flag. It never touches the port's settings: a client that got in
at once (root ignores the flag) keeps the ones it set, and the next client finds those the
last one left, as on a USB adapter. A client's exclusivity holds while it has the port open.
The emulators sleep on ``watch``; an unprivileged open in the microseconds between a close and
the clear still gets EBUSY, which the hand's ``--link`` avoids by giving each client a fresh
pty (:mod:`hardware.pty_relay`; docs/hardware.md, "Reconnecting to an emulator").
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import fcntl
import os
import struct
import termios
import tty
from pathlib import Path

_IN_OPEN, _IN_CLOSE_WRITE, _IN_CLOSE_NOWRITE = 0x20, 0x08, 0x10
TIOCGEXCL = getattr(termios, "TIOCGEXCL", 0x80045440)  # Linux 3.8+: is the flag set?
_EVENT = struct.Struct("iIII")


class PtyLink:
    """A raw pty: ``master`` is the device's end, ``path`` the one clients open."""

    def __init__(self, link: str | None = None, mode: int | None = None) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line discipline: the wire is binary
        self.path = os.ttyname(self._slave)
        self.clients = 0  # client descriptors open on ``path`` now
        self.opens = 0  # every open so far
        self.watch: int | None = None
        self.link: str | None = None  # the symlink made for ``link``, removed by close()
        try:
            if mode is not None:
                os.chmod(self.path, mode)  # devpts makes it 0620 for its owner
            if link is not None:
                self.link = make_link(link, self.path)
        except BaseException:
            self.close()
            raise
        self.watch = _watch(self.path)  # an inotify fd to select on, or None

    @property
    def connected(self) -> bool:
        """True while a client has the port open."""
        return self.clients > 0

    def held_exclusively(self) -> bool:
        """A client has the port open with ``TIOCEXCL`` set."""
        if not self.connected:
            return False
        try:
            return bool(struct.unpack("i", fcntl.ioctl(self._slave, TIOCGEXCL, b"\0" * 4))[0])
        except OSError:
            return False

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
        # Replies the last client left unread would greet the next one; a USB adapter drops
        # them with the tty. Only the input side: the output side holds what a client that
        # got in at once has already written. The settings stay as they are: a root client
        # that reopened at once has set its own by now (resetting them made qbAPI's reads
        # block forever), and a USB adapter keeps them from one open to the next.
        try:
            termios.tcflush(self._slave, termios.TCIFLUSH)
        except (OSError, termios.error):
            pass
        try:
            fcntl.ioctl(self._slave, termios.TIOCNXCL)
        except OSError:
            pass

    def close(self) -> None:
        """Remove the symlink and close every descriptor (idempotent)."""
        if self.link is not None:
            remove_link(self.link, self.path)
            self.link = None
        for fd in (self.master, self._slave, self.watch):
            if fd is not None and fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.master = self._slave = -1
        self.watch = None


def _libc() -> ctypes.CDLL | None:
    try:
        return ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    except OSError:
        return None


def inotify_fd() -> int | None:
    """A non-blocking inotify descriptor, or None (off Linux)."""
    libc = _libc()
    try:
        fd = libc.inotify_init1(os.O_NONBLOCK | os.O_CLOEXEC) if libc is not None else -1
    except AttributeError:
        return None
    return fd if fd >= 0 else None


def inotify_add(fd: int, path: str) -> int:
    """Watch ``path`` for opens and closes on ``fd``: the watch descriptor (OSError if not)."""
    libc = _libc()
    mask = _IN_OPEN | _IN_CLOSE_WRITE | _IN_CLOSE_NOWRITE
    wd = libc.inotify_add_watch(fd, os.fsencode(path), mask) if libc is not None else -1
    if wd < 0:
        raise OSError(ctypes.get_errno(), f"cannot watch {path}")
    return int(wd)


def _watch(path: str) -> int | None:
    """An inotify descriptor reporting opens and closes of ``path`` (None off Linux)."""
    fd = inotify_fd()
    if fd is None:
        return None
    try:
        inotify_add(fd, path)
    except OSError:
        os.close(fd)
        return None
    return fd


def make_link(link: str, target: str) -> str:
    """Point the symlink ``link`` at ``target`` (replacing a stale one left by an emulator that
    died); ValueError, saying why, when ``link`` is something else."""
    path = Path(link)
    if path.is_symlink():
        old = os.readlink(path)
        if not old.startswith("/dev/pts/") or (Path(old).exists() and old != target):
            raise ValueError(f"--link {link}: already a symlink to {old}; remove it or "
                             "choose another path")
    elif path.exists():
        raise ValueError(f"--link {link}: exists and is not a symlink; choose another path")
    if not path.parent.is_dir():
        raise ValueError(f"--link {link}: no directory {path.parent}")
    try:
        point_link(str(path), target)
    except OSError as exc:
        hint = (f" (making a name in {path.parent} needs write access there: for /dev, run "
                "the emulator with sudo)" if exc.errno in (errno.EACCES, errno.EPERM) else "")
        raise ValueError(f"--link {link}: {exc.strerror or exc}{hint}") from None
    return str(path)


def point_link(link: str, target: str) -> None:
    """Make (or turn) the symlink ``link`` to ``target`` in one step: a client opening it
    never finds the name missing."""
    path = Path(link)
    temporary = path.with_name(f".{path.name}.{os.getpid()}")
    os.symlink(target, temporary)
    try:
        os.replace(temporary, path)
    except OSError:
        os.unlink(temporary)
        raise


def remove_link(link: str, target: str) -> None:
    """Remove ``link`` if it still points at ``target`` (a later emulator may own it now)."""
    try:
        if os.readlink(link) == target:
            os.unlink(link)
    except OSError:
        pass
