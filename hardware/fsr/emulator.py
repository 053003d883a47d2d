"""An emulated sensor board that sends the same bytes as firmware/fsr_board/fsr_board.ino.

``FsrBoardEmulator`` is the board's behaviour on a clock: a banner at reset, one sample frame per
period on absolute deadlines (board time = clock time since reset), answers to commands. It is
reached in process through ``fsrsim://NAME`` (hardware/urls/protocol_fsrsim.py) and out of
process on a pseudo-terminal with ``serve_pty`` (``handshake emulate fsr-board``).
"""

from __future__ import annotations

import collections
import os
import random
import select
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import TextIO

from hardware.base import Clock, SensorPhysics
from hardware.clock import MonotonicClock
from hardware.fsr import codec
from hardware.pty_link import PtyLink

FIRMWARE_VERSION = "1.1.0"  # keep in step with FW_VERSION in fsr_board.ino
BAUD = 115200  # the firmware's UART
MAX_RATE_HZ = 200  # as the firmware: 115200 baud carries a 4-channel frame at 200 Hz
MAX_COMMAND = 15  # the firmware's command buffer (16 bytes with the terminator)
BEACON_WIRE_US = 1700  # as the firmware: a beacon goes out only if it is through by the next sample
SPIN_S = 0.0002  # on a pty, the last this much before a frame is due is spun, not slept


@dataclass(frozen=True, slots=True)
class ConstantCounts:
    """Sensor physics that always reads the same counts (``fsrsim://`` without a rig name)."""

    counts: tuple[int, ...] = (0, 0, 0)

    def adc_counts(self, t: float) -> tuple[int, ...]:
        """The fixed counts, whatever the time."""
        return self.counts


