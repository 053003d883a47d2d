"""One run per rig: the hand's and the board's ports are opened exclusively.

Two locks, because each keeps out a different program:

- ``flock`` (pyserial's ``exclusive=True``, taken before pyserial changes any setting of the
  port): another ``handshake`` process, root included, cannot take the port while this one,
  or a child that inherited the descriptor (the guardian), holds it. The kernel drops it when
  the last holder dies. ``/proc/locks`` names the holder's pid for the refusal.
- ``TIOCEXCL``, as qbrobotics' qbAPI sets it: any later ``open`` of the tty by a process
  without CAP_SYS_ADMIN (a serial monitor, a qbrobotics tool) fails with EBUSY. The flag goes
  with the tty at its last close; an emulated port (``hardware.pty_link``) clears it itself.

Only device paths get them: a URL (``qbsim://``, ``fault://``) is served in-process.
"""

from __future__ import annotations

import errno
import fcntl
import os
import termios
from pathlib import Path
from typing import Any

from hardware.base import DeviceError

_BUSY_ERRNOS = frozenset({errno.EAGAIN, errno.EWOULDBLOCK, errno.EBUSY})


class PortBusyError(DeviceError):
    """The port is held by another run (or another program that holds it exclusively)."""


def is_device_path(url: str) -> bool:
    """True for ``/dev/ttyUSB0`` and the like; False for a pyserial URL (``scheme://``)."""
    return "://" not in url


def open_options(url: str) -> dict[str, Any]:
    """Extra ``serial_for_url`` arguments: ``exclusive=True`` for a device path."""
    return {"exclusive": True} if is_device_path(url) else {}


def forbid_other_opens(ser: Any) -> None:
    """Set ``TIOCEXCL`` on an open port (a no-op on what is not a tty)."""
    try:
        fcntl.ioctl(ser.fileno(), termios.TIOCEXCL)
    except (AttributeError, OSError, ValueError):
        pass


def holder(path: str) -> int | None:
    """The pid holding an ``flock`` on ``path`` (from ``/proc/locks``), or None."""
    try:
        st = os.stat(path)
        text = Path("/proc/locks").read_text()
    except OSError:
        return None
    key = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    for line in text.splitlines():
        fields = line.split()
        if len(fields) > 5 and fields[1] == "FLOCK" and fields[5] == key:
            try:
                return int(fields[4])
            except ValueError:
                return None
    return None


def _command(pid: int) -> str:
    try:
        raw = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return ""
    words = [w.decode(errors="replace") for w in raw.split(b"\0") if w]
    if len(words) > 2 and words[1:3] == ["-m", "orchestrator"]:
        words = ["handshake", *words[3:]]
    elif words and "python" in Path(words[0]).name:
        words = words[1:]
    return " ".join(words)[:240]


def busy_error(device: str, url: str, exc: BaseException) -> PortBusyError | None:
    """The refusal for a port another run holds (one line, naming its pid), or None when
    ``exc`` is not that."""
    if getattr(exc, "errno", None) not in _BUSY_ERRNOS or not is_device_path(url):
        return None
    pid = holder(url)
    if pid is None:
        if getattr(exc, "errno", None) == errno.EBUSY:
            return None  # TIOCEXCL of another program: base.BUSY says what to do
        who = "another run holds the port"
    else:
        cmd = _command(pid)
        who = f"the port is in use by pid {pid}" + (f" ({cmd})" if cmd else "")
    return PortBusyError(device, url, f"refused: {who}; one rig, one run: end that run "
                         "first (x in its terminal), then start this one")
