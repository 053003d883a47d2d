"""pyserial URL handler ``fault://NAME``: the port of the URL in ``hardware.sim.faults``' plan
NAME, broken on command (see that module). The production drivers open it like any port, so
a fault test exercises the same code paths as a pulled cable or a hung device.
"""

from __future__ import annotations

import threading
import urllib.parse

import serial
from serial.serialutil import PortNotOpenError, SerialException

from hardware.sim import faults
from hardware.urls.common import InProcessPort

# What pyserial raises on Linux when a USB serial adapter is unplugged under an open port.
_GONE = "device reports readiness to read but returned no data (device disconnected?)"


class Serial(InProcessPort):
    """A port that forwards to the plan's inner URL and misbehaves as the plan says."""

    def open(self) -> None:
        """Open the inner port, unless the plan says the cable is out."""
        url = self._check_can_open()
        name = urllib.parse.urlsplit(url).netloc
        try:
            self.plan = faults.lookup(name)
        except KeyError as exc:
            raise SerialException(str(exc)) from None
        self.plan.tick()
        if self.plan.vanished:
            raise SerialException(f"could not open port {url}: [Errno 2] No such file "
                                  "or directory")
        self.inner = serial.serial_for_url(self.plan.inner_url, timeout=self.timeout,
                                           write_timeout=self.write_timeout,
                                           baudrate=self.baudrate)
        self.plan.opens += 1
        self._dead = False  # a port that saw the cable go stays dead, as a real fd does
        self._wait = threading.Event()
        self.is_open = True

    def close(self) -> None:
        """Close the inner port."""
        if self.is_open:
            self.is_open = False
            self._close_guardian_pipe()
            self._wait.set()
            try:
                self.inner.close()
            except (SerialException, OSError):
                pass

    def from_url(self, url: str) -> str:
        """Check the scheme (pyserial calls this through ``serial_for_url``)."""
        if not url.startswith("fault://"):
            raise SerialException(f"expected fault://NAME, got {url!r}")
        return url

    def _reconfigure_port(self) -> None:
        """Pass a changed timeout on (the drivers change it while connecting)."""
        inner = getattr(self, "inner", None)
        if inner is not None and inner.is_open:
            inner.timeout = self.timeout

    def _check(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        self.plan.tick()
        if self.plan.vanished:
            self._dead = True
        if self._dead:
            raise SerialException(_GONE)

    @property
    def wire_time(self) -> bool:
        """The inner port's (a drill changes nothing about the wire the driver expects)."""
        return bool(getattr(self.inner, "wire_time", True))

    @property
    def in_waiting(self) -> int:
        """Bytes ready (none while the device is silent)."""
        self._check()
        if self.plan.silent:
            return 0
        return self.inner.in_waiting

    def read(self, size: int = 1) -> bytes:
        """What the inner port gives, swallowed or bit-flipped as the plan says."""
        self._check()
        plan = self.plan
        if plan.silent:
            if self.inner.in_waiting:
                self.inner.read(self.inner.in_waiting)  # the device's output is lost
            if plan.block and self.timeout:
                self._wait.wait(self.timeout)  # a real read waits its timeout out
                self._check()
            return b""
        return plan.mangle(self.inner.read(size))

    def _deliver(self, data: bytes) -> int:
        """Forward ``data`` (kept in the tap first, so a failed write is seen too)."""
        plan = self.plan
        plan.tick()
        if plan.vanished or self._dead:
            plan.record(data, delivered=False)
            self._dead = True
            raise SerialException("write failed: [Errno 5] Input/output error")
        plan.record(data, delivered=True)
        written = self.inner.write(data)
        return len(data) if written is None else written

    def reset_input_buffer(self) -> None:
        """Drop what is waiting."""
        self._check()
        self.inner.reset_input_buffer()

    def reset_output_buffer(self) -> None:
        """Nothing to drop on the way out beyond the inner port's."""
        self._check()
        self.inner.reset_output_buffer()

    @property
    def out_waiting(self) -> int:
        """The inner port's."""
        return self.inner.out_waiting
