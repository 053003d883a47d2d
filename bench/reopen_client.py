"""A client that opens an emulator's port as qbrobotics' qbAPI v6.1.0 ``openRS485`` does, pings,
closes and opens again at once, N times; it prints one JSON line of what happened.

    python bench/reopen_client.py PORT N [--pause-ms MS]

Each open is qbAPI's: ``O_NONBLOCK``, ``TIOCEXCL``, back to blocking, raw at 2 Mbaud with
``VMIN = VTIME = 0`` (so a read that finds nothing returns at once). A settings check follows
each open and each ping: the port must hold what this client set, never the settings of
somebody else's reset (a reset to blocking reads made qbAPI's ``read()`` wait forever). There
is no retry: an open refused with ``EBUSY`` counts as ``busy`` and the next iteration opens
again at once. ``found_as_left`` counts the opens that found the settings the last close left
(as a USB adapter keeps them). Last, a plain open 50 ms after the last close checks them once
the emulator has surely seen that close. Run by tests/test_pty_reconnect.py and
bench/pty_reopen.py, also as an unprivileged user.
"""

from __future__ import annotations

import argparse
import errno
import fcntl
import json
import os
import select
import termios
import time

PING = bytes.fromhex("3A3A01020000")


def qbapi_open(path: str) -> tuple[int, list]:
    """Open ``path`` as ``openRS485`` does: (descriptor, the settings found before setting
    its own); OSError as raised."""
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        fcntl.ioctl(fd, termios.TIOCEXCL)
        fcntl.fcntl(fd, fcntl.F_SETFL, 0)  # blocking, as qbAPI sets it
        found = termios.tcgetattr(fd)
        attrs = termios.tcgetattr(fd)
        attrs[0] = attrs[1] = attrs[3] = 0  # cfmakeraw: no input, output or local processing
        attrs[2] = (attrs[2] & ~(termios.CSIZE | termios.PARENB)) | termios.CS8
        attrs[4] = attrs[5] = termios.B2000000
        attrs[6][termios.VMIN] = attrs[6][termios.VTIME] = 0
        termios.tcsetattr(fd, termios.TCSANOW, attrs)
    except BaseException:
        os.close(fd)
        raise
    return fd, found


def ping(fd: int, timeout_s: float = 2.0) -> bytes:
    """Send the ping, read its six-byte reply (select, then qbAPI's non-waiting reads)."""
    os.write(fd, PING)
    got, end = b"", time.monotonic() + timeout_s
    while len(got) < len(PING):
        left = end - time.monotonic()
        if left <= 0 or not select.select([fd], [], [], left)[0]:
            break
        got += os.read(fd, 64)  # VMIN = VTIME = 0: returns what is there
    return got


def run(path: str, n: int, pause_s: float = 0.0) -> dict[str, object]:
    """Open, check, ping, check, close; ``n`` times with ``pause_s`` between close and open."""
    busy = answered = kept = found_as_left = 0
    settings: list | None = None  # what this client set, as tcgetattr reads it back
    errors: list[str] = []
    for _ in range(n):
        try:
            fd, found = qbapi_open(path)
        except OSError as exc:
            if exc.errno != errno.EBUSY:
                errors.append(str(exc))
            busy += 1
            time.sleep(pause_s)
            continue
        try:
            now = termios.tcgetattr(fd)
            found_as_left += found == settings  # as the last close left them (not the first)
            settings = settings or now
            answer = ping(fd)
            untouched = now == settings and termios.tcgetattr(fd) == settings
            answered += answer == PING
            kept += untouched
        finally:
            os.close(fd)
        time.sleep(pause_s)  # 0: straight back to the top, as a reconnecting tool does
    time.sleep(0.05)  # the emulator has seen the last close by now
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        final_kept = settings is not None and termios.tcgetattr(fd) == settings
    finally:
        os.close(fd)
    return {"tries": n, "busy": busy, "opened": n - busy, "answered": answered,
            "settings_untouched": kept, "found_as_left": found_as_left,
            "final_settings_untouched": final_kept, "uid": os.geteuid(), "errors": errors[:3]}


def main() -> None:
    """Command line: see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("port")
    parser.add_argument("n", type=int)
    parser.add_argument("--pause-ms", type=float, default=0.0)
    args = parser.parse_args()
    print(json.dumps(run(args.port, args.n, args.pause_ms / 1000)), flush=True)


if __name__ == "__main__":
    main()