class FsrBoardEmulator:
    """The board's frames on ``clock``: call ``reset()`` when the port opens (the Uno resets on
    DTR), ``write()`` host bytes, ``read()`` whatever the board has sent by ``clock.now()``.

    ``rate_hz``/``channels`` are the power-on defaults (the firmware's are 100 Hz, 3). If the
    reader falls more than ``max_backlog_s`` behind, older samples are skipped but still
    numbered, as a full serial buffer would lose them, so the driver counts them as dropped.
    Thread-safe: a reader thread and a writer may share it.

    A real board's clock is not the host's: ``drift_ppm`` makes its ``micros()`` run that much
    fast (negative: slow), and ``usb_delay_s`` holds every sample frame back by a random delay
    of up to that long (uniform, in order, from a generator seeded with ``seed``), as a USB path
    does. ``wire_baud`` makes a sample frame's last byte arrive its length in bytes times 10
    bits later, as on the board's UART at that baud rate (a longer frame later). Replies and
    banners are not held back, so a host waiting on a virtual clock for one still gets it. All
    0 (the default): board time is clock time and bytes leave when sent.

    ``stamp_on_send``: a held-back frame's board time is set when its bytes are handed over,
    as the board it stands for reads ``micros()`` right before its UART sends: if the process
    is scheduled late, the frame says it left the board that much later, rather than arriving
    later than its ``usb_delay_s`` allows (a process of its own on a busy host, ``serve_pty``
    with a drift or a USB delay). The price: such a frame's period is off by that lateness.

    After ``K<hz>`` the board also sends time beacons, as the firmware does: at most ``hz`` a
    second, each when the line has sent the last frame and only if it is through before the
    next sample is due.
    """

    def __init__(
        self,
        physics: SensorPhysics,
        clock: Clock,
        rate_hz: float = 100,
        channels: int = 3,
        *,
        max_backlog_s: float = 1.0,
        drift_ppm: float = 0.0,
        usb_delay_s: float = 0.0,
        seed: int = 0,
        wire_baud: int = 0,
        stamp_on_send: bool = False,
    ) -> None:
        if channels not in (3, 4):
            raise ValueError(f"channels must be 3 or 4, not {channels}")
        if not -10_000.0 <= drift_ppm <= 10_000.0:
            raise ValueError(f"drift must be within +-10000 ppm, not {drift_ppm}")
        if not 0.0 <= usb_delay_s <= 1.0:
            raise ValueError(f"USB delay must be 0..1000 ms, not {usb_delay_s * 1e3:g} ms")
        self.rate = 1.0 + drift_ppm * 1e-6  # board seconds per host second
        self.usb_delay_s = float(usb_delay_s)
        self.wire_baud = int(wire_baud)
        self._rng = random.Random(seed)
        self.stamp_on_send = stamp_on_send
        # per frame: arrival time, bytes, and (seq, board us) to stamp it again
        self._in_flight: collections.deque[
            tuple[float, bytes, tuple[int, int] | None]]
        self._in_flight = collections.deque()
        self._last_stamp_us = -1
        self._last_busy_us = 0  # board us the line took to send the last stamped frame
        self._last_release = -float("inf")
        self.physics = physics
        self.clock = clock
        self.default_rate_hz = max(1, min(MAX_RATE_HZ, round(rate_hz)))
        self.default_channels = channels
        self.max_backlog_us = int(max_backlog_s * 1e6)
        self._lock = threading.Lock()
        self._out = bytearray()
        self._cmd = bytearray()
        self._cmd_overflow = False
        self._boot_t = clock.now()
        self._set_power_on_state()

    def _set_power_on_state(self) -> None:
        self.rate_hz = self.default_rate_hz
        self.channels = self.default_channels
        self.streaming = True
        self.seq = 0
        self._period_us = 1_000_000 // self.rate_hz
        self._next_due_us = 0
        self.beacon_hz = 0
        self._beacon_gap_us = 0
        self._last_beacon_us = 0
        self._line_free_us = 0  # board time the UART has sent the last frame's bytes

    def _next_beacon_us(self) -> int | None:
        """Board time of the next beacon, if one goes out before the next sample is due."""
        if not self._beacon_gap_us:
            return None
        at = max(self._line_free_us, self._last_beacon_us + self._beacon_gap_us)
        return at if at < self._next_due_us - BEACON_WIRE_US else None

    def _line_busy_us(self, size: int) -> int:
        return round(size * 10e6 / self.wire_baud) if self.wire_baud else 0

    # -- board time ---------------------------------------------------------------------------

    def _now_us(self) -> int:
        return round((self.clock.now() - self._boot_t) * 1e6 * self.rate)

    def host_time_of(self, board_us: int) -> float:
        """The clock time at which the board's ``micros()`` read ``board_us`` (the truth the
        host's clock fit estimates)."""
        return self._boot_t + board_us / 1e6 / self.rate

    def next_frame_time(self) -> float | None:
        """Clock time the next bytes arrive (a frame in flight, else the next sample), or None
        when nothing is in flight and the board does not stream."""
        with self._lock:
            if self._in_flight:
                return self._in_flight[0][0]
        if not self.streaming:
            return None
        beacon = self._next_beacon_us()
        return self.host_time_of(self._next_due_us if beacon is None else beacon)

    def _advance(self) -> None:
        """Send every sample and beacon whose time has passed (caller holds the lock)."""
        if not self.streaming:
            return
        now_us = round((self.clock.now() - self._boot_t) * 1e6 * self.rate)  # _now_us, inline
        if now_us < self._next_due_us and not self._beacon_gap_us:
            return  # nothing due yet
        if now_us - self._next_due_us > self.max_backlog_us:
            skipped = (now_us - self.max_backlog_us - self._next_due_us) // self._period_us + 1
            self.seq = (self.seq + skipped) % codec.U32
            self._next_due_us += skipped * self._period_us
            self._last_beacon_us = max(self._last_beacon_us, now_us - self.max_backlog_us)
        out, sense, boot, channels = self._out, self.physics.adc_counts, self._boot_t, self.channels
        slow = self.rate != 1.0 or self.usb_delay_s > 0.0 or self.wire_baud > 0
        while True:
            due = self._next_due_us
            beacon = self._next_beacon_us() if self._beacon_gap_us else None
            if beacon is not None and beacon <= now_us:
                frame = codec.encode_beacon(beacon % codec.U32)
                self._send_at(frame, self.host_time_of(beacon), (-1, beacon))
                self._last_beacon_us = beacon
                self._line_free_us = beacon + self._line_busy_us(len(frame))
                continue
            if due > now_us:
                break
            t = boot + due / 1e6 if not slow else self.host_time_of(due)
            frame = codec.encode_data(self.seq, due % codec.U32, sense(t)[:channels])
            if slow:
                self._send_at(frame, t, (self.seq, due))
            else:
                out += frame
            self._line_free_us = due + self._line_busy_us(len(frame))
            self.seq = (self.seq + 1) % codec.U32
            self._next_due_us = due + self._period_us

    def _send_at(self, data: bytes, t: float,
                 sample: tuple[int, int] | None = None) -> None:
        """Bytes the board sent at clock time ``t``, arriving after their time on the wire and
        the USB delay, in order; ``sample`` (seq, board us) is the frame's (seq -1: a beacon)."""
        if self.usb_delay_s <= 0.0 and self.wire_baud <= 0:
            self._out += data
            return
        if self.wire_baud > 0:
            t += len(data) * 10.0 / self.wire_baud
        if self.usb_delay_s > 0.0:
            t += self._rng.uniform(0.0, self.usb_delay_s)
        arrive = max(self._last_release, t)
        self._last_release = arrive
        self._in_flight.append((arrive, data, sample))

    def _arrived(self) -> None:
        """Move the bytes whose delay is over to the host's side (caller holds the lock)."""
        flight = self._in_flight
        if flight:
            now = self.clock.now()
            while flight and flight[0][0] <= now:
                arrive, data, sample = flight[0]
                if self.stamp_on_send and sample is not None:
                    stamped = self._stamped_late(data, sample, now - arrive, now)
                    if isinstance(stamped, tuple):  # not through the wire yet: later, in order
                        flight[0] = (stamped[0], data, stamped[1])
                        break
                    data = stamped
                flight.popleft()
                self._out += data

    def _stamped_late(self, data: bytes, sample: tuple[int, int], late_s: float,
                      now: float) -> bytes | tuple[float, tuple[int, int]]:
        """The frame ``data`` handed over ``late_s`` after its arrival time, sampled and stamped
        as if the board had sent it that much later; a frame a digit longer takes a byte's wire
        time more, so it is stamped that much earlier. A board sends one frame after another:
        a stamp that would fall while the line still sent the last frame is moved past it, and
        if the frame then cannot have come through the wire by ``now``, the time it can and
        its new (seq, stamp) are returned instead, so no frame arrives before it was sent."""
        seq, due_us = sample
        floor = self._last_stamp_us + max(1, self._last_busy_us)
        grown = 0.0
        while True:
            stamp = max(due_us + round((late_s - grown) * 1e6 * self.rate), floor)
            if seq < 0:
                frame = codec.encode_beacon(stamp % codec.U32)
            else:
                counts = self.physics.adc_counts(self.host_time_of(stamp))[:self.channels]
                frame = codec.encode_data(seq, stamp % codec.U32, counts)
            longer = (len(frame) - len(data)) * 10.0 / self.wire_baud if self.wire_baud else 0.0
            if longer <= grown:
                break
            grown = longer
        through = self.host_time_of(stamp) + self._line_busy_us(len(frame)) / 1e6 / self.rate
        if stamp == floor and through > now:
            return through, (seq, stamp)
        self._last_stamp_us = stamp
        self._last_busy_us = self._line_busy_us(len(frame))
        return frame

    # -- the port's two directions -------------------------------------------------------------

    def reset(self) -> None:
        """Power-on / DTR reset: forget the state, send the banner, stream at the defaults."""
        with self._lock:
            self._boot_t = self.clock.now()
            self._out.clear()
            self._in_flight.clear()
            self._last_release = -float("inf")
            self._last_stamp_us = -1
            self._last_busy_us = 0
            self._cmd.clear()
            self._cmd_overflow = False
            self._set_power_on_state()
            self._out += codec.encode_banner(FIRMWARE_VERSION, self.rate_hz, self.channels)

    def in_waiting(self) -> int:
        """Bytes the board has sent by now and nobody has read."""
        with self._lock:
            self._advance()
            self._arrived()
            return len(self._out)

    def read(self, size: int) -> bytes:
        """Up to ``size`` of the bytes sent by now."""
        with self._lock:
            self._advance()
            self._arrived()
            out = self._out
            if len(out) <= size:  # the usual read: everything sent since the last one
                data = bytes(out)
                out.clear()
                return data
            data = bytes(out[:size])
            del out[:size]
            return data

    def discard_output(self) -> None:
        """Drop everything sent so far (the host flushed its input buffer)."""
        with self._lock:
            self._advance()
            self._arrived()
            self._out.clear()

    def write(self, data: bytes) -> None:
        """Host bytes: each complete command line is answered at the current clock time."""
        with self._lock:
            self._advance()  # samples due before the command go out before its reply
            for byte in data:
                if byte in (0x0A, 0x0D):
                    if self._cmd_overflow:
                        self._out += codec.encode_reply("E", "long")
                    elif self._cmd:
                        self._handle(bytes(self._cmd))
                    self._cmd.clear()
                    self._cmd_overflow = False
                elif len(self._cmd) < MAX_COMMAND:
                    self._cmd.append(byte)
                else:
                    self._cmd_overflow = True

    def _handle(self, cmd: bytes) -> None:
        letter, arg = cmd[:1], cmd[1:]
        value = int(arg) if arg.isdigit() and len(arg) <= 6 else None
        reply = codec.encode_reply
        if letter == b"R":
            if value is None or not 1 <= value <= MAX_RATE_HZ:
                self._out += reply("E", "rate")
                return
            self.rate_hz = value
            self._period_us = 1_000_000 // value
            self._next_due_us = self._now_us()
            self._out += reply("R", value)
        elif letter == b"S":
            if value not in (0, 1):
                self._out += reply("E", "stream")
                return
            self.streaming = value == 1
            self._next_due_us = self._now_us()
            self._out += reply("S", value)
        elif letter == b"C":
            if value not in (3, 4):
                self._out += reply("E", "channels")
                return
            self.channels = value
            self._out += reply("C", value)
        elif letter == b"K":
            if value is None or value > codec.MAX_BEACON_HZ:
                self._out += reply("E", "beacon")
                return
            self.beacon_hz = value
            self._beacon_gap_us = 1_000_000 // value if value else 0
            self._last_beacon_us = self._now_us() - self._beacon_gap_us
            self._out += reply("K", value)
        elif letter == b"P":
            self._out += reply("P", self._now_us() % codec.U32, self.seq)
        elif letter == b"V":
            self._out += codec.encode_banner(FIRMWARE_VERSION, self.rate_hz, self.channels)
        else:
            self._out += reply("E", "command")


