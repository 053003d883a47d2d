"""An emulated load-cell board that sends the same bytes as firmware/loadcell_board.

``LoadCellEmulator`` is the board's behaviour on a clock: a banner at reset, one sample frame
each time the HX711 has a conversion ready (10 or 80 a second, on absolute deadlines; board
time is clock time since the reset, optionally drifting), the banner again on ``V``. The force
it converts comes from a function of time (the simulated world's ``true_F_h`` in a dry run),
plus the amplifier's noise, rounded to whole millinewtons as the sketch does. Reached in
process through ``loadcellsim://WORLD`` (``handshake_loadcell_board.urls``) and in a process of
its own on a pty (``python -m handshake_loadcell_board.emulate``).
"""

from __future__ import annotations

import random
import threading
from collections.abc import Callable

from handshake_loadcell_board import codec
from orchestrator.api import Clock

FIRMWARE_VERSION = "1.0.0"  # keep in step with FW_VERSION in loadcell_board.ino
RATES_HZ = (10, 80)  # the HX711's RATE pin: low 10, high 80 samples a second
GAIN = 128  # channel A, the gain a load-cell bridge uses
# The noise of an HX711 at gain 128 on a 50 kg, 2 mV/V cell excited at 5 V (one count is
# ~0.1 mN): about 90 nV rms at 80 Hz and 50 nV at 10 Hz, i.e. ~4.4 and ~2.5 mN rms.
NOISE_MN = {80: 4.4, 10: 2.5}
FAULT_PERIOD_US = 1_000_000


class LoadCellEmulator:
    """The board on ``clock``: ``reset()`` when the port opens (the Uno resets on DTR),
    ``write()`` host bytes, ``read()`` whatever the board has sent by ``clock.now()``.

    ``force_n(t)`` is the force on the cell at clock time ``t``; ``noise_mn`` the amplifier's
    rms noise (its datasheet figure for the rate when None), from a generator seeded with
    ``seed``. ``drift_ppm`` makes the board's ``micros()`` run fast (negative: slow).
    ``amplifier=False`` is a board whose HX711 is unplugged: it sends a fault frame a second.
    A reader more than ``max_backlog_s`` behind loses the older samples (still numbered, so
    the driver counts them as dropped), as a full serial buffer would. Thread-safe.
    """

    def __init__(self, force_n: Callable[[float], float], clock: Clock, rate_hz: int = 80,
                 *, noise_mn: float | None = None, seed: int = 0, drift_ppm: float = 0.0,
                 amplifier: bool = True, max_backlog_s: float = 1.0) -> None:
        if rate_hz not in RATES_HZ:
            raise ValueError(f"the HX711 samples at 10 or 80 Hz, not {rate_hz}")
        if not -10_000.0 <= drift_ppm <= 10_000.0:
            raise ValueError(f"drift must be within +-10000 ppm, not {drift_ppm}")
        self.force_n = force_n
        self.clock = clock
        self.rate_hz = rate_hz
        self.noise_mn = NOISE_MN[rate_hz] if noise_mn is None else float(noise_mn)
        if self.noise_mn < 0:
            raise ValueError(f"noise must be >= 0 mN, not {noise_mn}")
        self.rate = 1.0 + drift_ppm * 1e-6  # board seconds per clock second
        self.amplifier = amplifier
        self.max_backlog_us = int(max_backlog_s * 1e6)
        self._period_us = 1_000_000 // rate_hz
        self._seed = seed
        self._lock = threading.Lock()
        self._out = bytearray()
        self._cmd = bytearray()
        self.reset()

    def _now_us(self) -> int:
        return round((self.clock.now() - self._boot_t) * 1e6 * self.rate)

    def host_time_of(self, board_us: int) -> float:
        """The clock time at which the board's ``micros()`` read ``board_us``."""
        return self._boot_t + board_us / 1e6 / self.rate

    def next_frame_time(self) -> float:
        """Clock time the board sends its next frame."""
        return self.host_time_of(self._next_due_us)

    def reset(self) -> None:
        """Power-on / DTR reset: the banner, then samples from seq 0 and board time 0."""
        with self._lock:
            self._boot_t = self.clock.now()
            self._rng = random.Random(self._seed)
            self.seq = 0
            self._out.clear()
            self._cmd.clear()
            # the sketch's setup() waits for the HX711's first conversion
            self._next_due_us = self._period_us
            self._out += codec.encode_banner(FIRMWARE_VERSION, self.rate_hz, GAIN)

    def _advance(self) -> None:
        """Send every frame whose time has come (caller holds the lock)."""
        now_us = self._now_us()
        due = self._next_due_us
        if now_us < due:
            return
        if not self.amplifier:
            while due <= now_us:
                self._out += codec.encode_fault(codec.ERROR_NO_AMPLIFIER)
                due += FAULT_PERIOD_US
            self._next_due_us = due
            return
        period = self._period_us
        if now_us - due > self.max_backlog_us:
            skipped = (now_us - self.max_backlog_us - due) // period + 1
            self.seq = (self.seq + skipped) % codec.SEQ_MOD
            due += skipped * period
        gauss, noise, out = self._rng.gauss, self.noise_mn, self._out
        while due <= now_us:
            mn = self.force_n(self.host_time_of(due)) * 1e3 + (gauss(0.0, noise) if noise else 0.0)
            out += codec.encode_sample(self.seq, due % codec.T_MOD, round(mn))
            self.seq = (self.seq + 1) % codec.SEQ_MOD
            due += period
        self._next_due_us = due

    def in_waiting(self) -> int:
        """Bytes the board has sent by now and nobody has read."""
        with self._lock:
            self._advance()
            return len(self._out)

    def read(self, size: int) -> bytes:
        """Up to ``size`` of the bytes sent by now."""
        with self._lock:
            self._advance()
            data = bytes(self._out[:size])
            del self._out[:size]
            return data

    def discard_output(self) -> None:
        """Drop what was sent so far (the host flushed its input)."""
        with self._lock:
            self._advance()
            self._out.clear()

    def write(self, data: bytes) -> None:
        """Host bytes: ``V`` + newline is answered with the banner; other lines are ignored,
        as the sketch ignores them."""
        with self._lock:
            self._advance()
            for byte in data:
                if byte in (0x0A, 0x0D):
                    if bytes(self._cmd) == codec.COMMAND_BANNER[:-1]:
                        self._out += codec.encode_banner(FIRMWARE_VERSION, self.rate_hz, GAIN)
                    self._cmd.clear()
                elif len(self._cmd) < 8:
                    self._cmd.append(byte)
