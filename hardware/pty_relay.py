"""``handshake emulate qb-hand --link PATH``: every open of PATH reaches a pty that nobody has
opened yet, so a client that closes and opens again at once is never refused by the exclusive
flag it left on the last one (a pty keeps that flag after its last close, see
:mod:`hardware.pty_link`).

PATH is a symlink to a spare pty. When a client opens it, the spare becomes that client's
"door", a new spare is made and PATH is pointed at it (atomically) before the emulator answers
anything, and the door is dropped when its client closes it. While someone holds the emulator
exclusively (``TIOCEXCL``, through a door or the printed pty), a new door is hung up at once:
a USB adapter would refuse that open with ``EBUSY``; here the client's first read or write
fails instead. One inotify descriptor watches every door, so a close is always seen before
an open that followed it.
"""

from __future__ import annotations

import fcntl
import os
import struct
import tty
from collections.abc import Callable
from dataclasses import dataclass

from hardware.pty_link import (
    _EVENT,
    _IN_CLOSE_NOWRITE,
    _IN_CLOSE_WRITE,
    _IN_OPEN,
    TIOCGEXCL,
    inotify_add,
    inotify_fd,
    make_link,
    point_link,
    remove_link,
)


@dataclass
class Door:
    """One pty handed to one client: the master is the device's end."""

    master: int
    slave: int  # the emulator's own descriptor: keeps the tty and lets it read the flag
    path: str
    wd: int
    clients: int = 0

    def exclusive(self) -> bool:
        """A client has it open and has set ``TIOCEXCL``."""
        if self.clients <= 0:
            return False
        try:
            return bool(struct.unpack("i", fcntl.ioctl(self.slave, TIOCGEXCL, b"\0" * 4))[0])
        except OSError:
            return False

    def close(self) -> None:
        """Hang up the client (if any) and free the pty."""
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


class PtyRelay:
    """The doors behind ``link`` (see the module docstring). ``held_elsewhere()`` says whether
    another way in (the printed pty) is held exclusively; ``log`` gets one line per hang-up."""

    def __init__(self, link: str, mode: int | None = None,
                 held_elsewhere: Callable[[], bool] = lambda: False,
                 log: Callable[[str], None] | None = None) -> None:
        self.mode = mode
        self.held_elsewhere = held_elsewhere
        self.log = log
        self.refused = 0  # doors hung up because the emulator was held exclusively
        watch = inotify_fd()
        if watch is None:
            raise ValueError(f"--link {link}: needs inotify (Linux)")
        self.watch = watch
        self.doors: dict[int, Door] = {}  # by watch descriptor
        self.link: str | None = None
        self.spare = self._new_door()
        try:
            self.link = make_link(link, self.spare.path)
        except BaseException:
            self.close()
            raise

    def _new_door(self) -> Door:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line discipline: the wire is binary
        path = os.ttyname(slave)
        if self.mode is not None:
            os.chmod(path, self.mode)
        door = Door(master, slave, path, inotify_add(self.watch, path))
        self.doors[door.wd] = door
        return door

    def masters(self) -> list[int]:
        """The device ends of the doors a client holds now."""
        return [d.master for d in self.doors.values() if d is not self.spare and d.clients]

    def held_exclusively(self) -> bool:
        """A client holds one of the doors with ``TIOCEXCL`` set."""
        return any(d.exclusive() for d in self.doors.values() if d is not self.spare)

    def update(self) -> bool:
        """Take the open/close events that arrived (call it whenever ``watch`` is readable);
        True when a door was opened or dropped (descriptors from before are stale)."""
        try:
            data = os.read(self.watch, 4096)
        except (BlockingIOError, InterruptedError):
            return False
        changed = False
        for offset in range(0, len(data) - _EVENT.size + 1, _EVENT.size):
            wd, mask, _cookie, length = _EVENT.unpack_from(data, offset)
            door = self.doors.get(wd)
            if door is None or length:
                continue  # a door already dropped, or an event that names a file
            if mask & _IN_OPEN:
                door.clients += 1
                if door is self.spare:
                    self._open_spare(door)
                    changed = True
            if mask & (_IN_CLOSE_WRITE | _IN_CLOSE_NOWRITE):
                door.clients = max(0, door.clients - 1)
                if door.clients == 0 and door is not self.spare:
                    self._drop(door)
                    changed = True
        return changed

    def _open_spare(self, door: Door) -> None:
        """The spare was opened: a new spare for the next client, and this one kept, or hung
        up if somebody else holds the emulator exclusively."""
        busy = self.held_exclusively() or self.held_elsewhere()
        self.spare = self._new_door()
        if self.link is not None:
            point_link(self.link, self.spare.path)
        if busy:
            self.refused += 1
            if self.log is not None:
                self.log(f"{door.path} was opened through {self.link} while another client "
                         "held the emulator exclusively: hung up (a USB adapter refuses such "
                         "an open with EBUSY)")
            self._drop(door)

    def _drop(self, door: Door) -> None:
        del self.doors[door.wd]
        door.close()  # removing the watch is the kernel's job once the pty is gone

    def close(self) -> None:
        """Remove the symlink, hang up every door (idempotent)."""
        if self.link is not None:
            remove_link(self.link, self.spare.path)
            self.link = None
        for door in list(self.doors.values()):
            door.close()
        self.doors.clear()
        if self.watch >= 0:
            os.close(self.watch)
            self.watch = -1
