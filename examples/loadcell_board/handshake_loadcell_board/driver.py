"""The load-cell board's driver: a pyserial port carrying the frames of ``codec``.

``LoadCellBoard`` is an ``orchestrator.api.ForceSensor``. ``connect()`` opens the port, waits
for the banner the board sends at reset (an Uno resets when its port opens) and asks for it
with ``V`` when none comes (a board whose reset is disabled), then checks the board's rate
against the rig's. Samples then arrive through a reader thread (real clock) or through
``poll()`` called by the loop (virtual clock; never blocks). Every frame is checked; corrupt
ones are counted, never passed on; sequence gaps are counted as dropped. A port that vanishes
becomes a ``DeviceLostError`` and a board whose amplifier stopped a ``DeviceError``, raised
to whoever calls ``poll()`` or ``latest()`` next.
"""

from __future__ import annotations

import math
import threading

import serial

from handshake_loadcell_board import codec
from handshake_loadcell_board.board_clock import BoardClock
from orchestrator.api import (
    BoardStats,
    Clock,
    DeviceError,
    DeviceLostError,
    DeviceTimeoutError,
    SensorSample,
)

READ_CHUNK = 4096
THREAD_READ_TIMEOUT_S = 0.05  # how long close() may wait for the reader thread to notice
SYNC_READ_TIMEOUT_S = 0.01  # blocking read slice while connect() waits
WRITE_TIMEOUT_S = 1.0


