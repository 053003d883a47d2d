"""pyserial handler for ``loadcellsim://WORLD?rate=80&noise_mn=4.4&seed=0&drift_ppm=0``.

``WORLD`` names a dry run's simulated world (``orchestrator.api.emulation.simulated_world``):
the board converts its ``true_F_h(t)`` on its clock. Without a name
(``loadcellsim://?force_n=2.5``) the board reads a constant force on the wall clock.
``amplifier=0`` is a board whose HX711 is unplugged. Opening the port resets the board (banner
first), as the Uno's DTR reset does. A read returns the bytes sent by ``clock.now()``; on a
virtual clock it never blocks, on a real one it waits for the next frame up to the port's
timeout.
"""

from __future__ import annotations

import urllib.parse
from typing import TYPE_CHECKING

from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from handshake_loadcell_board.emulator import LoadCellEmulator
from handshake_loadcell_board.wall_clock import WallClock
from orchestrator.api.emulation import simulated_world

if TYPE_CHECKING:
    from typing_extensions import Buffer

USAGE = ("expected loadcellsim://[WORLD][?rate=10|80&noise_mn=MN&seed=N&drift_ppm=PPM"
         "&force_n=N&amplifier=0|1]")
OPTIONS = ("rate", "noise_mn", "seed", "drift_ppm", "force_n", "amplifier")


def board_from_url(url: str) -> LoadCellEmulator:
    """The emulated board a ``loadcellsim://`` URL describes; ``SerialException`` saying the
    URL's shape for a wrong one, since a typo in a port should stop the run."""
    parts = urllib.parse.urlsplit(url)
    if parts.scheme != "loadcellsim":
        raise SerialException(f"{USAGE}: not starting with loadcellsim:// ({url!r})")
    options = {k: v[-1] for k, v in urllib.parse.parse_qs(parts.query).items()}
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise SerialException(f"{USAGE}: unknown option(s) {', '.join(unknown)} in {url!r}")
    try:
        rate = int(options.get("rate", 80))
        noise = float(options["noise_mn"]) if "noise_mn" in options else None
        seed = int(options.get("seed", 0))
        drift = float(options.get("drift_ppm", 0))
        force = float(options.get("force_n", 0))
        amplifier = options.get("amplifier", "1") != "0"
    except ValueError as exc:
        raise SerialException(f"{USAGE}: {exc}") from None
    name = (parts.netloc + parts.path).strip("/")
    if name:
        try:
            world = simulated_world(name)
        except LookupError as exc:
            raise SerialException(f"loadcellsim://{name}: {exc}") from None
        clock, force_n = world.clock, world.true_F_h
    else:
        clock = WallClock()

        def force_n(t: float) -> float:
            return force
    try:
        return LoadCellEmulator(force_n, clock, rate, noise_mn=noise, seed=seed,
                                drift_ppm=drift, amplifier=amplifier)
    except ValueError as exc:
        raise SerialException(f"{USAGE}: {exc}") from None


class Serial(SerialBase):
    """The port side of a ``LoadCellEmulator``: no wire, modem lines of a plugged-in board."""

    board: LoadCellEmulator

    def open(self) -> None:
        """Build the board from the URL and reset it (it sends its banner)."""
        if self.is_open:
            raise SerialException("Port is already open.")
        if self.port is None:
            raise SerialException("Port must be configured before it can be used.")
        self.board = board_from_url(self.port)
        self.is_open = True

    def close(self) -> None:
        """Close the port (the board keeps nothing)."""
        self.is_open = False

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
            # wake for the next frame, or within 5 ms for a reply to another thread's write
            wake = min(board.next_frame_time(), now + 0.005)
            clock.sleep_until(wake if end is None else min(wake, end))
            data += board.read(size - len(data))
        return data

    def write(self, data: Buffer) -> int:
        """Host bytes to the board, answered at once."""
        if not self.is_open:
            raise PortNotOpenError()
        raw = bytes(data)
        self.board.write(raw)
        return len(raw)

    def reset_input_buffer(self) -> None:
        """Drop what the board has sent so far."""
        if not self.is_open:
            raise PortNotOpenError()
        self.board.discard_output()

    def reset_output_buffer(self) -> None:
        """Nothing ever waits to go out."""

    @property
    def out_waiting(self) -> int:
        """Always 0: writes are delivered at once."""
        return 0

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
