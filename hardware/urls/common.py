"""What the in-process ports share: their URL's name and options, and a pyserial port base
whose modem lines are those of a plugged-in USB serial device."""

from __future__ import annotations

import os
import threading
import urllib.parse
from collections.abc import Iterable
from typing import TYPE_CHECKING

from serial.serialutil import PortNotOpenError, SerialBase, SerialException

if TYPE_CHECKING:
    from typing_extensions import Buffer


def split_url(
    url: str, scheme: str, allowed: Iterable[str], usage: str
) -> tuple[str, dict[str, str]]:
    """``(NAME, options)`` of ``scheme://NAME?key=value&...``; the last value of a key wins.

    A wrong scheme or an option not in ``allowed`` is a ``SerialException`` that starts with
    ``usage``, since a typo in a port URL should stop the run, not be ignored.
    """
    parts = urllib.parse.urlsplit(url)
    if parts.scheme != scheme:
        raise SerialException(f"{usage}: not starting with {scheme}:// ({url!r})")
    query = urllib.parse.parse_qs(parts.query, keep_blank_values=True)
    options = {key: values[-1] for key, values in query.items()}
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise SerialException(f"{usage}: unknown option(s) {', '.join(unknown)} in {url!r}")
    return (parts.netloc + parts.path).strip("/"), options


class InProcessPort(SerialBase):
    """A pyserial port with no wire: fixed modem lines, nothing to reconfigure."""

    def _check_can_open(self) -> str:
        """pyserial's own preconditions for ``open()``; the URL to open."""
        if self.is_open:
            raise SerialException("Port is already open.")
        url = self.port
        if url is None:
            raise SerialException("Port must be configured before it can be used.")
        return url

    def write(self, data: Buffer) -> int:
        """Send ``data``; the subclass says to whom."""
        if not self.is_open:
            raise PortNotOpenError()
        return self._deliver(bytes(data))

    def _deliver(self, data: bytes) -> int:
        raise NotImplementedError

    def guardian_fd(self) -> int:
        """The write end of a pipe whose bytes reach this port's device as if written here:
        the guardian process (``hardware.guardian``) writes real bytes to an in-process device
        through it. The pipe lives until the port closes."""
        r, w = os.pipe()
        self._guardian_w: int | None = w
        threading.Thread(target=self._pump_guardian, args=(r,), name="guardian-pipe",
                         daemon=True).start()
        return w

    def _pump_guardian(self, fd: int) -> None:
        try:
            while data := os.read(fd, 4096):  # EOF once the port and the guardian let go
                if self.is_open:
                    self._deliver(data)
        finally:
            os.close(fd)

    def _close_guardian_pipe(self) -> None:
        w = getattr(self, "_guardian_w", None)
        self._guardian_w = None
        if w is not None:
            os.close(w)

    def _reconfigure_port(self) -> None:
        """Baud rate and framing mean nothing in process."""

    def _update_break_state(self) -> None:
        pass

    def _update_rts_state(self) -> None:
        pass

    def _update_dtr_state(self) -> None:
        pass

    @property
    def cts(self) -> bool:
        """Always asserted."""
        return True

    @property
    def dsr(self) -> bool:
        """Always asserted."""
        return True

    @property
    def ri(self) -> bool:
        """Never ringing."""
        return False

    @property
    def cd(self) -> bool:
        """Always asserted."""
        return True
