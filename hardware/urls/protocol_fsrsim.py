"""pyserial handler for ``fsrsim://NAME?rate=100&channels=3``: an emulated sensor board in process.

``NAME`` is a rig in ``hardware.sim.registry``: the board samples its ``sensors`` physics on its
clock. Without a name (``fsrsim://?counts=0,0,0``) the board reads constant counts on a real
clock. ``drift_ppm`` makes the board's clock run fast (or slow), ``usb_delay_ms`` holds each
frame back by a random delay up to that long (``seed`` seeds it): a board whose clock is not
the host's. Opening the port resets the board (banner first), as the Uno's DTR reset does. A read
returns every byte the board has sent by ``clock.now()``; on a virtual clock it never blocks,
on a real one it waits for the next frame up to the port's timeout.
"""

from __future__ import annotations

from serial.serialutil import PortNotOpenError, SerialException

from hardware.clock import MonotonicClock
from hardware.fsr.emulator import ConstantCounts, FsrBoardEmulator
from hardware.sim import registry
from hardware.urls.common import InProcessPort, split_url

_USAGE = ("expected fsrsim://[NAME][?rate=HZ&channels=3|4&counts=A0,A1,A2[,A3]"
          "&drift_ppm=PPM&usb_delay_ms=MS&seed=N]")


class Serial(InProcessPort):
    """The port side of an ``FsrBoardEmulator``."""

    def open(self) -> None:
        """Find the rig, reset the board (it sends its banner)."""
        self.board = self._board_from_url(self._check_can_open())
        self.board.reset()
        self.is_open = True

    def _board_from_url(self, url: str) -> FsrBoardEmulator:
        name, options = split_url(url, "fsrsim", ("rate", "channels", "counts", "drift_ppm",
                                                  "usb_delay_ms", "seed"), _USAGE)
        try:
            rate = float(options.get("rate", 100))
            counts = tuple(int(c) for c in options.get("counts", "0,0,0").split(","))
            channels = int(options.get("channels", len(counts)))
            drift_ppm = float(options.get("drift_ppm", 0))
            usb_delay_s = float(options.get("usb_delay_ms", 0)) / 1e3
            seed = int(options.get("seed", 0))
        except ValueError as exc:
            raise SerialException(f"{_USAGE}: {exc}") from None
        if name:
            rig = registry.lookup(name)
            physics = rig.sensors if rig.sensors is not None else ConstantCounts(counts)
            clock = rig.clock
        else:
            physics, clock = ConstantCounts(counts), MonotonicClock()
        try:
            # a board with a clock of its own also spends its UART's time on each frame; the
            # simulated rig's (on the host's clock) sends at once, so dry runs stay as they were
            own_clock = drift_ppm != 0.0 or usb_delay_s > 0.0
            return FsrBoardEmulator(physics, clock, rate, channels, drift_ppm=drift_ppm,
                                    usb_delay_s=usb_delay_s, seed=seed,
                                    wire_baud=round(self.baudrate) if own_clock else 0)
        except ValueError as exc:
            raise SerialException(f"{_USAGE}: {exc}") from None

    def close(self) -> None:
        """Close the port (the board keeps nothing)."""
        self.is_open = False

    @property
    def wire_time(self) -> bool:
        """Whether a frame's bytes take their UART time to arrive (the driver then takes it
        off the arrival time); a real port's always do."""
        return self.is_open and self.board.wire_baud > 0

    @property
    def in_waiting(self) -> int:
        """Bytes the board has sent by now."""
        if not self.is_open:
            raise PortNotOpenError()
        return self.board.in_waiting()

    def read(self, size: int = 1) -> bytes:
        """What the board has sent by now; on a real clock wait for more up to the timeout."""
        if not self.is_open:
            raise PortNotOpenError()
        board = self.board
        clock = board.clock
        data = board.read(size)
        if len(data) >= size or self.timeout == 0 or clock.is_virtual:
            return data
        end = None if self.timeout is None else clock.now() + self.timeout
        while len(data) < size and self.is_open:
            now = clock.now()
            if end is not None and now >= end:
                break
            due = board.next_frame_time()
            wake = end if due is None else due if end is None else min(due, end)
            # a reply to a write from another thread must not wait for the next frame
            wake = now + 0.005 if wake is None else min(wake, now + 0.005)
            clock.sleep_until(max(wake, now))
            data += board.read(size - len(data))
        return data

    def _deliver(self, data: bytes) -> int:
        """Commands to the board, answered at once."""
        self.board.write(data)
        return len(data)

    def reset_input_buffer(self) -> None:
        """Drop what the board has sent so far."""
        if not self.is_open:
            raise PortNotOpenError()
        self.board.discard_output()

    def reset_output_buffer(self) -> None:
        """Nothing is ever waiting to go out."""

    @property
    def out_waiting(self) -> int:
        """Always 0: writes are delivered at once."""
        return 0
