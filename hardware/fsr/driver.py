"""The sensor-board driver: a pyserial port carrying the frames of hardware/fsr/codec.py.

``FsrBoard`` implements ``hardware.base.SensorBoard``. ``connect()`` waits for the banner the
board sends at reset (an Uno resets when its port opens), falls back to stop + ping when no
banner comes (a board that did not reset), sets channels and rate and starts streaming.
Samples then arrive through a reader thread (real clock) or through ``poll()`` called by the
loop (virtual clock, never blocks). Every frame is checked; corrupt ones are counted, never
passed on; sequence gaps are counted as dropped. A port that vanishes becomes a
``DeviceLostError``, raised to whoever calls ``poll()``/``latest()`` next.
"""

from __future__ import annotations

import collections
import math
import os
import select
import threading
from collections.abc import Callable
from typing import Literal, overload

import serial
from serial.serialutil import Timeout

from hardware import exclusive
from hardware.base import (
    BoardStats,
    Clock,
    DeviceError,
    DeviceLostError,
    DeviceTimeoutError,
    SensorSample,
    open_advice,
)
from hardware.clock_fit import ClockFit, ClockSync
from hardware.fsr import codec

READ_CHUNK = 4096
THREAD_READ_TIMEOUT_S = 0.05  # how long close() may wait for the reader thread to notice
SYNC_READ_TIMEOUT_S = 0.01  # blocking read slice while connect() waits in synchronous mode
WRITE_TIMEOUT_S = 1.0
BEACON_HZ = 500  # time beacons asked of a board with a wire: about four between 100 Hz samples