# -- out of process: the board on a pseudo-terminal -------------------------------------------


def serve_pty(
    rate_hz: float,
    counts: tuple[int, ...],
    *,
    clock: Clock | None = None,
    boot_delay_s: float = 0.1,
    out: TextIO | None = None,
    link: str | None = None,
    mode: int | None = None,
    drift_ppm: float = 0.0,
    usb_delay_s: float = 0.0,
    seed: int = 0,
    wire_baud: int = BAUD,
) -> int:
    """Serve an emulated board on a new pty until SIGINT/SIGTERM; the first output line is the
    device path. Like the Uno, the board resets whenever the port is opened: it sends its banner
    ``boot_delay_s`` later (the real bootloader waits ~1.5 s) and is silent while nobody has the
    port open. ``drift_ppm``, ``usb_delay_s``, ``seed`` and ``wire_baud`` are
    ``FsrBoardEmulator``'s; a pty passes bytes at once, so by default each sample frame takes
    the time it takes on the board's UART, as the driver, which cannot tell, expects. A board
    with a clock of its own (drift or USB delay) prints ``boot SECONDS`` at each reset: the
    CLOCK_MONOTONIC time of its board time 0, the truth a host's clock fit is judged by."""
    clock = clock or MonotonicClock()
    out = out or sys.stdout
    if len(counts) not in (3, 4):
        print(f"need 3 or 4 counts, got {counts!r}", file=sys.stderr)
        return 2
    # any number of successive hosts, TIOCEXCL or not (hardware.pty_link)
    pty = PtyLink(link=link, mode=mode)
    own_clock = drift_ppm != 0.0 or usb_delay_s > 0.0
    # a board with a clock of its own keeps its USB delay: a frame handed over late says so in
    # its stamp; otherwise the stamps keep the period, as the host's tests of rate expect
    board = FsrBoardEmulator(ConstantCounts(tuple(counts)), clock, rate_hz, len(counts),
                             drift_ppm=drift_ppm, usb_delay_s=usb_delay_s, seed=seed,
                             wire_baud=wire_baud, stamp_on_send=own_clock)
    master, path = pty.master, pty.path
    os.set_blocking(master, False)
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    print(path, file=out, flush=True)
    if pty.link is not None:
        print(f"FSR board emulator: {pty.link} -> {path}", file=sys.stderr, flush=True)
    poller = select.poll()
    poller.register(master, select.POLLIN)
    if pty.watch is not None:
        poller.register(pty.watch, select.POLLIN)
    readable = [master] if pty.watch is None else [master, pty.watch]
    pending = b""
    boot_at: float | None = None  # clock time the pending reset completes
    host_open = False
    try:
        while not stop.is_set():
            now = clock.now()
            events = dict(poller.poll(0))
            if pty.watch is not None and events.get(pty.watch, 0) & select.POLLIN:
                pty.update()
            # the pty link holds a slave fd itself, so "no host" is its open count, not POLLHUP
            hung_up = (not pty.connected if pty.watch is not None else
                       bool(events.get(master, 0) & select.POLLHUP))
            if hung_up:
                if host_open:  # port closed: the board loses its host and will reset on reopen
                    host_open, boot_at, pending = False, None, b""
                if pty.watch is not None:  # wake at once when the next host opens the port
                    select.select([pty.watch], [], [], 0.01)
                else:
                    clock.sleep_until(now + 0.01)
                continue
            if not host_open:
                host_open, boot_at = True, now + boot_delay_s
            if boot_at is not None:
                if now < boot_at:
                    until = min(boot_at, now + 0.01)
                    if pty.watch is not None:  # a host that closes at once: see it at once
                        select.select([pty.watch], [], [], max(0.0, until - now))
                    else:
                        clock.sleep_until(until)
                    continue
                board.reset()
                boot_at = None
                if own_clock:  # the truth a host's clock fit is judged by (both MONOTONIC)
                    print(f"boot {board.host_time_of(0) - clock.now() + time.perf_counter():.9f}",
                          file=out, flush=True)
            if events.get(master, 0) & select.POLLIN:
                try:
                    board.write(os.read(master, 4096))
                except OSError:
                    continue
            pending += board.read(1 << 16)
            if pending:
                try:
                    pending = pending[os.write(master, pending):]
                except BlockingIOError:
                    pass
                except OSError:
                    continue
                pending = pending[-4096:]  # the host stopped reading: the oldest bytes are lost
            due = board.next_frame_time()
            wait = 0.05 if due is None else max(0.0, min(0.05, due - clock.now()))
            if wait > SPIN_S:  # select, not poll: poll rounds up to whole ms, which would
                select.select(readable, [], [], wait - SPIN_S)  # hold every frame up to 1 ms
            elif due is not None:  # the last moments: a wake-up comes up to ~0.1 ms late
                while clock.now() < due:
                    pass
    finally:
        pty.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0