class LoadCellBoard:
    """The load-cell board on ``url`` (a device path, or ``loadcellsim://WORLD``)."""

    def __init__(self, url: str, *, clock: Clock, baudrate: int = 115200,
                 rate_hz: int = 80, threaded: bool | None = None,
                 banner_timeout_s: float = 2.0, reply_timeout_s: float = 0.5,
                 device: str = "load-cell board") -> None:
        self.device = device
        self.port = url
        self.clock = clock
        self.baudrate = baudrate
        self.want_rate_hz = rate_hz
        self.threaded = (not clock.is_virtual) if threaded is None else threaded
        self.banner_timeout_s = banner_timeout_s
        self.reply_timeout_s = reply_timeout_s
        self.banner: codec.Banner | None = None
        self.board_resets = 0  # banners after connect (brown-out, re-plug)
        self._serial: serial.Serial | None = None
        self._decoder = codec.FrameDecoder()
        self._board_clock = BoardClock()
        self._cond = threading.Condition()
        self._latest: SensorSample | None = None
        self._last_seq: int | None = None
        self._frames = 0
        self._dropped = 0
        self._corrupt_base = 0
        self._last_frame_time = -math.inf
        self._connected = False
        self._error: DeviceError | None = None
        self._thread: threading.Thread | None = None
        self._stopping = False

    # -- lifecycle ----------------------------------------------------------------------------

    def connect(self) -> None:
        """Open the port, meet the board's banner, check its rate and start reading."""
        if self._serial is not None:
            if self._error is None:
                raise DeviceError(self.device, self.port, "already connected; close() it first")
            self.close()  # reconnecting after the port was lost: let the dead one go first
        self.banner, self._error = None, None
        self._decoder.reset()
        self._board_clock.reset()
        try:
            self._serial = serial.serial_for_url(
                self.port, baudrate=self.baudrate, timeout=SYNC_READ_TIMEOUT_S,
                write_timeout=WRITE_TIMEOUT_S, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceError(
                self.device, self.port,
                f"cannot open the port ({exc}); check the USB cable, the port name "
                "(`handshake ports`) and that no serial monitor holds it") from exc
        try:
            self._meet_board()
        except BaseException:
            self._close_port()
            raise
        with self._cond:
            self._frames = self._dropped = 0
            self._corrupt_base = self._decoder.corrupt
            self._latest, self._last_seq = None, None
        self._connected = True
        if self.threaded:
            self._serial.timeout = THREAD_READ_TIMEOUT_S
            self._stopping = False
            self._thread = threading.Thread(target=self._reader, name=f"{self.device} reader",
                                            daemon=True)
            self._thread.start()
        else:
            self._serial.timeout = 0

    def _meet_board(self) -> None:
        if not self._await_banner(self.banner_timeout_s):
            self._send(codec.COMMAND_BANNER)  # no reset on open: ask
            if not self._await_banner(self.reply_timeout_s):
                raise DeviceTimeoutError(
                    self.device, self.port,
                    f"no banner within {self.banner_timeout_s:g} s and no answer to V; check "
                    f"that the board runs the loadcell_board sketch, the baud rate "
                    f"({self.baudrate}), the USB cable and the port name")
        banner = self.banner
        assert banner is not None
        if banner.rate_hz != self.want_rate_hz:
            raise DeviceError(
                self.device, self.port,
                f"the board samples at {banner.rate_hz} Hz but the rig says {self.want_rate_hz}"
                " Hz; the HX711's RATE pin sets it (high: 80, low: 10): rewire it or set the"
                " rig's rate_hz")

    def _await_banner(self, timeout_s: float) -> bool:
        end = self.clock.now() + timeout_s
        while self.banner is None:
            self._read_once()
            if self._error is not None:
                raise self._error
            if self.banner is not None:
                break
            now = self.clock.now()
            if now >= end:
                return False
            if self.clock.is_virtual:  # nothing blocks on a virtual clock: let time move
                self.clock.sleep_until(min(end, now + 0.005))
        return True

    def _send(self, data: bytes) -> None:
        port = self._serial
        if port is None:
            raise DeviceError(self.device, self.port, "not connected; call connect() first")
        try:
            port.write(data)
        except serial.SerialTimeoutException as exc:
            raise DeviceTimeoutError(self.device, self.port,
                                     f"the board did not take {data!r} within "
                                     f"{WRITE_TIMEOUT_S:g} s ({exc})") from exc
        except (serial.SerialException, OSError) as exc:
            raise self._lost(exc) from exc

    def close(self) -> None:
        """Stop the reader and close the port (idempotent)."""
        self._stopping = True
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(timeout=1.0)
        self._close_port()
        self._connected = False

    def _close_port(self) -> None:
        port, self._serial = self._serial, None
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError):
                pass

    def __enter__(self) -> LoadCellBoard:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading ------------------------------------------------------------------------------

    def poll(self) -> None:
        """Parse what is waiting without blocking (synchronous mode); in threaded mode only
        raise the reader's stored error."""
        if self._error is not None:
            raise self._error
        if not self._connected:
            raise DeviceError(self.device, self.port, "not connected; call connect() first")
        if not self.threaded:
            self._read_once()
            if self._error is not None:
                raise self._error

    def _read_once(self) -> None:
        port = self._serial
        if port is None:
            raise DeviceError(self.device, self.port, "not connected; call connect() first")
        try:
            data = port.read(READ_CHUNK)
        except (serial.SerialException, OSError) as exc:
            self._error = self._lost(exc)
            raise self._error from exc
        if data:
            self._ingest(data)

    def _reader(self) -> None:
        port = self._serial
        while not self._stopping and port is not None:
            try:
                data = port.read(max(1, port.in_waiting))
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                if not self._stopping:
                    with self._cond:
                        self._error = self._lost(exc)
                        self._cond.notify_all()
                return
            if data:
                self._ingest(data)

    def _lost(self, exc: BaseException) -> DeviceLostError:
        return DeviceLostError(self.device, self.port,
                               f"the port went away ({exc}); check the USB cable and that the "
                               "board is powered")

    def _ingest(self, data: bytes) -> None:
        frames = self._decoder.feed(data)
        if not frames:
            return
        now = self.clock.now()
        with self._cond:
            for frame in frames:
                if type(frame) is codec.Sample:
                    self._accept(frame, now)
                elif type(frame) is codec.Banner:
                    if self._connected:
                        self.board_resets += 1
                    self.banner = frame
                    self._last_seq = None
                    self._board_clock.reset()  # a reset board counts micros() from zero
                elif type(frame) is codec.BoardFault and self._error is None:
                    self._error = DeviceError(
                        self.device, self.port,
                        "the board's HX711 stopped answering (fault code "
                        f"{frame.code}); check the amplifier's wiring (DT, SCK, VCC) and the "
                        "load cell's four wires")
            self._cond.notify_all()

    def _accept(self, frame: codec.Sample, now: float) -> None:
        last = self._last_seq
        if last is not None:
            gap = (frame.seq - last - 1) % codec.SEQ_MOD
            if gap >= codec.SEQ_MOD // 2:
                return  # an old or repeated sequence number: not a new sample
            self._dropped += gap
        self._last_seq = frame.seq
        board_us = self._board_clock.unwrap(frame.t_us)
        t_sample = self._board_clock.add(board_us, now)
        self._frames += 1
        self._last_frame_time = now
        self._latest = SensorSample((frame.force_mn,), frame.seq, board_us, now, t_sample)

    def latest(self) -> SensorSample | None:
        """The newest good sample (None before the first)."""
        if self._error is not None:
            raise self._error
        return self._latest

    def wait_for_sample(self, after_seq: int | None, timeout_s: float) -> SensorSample | None:
        """A sample newer than ``after_seq`` (None when none comes within ``timeout_s``):
        blocks in threaded mode, polls once in synchronous mode."""
        def fresh() -> bool:
            s = self._latest
            return self._error is not None or (s is not None and s.seq != after_seq)

        if not self.threaded:
            self.poll()
        else:
            with self._cond:
                self._cond.wait_for(fresh, timeout_s)
        if self._error is not None:
            raise self._error
        return self._latest if fresh() else None

    @property
    def rate_hz(self) -> float:
        """The board's sample rate (its banner's, once connected)."""
        return float(self.banner.rate_hz if self.banner else self.want_rate_hz)

    def heartbeat_age(self) -> float:
        """Seconds since the last good frame arrived (inf before the first)."""
        return self.clock.now() - self._last_frame_time

    @property
    def stats(self) -> BoardStats:
        """Good frames, sequence gaps and corrupt frames since connect."""
        with self._cond:
            return BoardStats(self._frames, self._dropped,
                              self._decoder.corrupt - self._corrupt_base)