class FsrBoard:
    """The FSR board on ``url`` (a device path, or ``fsrsim://NAME`` for the emulator)."""

    def __init__(
        self,
        url: str,
        *,
        clock: Clock,
        baudrate: int = 115200,
        rate_hz: float = 100.0,
        channels: int = 3,
        threaded: bool | None = None,
        banner_timeout_s: float = 3.0,
        reply_timeout_s: float = 0.5,
        device: str = "FSR board",
        history: int = 8192,
        beacon_hz: int | None = None,
    ) -> None:
        if channels not in (3, 4):
            raise ValueError(f"channels must be 3 or 4, not {channels}")
        self.device = device
        self.port = url
        self.clock = clock
        self.baudrate = baudrate
        self.channels = channels
        self.threaded = (not clock.is_virtual) if threaded is None else threaded
        self.banner_timeout_s = banner_timeout_s
        self.reply_timeout_s = reply_timeout_s
        self.banner: codec.Banner | None = None
        self.board_resets = 0  # banners seen after connect (brown-out, watchdog, re-plug)
        self._want_rate = self._check_rate(rate_hz)
        if beacon_hz is not None and not 0 <= beacon_hz <= codec.MAX_BEACON_HZ:
            raise ValueError(f"beacon rate {beacon_hz} Hz outside the board's "
                             f"0..{codec.MAX_BEACON_HZ} Hz")
        self._beacon_choice = beacon_hz
        self.beacon_hz = 0  # what the board confirmed
        self.beacons = 0  # beacons received since connect
        self._rate = float(self._want_rate)
        self._serial: serial.Serial | None = None
        self._decoder = codec.FrameDecoder()
        self._cond = threading.Condition()
        self._write_lock = threading.Lock()
        self._replies: dict[str, codec.Reply] = {}
        self._recent: collections.deque[SensorSample] = collections.deque(maxlen=history)
        self._latest: SensorSample | None = None
        self._last_seq: int | None = None
        self._last_t_raw = 0
        self._t_epoch = 0
        self._clock_sync = ClockSync()  # the board's clock on ours, fitted frame by frame
        self._wire_s_per_byte = 0.0  # a UART byte's time (8N1: 10 bits), 0 for an instant port
        self._accepted = 0  # samples ever accepted: drain()'s cursor survives board resets
        self._drained = 0
        self._frames = 0
        self._dropped = 0
        self._corrupt_base = 0
        self._last_frame_time = -math.inf
        self._configured = False
        self._error: DeviceError | None = None
        self._thread: threading.Thread | None = None
        self._stopping = False

    # -- lifecycle ----------------------------------------------------------------------------

    def connect(self) -> None:
        """Open the port, sync with the board, configure it and start streaming."""
        self.banner, self._error, self._configured = None, None, False  # a fresh start
        self._decoder.reset()
        self._clock_sync.reset()
        try:
            # every pyserial URL handler (ours included) gives the reading API of serial.Serial
            self._serial = serial.serial_for_url(  # type: ignore[assignment]
                self.port,
                baudrate=self.baudrate,
                timeout=SYNC_READ_TIMEOUT_S,
                write_timeout=WRITE_TIMEOUT_S,  # a board that stops reading must not hang us
                **exclusive.open_options(self.port),  # one run per rig (hardware.exclusive)
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            busy = exclusive.busy_error(self.device, self.port, exc)
            if busy is not None:
                raise busy from exc
            raise DeviceError(
                self.device,
                self.port,
                f"cannot open the port ({exc}); " + open_advice(
                    exc, "check the USB cable, the port name (`handshake ports`) and that no "
                    "other program (a serial monitor) holds it"),
            ) from exc
        exclusive.forbid_other_opens(self._serial)
        # an in-process emulator says whether its bytes take a wire's time; a port does
        instant = not getattr(self._serial, "wire_time", True)
        self._wire_s_per_byte = 0.0 if instant else 10.0 / self.baudrate
        try:
            self._sync()
            self._configure()
        except BaseException:
            self._close_port()
            raise
        self._reset_counters()
        if self.threaded:
            self._serial.timeout = THREAD_READ_TIMEOUT_S
            self._stopping = False
            self._thread = threading.Thread(
                target=self._reader, name=f"{self.device} reader", daemon=True
            )
            self._thread.start()
        else:
            self._serial.timeout = 0

    def _sync(self) -> None:
        if self._await(lambda: self.banner is not None, self.banner_timeout_s):
            return
        # No banner: the board did not reset (reset disabled, or the simulator was already up).
        self._send(codec.encode_command("S", 0))
        if self._request("P", timeout_s=self.reply_timeout_s) is None:
            self._refuse_if_swapped()
            raise DeviceTimeoutError(
                self.device,
                self.port,
                f"no banner within {self.banner_timeout_s:g} s and no answer to a ping; check "
                f"that the board runs the fsr_board sketch, the baud rate ({self.baudrate}), "
                "the USB cable and the port name",
            )

    def _refuse_if_swapped(self) -> None:
        """A silent board: if the port is the SoftHand's (it answers a qb ping, or its USB
        identity says so), say the ports look swapped."""
        from hardware import swap

        clue = None
        if swap.usb_kind(self.port) == "softhand":
            clue = "its USB identity is the SoftHand's"
        else:
            port = self._serial
            try:
                if port is None:
                    raise AttributeError("not open")
                port.reset_input_buffer()
                port.write(swap.SOFTHAND_PING)  # broadcast: any SoftHand id answers
                heard = port.read(64)
            except (serial.SerialException, OSError, AttributeError):
                heard = b""
            if swap.sounds_like_softhand(heard):
                clue = "it answers a SoftHand ping"
        if clue is not None:
            raise swap.SwappedPortsError(
                self.device, self.port,
                f"this port answers like the SoftHand, not the sensor board ({clue}): the "
                "ports look swapped")

    def _configure(self) -> None:
        board_channels = self.banner.channels if self.banner else None
        if board_channels != self.channels:
            self._request("C", self.channels, required=True)
        reply = self._request("R", self._want_rate, required=True)
        self._rate = float(reply.fields[0])
        self.beacon_hz = self._start_beacons()
        self._request("S", 1, required=True)
        self._configured = True

    def _start_beacons(self) -> int:
        """Ask for time beacons; a board whose firmware predates them refuses ``K``, and the
        clock fit then rests on the samples alone."""
        # beacons only help a clock that is not the host's: a port with a wire (a real board,
        # an emulator with a clock of its own); the simulated rig's board sends none
        want = self._beacon_choice
        if want is None:
            want = BEACON_HZ if self._wire_s_per_byte else 0
        if not want:
            return 0
        try:
            reply = self._request("K", want, required=True)
        except DeviceTimeoutError:
            raise
        except DeviceError:
            return 0
        return int(reply.fields[0])

    def _reset_counters(self) -> None:
        with self._cond:
            self._frames = 0
            self._dropped = 0
            self.beacons = 0
            self._corrupt_base = self._decoder.corrupt
            self._last_seq = None
            self._recent.clear()  # samples from before the board was configured are not ours
            self._latest = None
            self._drained = self._accepted

    def close(self) -> None:
        """Stop the reader, ask the board to stop streaming (best effort), close the port."""
        self._stopping = True
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None
        if self._serial is not None and self._error is None:
            try:
                self._send(codec.encode_command("S", 0))
            except DeviceError:
                pass
        self._close_port()

    def _close_port(self) -> None:
        if self._serial is not None:
            try:
                self._serial.close()
            except (serial.SerialException, OSError):
                pass
            self._serial = None

    def __enter__(self) -> FsrBoard:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading ------------------------------------------------------------------------------

    def poll(self) -> None:
        """Parse whatever bytes are waiting, without blocking (synchronous mode); in threaded
        mode only raise the reader's stored error."""
        if self._error is not None:
            raise self._error
        if self.threaded:
            return
        self._read_once()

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
        clock = self.clock
        # A device's own descriptor (pyserial's posix port) is waited on here, and then read
        # at once by the system call pyserial's read would make after a second select and its
        # timeout bookkeeping: one read takes all that arrived, so the stamp is its arrival,
        # and the tens of microseconds of Python between wake-up and stamp, which wander with
        # the load, are not in the frames' delay (docs/model.md, "One clock").
        fd = getattr(port, "fd", None) if isinstance(port, serial.Serial) else None
        if fd is not None and port is not None:
            port.timeout = 0
        while not self._stopping and port is not None:
            try:
                if fd is not None:
                    if not select.select([fd], [], [], THREAD_READ_TIMEOUT_S)[0]:
                        continue
                    try:
                        data = os.read(fd, READ_CHUNK)
                    except BlockingIOError:
                        continue
                    if not data:  # readable yet empty: the device is gone (as pyserial says)
                        raise serial.SerialException("device reports readiness to read but "
                                                     "returned no data (device disconnected?)")
                else:  # an in-process port: its read waits for the bytes
                    data = port.read(max(1, port.in_waiting))
                    waiting = port.in_waiting  # the rest of the burst, already here
                    if waiting:
                        data += port.read(waiting)
                # stamped after the last read, so no byte is newer than its stamp, and before
                # decoding, whose time is not the wire's
                now = clock.now()
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                if not self._stopping:
                    with self._cond:
                        self._error = self._lost(exc)
                        self._cond.notify_all()
                return
            if data:
                self._ingest(data, now)

    def _lost(self, exc: BaseException) -> DeviceLostError:
        return DeviceLostError(
            self.device,
            self.port,
            f"the port went away ({exc}); check the USB cable and that the board is powered",
        )

    def _ingest(self, data: bytes, now: float | None = None) -> None:
        """Decode ``data``, which arrived at clock time ``now`` (default: the clock's now)."""
        frames = self._decoder.feed(data)
        if not frames:
            return
        if now is None:
            now = self.clock.now()
        with self._cond:
            for frame in frames:
                if type(frame) is codec.DataFrame:
                    self._accept(frame, now)
                elif type(frame) is codec.Beacon:
                    self._clock_sync.add(self._board_us(frame.t_us) * 1e-6,
                                         now - self._wire_s_per_byte * codec.beacon_size(frame))
                    self.beacons += 1
                elif type(frame) is codec.Reply:
                    self._replies[frame.kind] = frame
                elif type(frame) is codec.Banner:
                    self._on_banner(frame)
            if self.threaded:  # only then does anyone wait on the condition (synchronous: polls)
                self._cond.notify_all()

    def _accept(self, frame: codec.DataFrame, now: float) -> None:
        seq, t_raw = frame.seq, frame.t_us
        last = self._last_seq
        if last is not None:
            gap = (seq - last - 1) % codec.U32
            if gap < codec.U32 // 2:
                self._dropped += gap
            else:
                return  # an old or repeated sequence number: not a new sample
        self._last_seq = seq
        self._frames += 1
        self._last_frame_time = now
        board_us = self._board_us(t_raw)
        # the fit takes when the frame's first byte was sent: its length is known, and a
        # frame grows a byte each time a counter gains a digit (at 115200 baud, 87 us)
        sent = now - self._wire_s_per_byte * codec.data_frame_size(frame)
        t_sample = self._clock_sync.add(board_us * 1e-6, sent)
        sample = SensorSample(frame.raw, seq, board_us, now, t_sample)
        self._latest = sample
        self._recent.append(sample)
        self._accepted += 1

    def _board_us(self, t_raw: int) -> int:
        """A frame's 32-bit ``micros()`` on the board's unwrapped time line."""
        if t_raw < self._last_t_raw and self._last_t_raw - t_raw > codec.U32 // 2:
            self._t_epoch += codec.U32  # micros() wrapped (every 71.6 min)
        self._last_t_raw = t_raw
        return self._t_epoch + t_raw

    def _on_banner(self, banner: codec.Banner) -> None:
        self.banner = banner
        self._last_seq = None
        self._last_t_raw = 0
        self._t_epoch = 0
        self._clock_sync.reset()  # a reset board counts its micros() from zero again
        if self._configured:  # the board reset under us: it is back at its defaults
            self.board_resets += 1
            if banner.channels != self.channels:
                self._send(codec.encode_command("C", self.channels))
            self._send(codec.encode_command("R", self._want_rate))
            if self.beacon_hz:
                self._send(codec.encode_command("K", self.beacon_hz))
            self._send(codec.encode_command("S", 1))

    def latest(self) -> SensorSample | None:
        """The newest good sample (None before the first)."""
        if self._error is not None:
            raise self._error
        return self._latest

    def samples_since(self, seq: int | None) -> list[SensorSample]:
        """Kept samples newer than sequence number ``seq`` (all kept ones for None), oldest
        first; up to ``history`` are kept. Sequence numbers restart when the board resets."""
        if self._error is not None:
            raise self._error
        with self._cond:
            if seq is None:
                return list(self._recent)
            out: list[SensorSample] = []
            for sample in reversed(self._recent):
                if sample.seq <= seq:
                    break
                out.append(sample)
        out.reverse()
        return out

    def drain(self) -> list[SensorSample]:
        """Every sample since the previous ``drain()`` (FSR calibration wants them all), up to
        ``history`` of them."""
        if self._error is not None:
            raise self._error
        with self._cond:
            new = min(self._accepted - self._drained, len(self._recent))
            self._drained = self._accepted
            return list(self._recent)[len(self._recent) - new :] if new else []

    def wait_for_sample(self, after_seq: int | None, timeout_s: float) -> SensorSample | None:
        """Threaded mode: block until a sample newer than ``after_seq`` arrives (None on
        timeout). Synchronous mode: poll once and return the latest if it is newer."""
        if not self.threaded:
            self.poll()
            s = self._latest
            return s if s is not None and (after_seq is None or s.seq != after_seq) else None

        def fresh() -> bool:
            s = self._latest
            return self._error is not None or (
                s is not None and (after_seq is None or s.seq != after_seq)
            )

        with self._cond:
            self._cond.wait_for(fresh, timeout_s)
        if self._error is not None:
            raise self._error
        s = self._latest
        return s if s is not None and (after_seq is None or s.seq != after_seq) else None

    # -- state --------------------------------------------------------------------------------

    @property
    def rate_hz(self) -> float:
        """The sample rate the board confirmed."""
        return self._rate

    @property
    def reader_thread(self) -> threading.Thread | None:
        """The thread reading frames (threaded mode, while connected): a caller may raise its
        priority by its ``native_id``, so the sensors are never starved by the control loop."""
        t = self._thread
        return t if t is not None and t.is_alive() else None

    @property
    def stats(self) -> BoardStats:
        """Good frames, sequence gaps and corrupt frames since connect."""
        return BoardStats(self._frames, self._dropped, self._decoder.corrupt - self._corrupt_base)

    @property
    def clock_fit(self) -> ClockFit | None:
        """The board's clock on the host's as fitted so far (None before the first frame)."""
        with self._cond:
            return self._clock_sync.fit

    def heartbeat_age(self) -> float:
        """Seconds since the last good sample arrived (inf before the first)."""
        return self.clock.now() - self._last_frame_time

    # -- commands -----------------------------------------------------------------------------

    def set_rate(self, rate_hz: float) -> float:
        """Ask the board for a new sample rate (whole Hz, 1..200); return the confirmed one."""
        self._want_rate = self._check_rate(rate_hz)
        reply = self._request("R", self._want_rate, required=True)
        self._rate = float(reply.fields[0])
        return self._rate

    def ping(self) -> float:
        """Round trip of a ping in seconds on the driver's clock."""
        start = self.clock.now()
        self._request("P", required=True)
        return self.clock.now() - start

    @staticmethod
    def _check_rate(rate_hz: float) -> int:
        rate = round(rate_hz)
        if not 1 <= rate <= 200:
            raise ValueError(f"rate {rate_hz} Hz outside the board's 1..200 Hz")
        return rate

    def _send(self, data: bytes) -> None:
        port = self._serial
        if port is None:
            raise DeviceError(self.device, self.port, "not connected; call connect() first")
        try:
            with self._write_lock:
                port.write(data)
        except (serial.SerialException, OSError) as exc:
            self._error = self._lost(exc)
            raise self._error from exc

    @overload
    def _request(
        self,
        letter: str,
        value: int | None = None,
        *,
        required: Literal[True],
        timeout_s: float | None = None,
    ) -> codec.Reply: ...

    @overload
    def _request(
        self,
        letter: str,
        value: int | None = None,
        *,
        required: bool = False,
        timeout_s: float | None = None,
    ) -> codec.Reply | None: ...

    def _request(
        self,
        letter: str,
        value: int | None = None,
        *,
        required: bool = False,
        timeout_s: float | None = None,
    ) -> codec.Reply | None:
        """Send a command and wait for its reply (or the board's refusal)."""
        with self._cond:
            self._replies.pop(letter, None)
            self._replies.pop("E", None)
        command = codec.encode_command(letter, value)
        self._send(command)
        timeout_s = self.reply_timeout_s if timeout_s is None else timeout_s
        self._await(lambda: letter in self._replies or "E" in self._replies, timeout_s)
        with self._cond:
            reply = self._replies.pop(letter, None)
            refusal = self._replies.pop("E", None)
        if reply is not None:
            return reply
        if refusal is not None:
            raise DeviceError(
                self.device, self.port, f"board refused {command!r}: {refusal.fields[0]}"
            )
        if required:
            raise DeviceTimeoutError(
                self.device,
                self.port,
                f"no answer to {command!r} within {timeout_s:g} s; check the USB cable",
            )
        return None

    def _await(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """Wait until ``done()`` (serial timeouts are wall time, as pyserial's)."""
        if self._thread is not None:
            with self._cond:
                ok = self._cond.wait_for(lambda: done() or self._error is not None, timeout_s)
            if self._error is not None:
                raise self._error
            return ok
        timeout = Timeout(timeout_s)
        while True:
            self._read_once()
            if done():
                return True
            if timeout.expired():
                return False
