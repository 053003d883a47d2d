"""The SoftHand over pyserial: the legacy (6.x) protocol, timeouts and retries as
docs/protocol-qb.md §5 describes, and a reference that never leaves the device's limits.

The same class drives the real hand (``/dev/ttyUSB0``), the in-process emulator
(``qbsim://NAME``) and the pty emulator (``handshake emulate qb-hand``). One thread (the
control loop) asks and reads; :meth:`SoftHand.open` may be called from any other thread at
any time: writes share a lock so frames never interleave, and ``open`` never waits for a reply.
"""

from __future__ import annotations

import select
import threading
import time
from collections.abc import Callable
from typing import TypeGuard

import serial

from hardware import exclusive, swap
from hardware.base import (
    Clock,
    DeviceError,
    DeviceLostError,
    DeviceTimeoutError,
    FrameError,
    HandLimits,
    HandState,
    UnsupportedDeviceError,
    open_advice,
)
from hardware.qb import codec, firmware

SNIFF_S = 1.8  # after a failed ping: long enough to hear an Arduino's banner after its reset
CURR_AND_MEAS_REPLY_BYTES = 16  # "::", id, LEN, cmd, 5 int16, checksum


def _is_curr_and_meas(f: codec.Frame) -> bool:
    return f.command == codec.CMD_GET_CURR_AND_MEAS and len(f.payload) == 10


def _ours(f: codec.Frame | codec.InfoQuery, device_id: int) -> TypeGuard[codec.Frame]:
    """A frame from our hand (a host never gets an info query; the decoder knows both)."""
    return isinstance(f, codec.Frame) and f.device_id == device_id


_CHECK = "check the hand's power supply and USB cable, its device id, and `handshake ports`"


class SoftHand:
    """A qbrobotics SoftHand (Research) speaking the legacy dialect; implements ``Hand``."""

    def __init__(
        self,
        url: str,
        *,
        clock: Clock,
        device_id: int = 1,
        baudrate: int = 2_000_000,
        timeout_s: float = 0.05,
        retries: int = 2,
        device: str = "SoftHand",
    ) -> None:
        self.device = device
        self.port = url
        self.clock = clock
        self.device_id = device_id
        self.baudrate = baudrate
        self.timeout_s = timeout_s
        self.retries = retries
        self.clamps = 0  # references clamped into the limits
        self.timeouts = 0  # requests that went unanswered (before or without a retry)
        self.resolutions: tuple[int, ...] = ()
        self.firmware = "unknown"
        self.serial_number: int | None = None
        self.device_type = firmware.DeviceType(None)
        self._limits: HandLimits | None = None
        self._ser: serial.Serial | None = None
        self._lost: str | None = None
        self._write_lock = threading.Lock()
        self._decoder = codec.FrameDecoder()
        # fixed frames, encoded once: this runs at up to 1 kHz
        self._req_curr_and_meas = codec.get_curr_and_meas(device_id)
        self._req_get_activate = codec.get_activate(device_id)
        self._req_ping = codec.ping(device_id)
        self._ref_frames: dict[int, bytes] = {}
        self._open_frame = codec.set_inputs(0, 0, device_id)

    # -- lifecycle --------------------------------------------------------------------------

    def connect(self) -> None:
        """Open the port, find the hand (ping) and read its limits and resolution."""
        self.close()
        try:
            # every pyserial URL handler (ours included) gives the reading API of serial.Serial
            ser: serial.Serial = serial.serial_for_url(  # type: ignore[assignment]
                self.port,
                baudrate=self.baudrate,
                bytesize=serial.EIGHTBITS,
                parity=serial.PARITY_NONE,
                stopbits=serial.STOPBITS_ONE,
                timeout=self.timeout_s,
                # non-blocking writes: pyserial 3.5 raises a write timeout after a stall even
                # when every byte went out; _write finishes a partial write against a deadline
                write_timeout=0,
                **exclusive.open_options(self.port),  # one run per rig (hardware.exclusive)
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            busy = exclusive.busy_error(self.device, self.port, exc)
            if busy is not None:
                raise busy from exc
            msg = f"cannot open the port ({exc}); {open_advice(exc, _CHECK)}"
            raise DeviceError(self.device, self.port, msg) from exc
        exclusive.forbid_other_opens(ser)
        try:
            ser.set_low_latency_mode(True)  # FTDI latency timer 16 ms -> 1 ms
        except (AttributeError, NotImplementedError, OSError, ValueError, serial.SerialException):
            pass  # not a real serial port (pty, emulator) or not Linux: nothing to tune
        self._ser = ser
        self._fd = _fileno(ser)  # None for in-process ports: nothing to wait on
        self._lost = None
        self._decoder.reset()
        try:
            ser.reset_input_buffer()
        except (serial.SerialException, OSError) as exc:
            self._fail(exc)
        try:
            ping = self._ask(self._req_ping, lambda f: f.command == codec.CMD_PING and (
                len(f.payload) in (0, 4)), "ping")
        except DeviceTimeoutError as exc:
            if self._limits is None and self._fd is not None:  # first connect, a real fd
                self._refuse_if_swapped(exc)
            raise
        self.device_type = firmware.device_type(ping)  # 6.x: empty; 7.x: the serial number
        self.serial_number = self.device_type.serial_number
        self._check_device_type()
        self._take_params(self._read_param_list())
        self.firmware = self._read_firmware()

    def _check_device_type(self) -> None:
        """Refuse what the ping says is not a one-motor SoftHand."""
        refusal = self.device_type.refusal()
        if refusal is not None:  # never drive a two-motor hand as a one-motor one
            raise UnsupportedDeviceError(self.device, self.port, refusal)

    def _take_params(self, params: codec.ParamList) -> None:
        """The limits and resolutions from the parameter list."""
        if len(params.values(codec.PARAM_POS_LIMITS)) == 4:  # a 6.x SoftHand 2: no type in ping
            raise UnsupportedDeviceError(
                self.device, self.port, "parameter 11 holds four position limits: this is a "
                "two-motor SoftHand 2, which the one-motor driver `softhand` must not drive; "
                "drive it with the driver `softhand2` (rig profile: devices: hand: driver: "
                "softhand2)")
        lo, hi = params.position_limits
        lo, hi = max(lo, -32768), min(hi, 32767)  # SET_INPUTS carries int16
        if lo >= hi:
            raise DeviceError(self.device, self.port, f"implausible position limits [{lo}, {hi}]")
        self._limits = HandLimits(lo, hi, params.current_limit)
        self.resolutions = params.resolutions

    def _refuse_if_swapped(self, exc: DeviceTimeoutError) -> None:
        """No answer to ping: if the port talks like the sensor board, say the ports look
        swapped instead of blaming the hand's power."""
        clue = None
        if swap.usb_kind(self.port) == "arduino":
            clue = "its USB identity is an Arduino's"
        else:
            try:  # the board streams on its own: its banner comes within ~1.5 s of a reset
                ser = self._port()
                ser.timeout = SNIFF_S
                heard = ser.read(4096)
                ser.timeout = self.timeout_s
            except (serial.SerialException, OSError, DeviceError):
                heard = b""
            if swap.sounds_like_sensor_board(heard):
                clue = "it sends the FSR board's lines ($B,fsr_board / $D,...)"
        if clue is not None:
            raise swap.SwappedPortsError(
                self.device, self.port,
                f"this port answers like the sensor board, not the SoftHand ({clue}): the "
                "ports look swapped") from exc

    def activate(self) -> None:
        """Switch the motor on and confirm it with get-activate (bit 0 = on)."""
        self._switch(True)

    def deactivate(self) -> None:
        """Switch the motor off and confirm it."""
        self._switch(False)

    def close(self) -> None:
        """Close the port (idempotent; never raises)."""
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except (serial.SerialException, OSError):
                pass

    # -- the loop's calls -------------------------------------------------------------------

    def set_reference(self, q_ref: int) -> None:
        """Send SET_INPUTS(q_ref, 0), clamped into the limits read from the device."""
        limits = self._limits
        if limits is None or self._ser is None:
            raise DeviceError(self.device, self.port, "set_reference before connect()")
        q = int(round(q_ref))
        if q < limits.q_min:
            q = limits.q_min
            self.clamps += 1
        elif q > limits.q_max:
            q = limits.q_max
            self.clamps += 1
        frame = self._ref_frames.get(q)
        if frame is None:
            frame = codec.set_inputs(q, 0, self.device_id)
            if len(self._ref_frames) < 65536:
                self._ref_frames[q] = frame
        self._write(frame)

    def read_state(self) -> HandState:
        """GET_CURR_AND_MEAS -> measured closure (ticks) and motor current (mA)."""
        f = self._ask(self._req_curr_and_meas, _is_curr_and_meas,
                      "get currents and measurements", CURR_AND_MEAS_REPLY_BYTES)
        currents, positions = codec.decode_curr_and_meas(f)
        return HandState(positions[0], currents[0], self.clock.now())

    def open(self) -> None:
        """Send q_ref = 0 (fully open) now; safe from any thread, a no-op when not connected."""
        ser = self._ser
        if ser is None or self._limits is None:
            return
        if self._lost is not None:
            # the emergency path still tries the wire on a port seen lost: the fault may have
            # been a glitch, and a failed write costs nothing
            try:
                with self._write_lock:
                    ser.write(self._open_frame)
            except (serial.SerialException, OSError) as exc:
                raise DeviceLostError(self.device, self.port,
                                      f"lost earlier ({self._lost}); open not delivered") from exc
            return
        self.set_reference(0)

    def guardian_fd(self) -> int | None:
        """A descriptor the guardian process (``hardware.guardian``) can still write the open
        command to once this process is gone: the port's own, or an in-process emulated
        port's byte pipe (``guardian_fd`` of the port); None before connect()."""
        ser = self._ser
        if ser is None:
            return None
        share = getattr(ser, "guardian_fd", None)
        return share() if share is not None else self._fd

    def read_inputs(self) -> tuple[int, int]:
        """The references the device holds (after its own clamping)."""
        f = self._ask(
            codec.get_inputs(self.device_id),
            lambda f: f.command == codec.CMD_GET_INPUTS and len(f.payload) == 4,
            "get inputs",
        )
        return codec.decode_inputs(f)

    def set_parameter(self, index: int, values: bytes) -> None:
        """Write parameter ``index`` (RAM only until stored). The 7.x firmware ACKs it
        (cmd 12, data 1), the 6.x one says nothing: both are success; an ACK error is not."""
        self._write(codec.set_param(index, values, self.device_id))
        reply = self._read_frame(
            lambda f: codec.is_ack(f, codec.CMD_GET_PARAM_LIST) is not None)
        if reply is not None and not codec.is_ack(reply, codec.CMD_GET_PARAM_LIST):
            raise DeviceError(self.device, self.port,
                              f"parameter {index} refused (ACK error); {_CHECK}")

    # -- properties -------------------------------------------------------------------------

    @property
    def limits(self) -> HandLimits:
        """Position limits read from the device (parameter 11)."""
        if self._limits is None:
            raise DeviceError(self.device, self.port, "limits unknown before connect()")
        return self._limits

    @property
    def identity(self) -> str:
        """One line for the session manifest."""
        lim = f"[{self._limits.q_min}, {self._limits.q_max}]" if self._limits else "unknown"
        sn = (f", S/N {self.device_type.digits} ({self.device_type.name})"
              if self.serial_number is not None else "")
        res = "/".join(map(str, self.resolutions)) or "?"
        return (
            f"{self.device} id {self.device_id} at {self.port} ({self.baudrate} baud): "
            f"firmware {self.firmware}{sn}; limits {lim} ticks, res {res}"
        )

    # -- transport --------------------------------------------------------------------------

    def _fail(self, exc: BaseException) -> None:
        self._lost = str(exc) or type(exc).__name__
        raise DeviceLostError(
            self.device, self.port, f"the port went away ({self._lost}); {_CHECK}"
        ) from exc

    def _port(self) -> serial.Serial:
        ser = self._ser
        if ser is None:
            raise DeviceError(self.device, self.port, "not connected (call connect())")
        if self._lost is not None:
            raise DeviceLostError(self.device, self.port, f"lost earlier ({self._lost})")
        return ser

    def _write(self, frame: bytes) -> None:
        ser = self._port()
        try:
            with self._write_lock:
                self._send(ser, frame)
        except (serial.SerialException, OSError) as exc:
            self._fail(exc)

    def _send(self, ser: serial.Serial, data: bytes) -> None:
        """Write ``data`` within one timeout. The port is non-blocking (``write_timeout=0``):
        pyserial 3.5 reports a timeout after a stall even when every byte went out, and would
        spin on a full buffer, so writability is awaited here with select()."""
        deadline = time.perf_counter() + self.timeout_s
        fd = self._fd
        while data:
            if fd is not None:
                left = deadline - time.perf_counter()
                if left <= 0 or not select.select([], [fd], [], left)[1]:
                    raise DeviceTimeoutError(
                        self.device, self.port,
                        f"write timed out: {len(data)} bytes not taken in "
                        f"{self.timeout_s * 1000:.0f} ms; {_CHECK}")
            data = data[ser.write(data) or 0:]

    def _read_frame(
        self, accept: Callable[[codec.Frame], bool], expect: int = 0
    ) -> codec.Frame | None:
        """Read exactly what the decoder needs until ``accept(frame)``; None on timeout.

        ``expect`` is the length of the awaited reply when it is fixed: the first read asks
        for all of it at once (never more than the reply, so a good one never waits)."""
        ser = self._port()
        dec = self._decoder
        # serial timeouts are wall time (pyserial's own); bound the whole wait by one timeout
        deadline = time.perf_counter() + self.timeout_s
        try:
            first = expect if expect and not dec.buffered else 0
            while True:
                data = ser.read(first or dec.needed())
                first = 0
                if data:
                    for f in dec.feed(data):
                        if _ours(f, self.device_id) and accept(f):
                            return f
                    # a stall past the deadline must not throw away a reply already buffered
                    if time.perf_counter() < deadline or ser.in_waiting:
                        continue
                # quiet inside a frame: a garbage header may have swallowed the reply
                while dec.buffered:
                    for f in dec.give_up_partial():
                        if _ours(f, self.device_id) and accept(f):
                            return f
                return None
        except (serial.SerialException, OSError) as exc:
            self._fail(exc)
        return None  # unreachable: _fail raises

    def _ask(
        self, request: bytes, accept: Callable[[codec.Frame], bool], what: str, expect: int = 0
    ) -> codec.Frame:
        """Send ``request`` and return the accepted reply, retrying ``retries`` times
        (``expect``: the reply's length when it is fixed, see ``_read_frame``)."""
        ser = self._port()
        for _attempt in range(self.retries + 1):
            try:
                if ser.in_waiting:  # stale bytes (a late reply) would answer the wrong question
                    ser.reset_input_buffer()
                    self._decoder.reset()
            except (serial.SerialException, OSError) as exc:
                self._fail(exc)
            self._write(request)
            f = self._read_frame(accept, expect)
            if f is not None:
                return f
            self.timeouts += 1
            self._decoder.reset()
        raise DeviceTimeoutError(
            self.device,
            self.port,
            f"no answer to {what} from id {self.device_id} within {self.timeout_s * 1000:.0f} ms"
            f" ({self.retries + 1} attempts at {self.baudrate} baud); {_CHECK}",
        )

    def _read_quiet(self, request: bytes, first_wait_s: float = 0.25) -> bytes:
        """Send ``request`` and read until the line goes quiet (unframed or long replies).

        The first byte may take a while (qbAPI waits 200 ms before reading the info text or
        the parameter list), so the first read waits ``first_wait_s``; after that one quiet
        ``timeout_s`` ends the reply. Only used while connecting: changing the timeout costs
        a port reconfiguration.
        """
        ser = self._port()
        try:
            ser.reset_input_buffer()
            self._decoder.reset()
            self._write(request)
            ser.timeout = max(first_wait_s, self.timeout_s)
            try:
                data = bytearray(ser.read(4))
            finally:
                ser.timeout = self.timeout_s
            while data:
                chunk = ser.read(max(ser.in_waiting, 1024))
                if not chunk:
                    break
                data += chunk
        except (serial.SerialException, OSError) as exc:
            self._fail(exc)
        return bytes(data)

    def _read_param_list(self) -> codec.ParamList:
        request = codec.get_param_list(self.device_id)
        problem = "no answer"
        for _attempt in range(self.retries + 1):
            packet = self._read_quiet(request)
            if packet:
                try:
                    return codec.parse_param_list(packet)
                except FrameError as exc:
                    problem = str(exc)
            self.timeouts += 1
        raise DeviceTimeoutError(
            self.device,
            self.port,
            f"could not read the parameter list ({problem}; {self.retries + 1} attempts); "
            f"{_CHECK}",
        )

    @property
    def details(self) -> dict[str, object]:
        """What the manifest records about the hand: firmware, device type, serial number."""
        t = self.device_type
        return {"firmware": self.firmware, "firmware_family": t.firmware,
                "device_type": "/".join(t.code) if t.code else None,
                "device": t.name, "serial_number": t.digits}

    def _read_firmware(self) -> str:
        """The "Firmware version:" line of GET_INFO, raw (6.x) or framed (7.x); best effort:
        identity only."""
        try:
            packet = self._read_quiet(codec.get_info(0, self.device_id))
            text = firmware.info_text(packet)
        except DeviceLostError:
            raise
        except (DeviceError, FrameError):
            return "unknown"
        for line in text.splitlines():
            if line.startswith("Firmware version:"):
                return line.split(":", 1)[1].strip()
        return "unknown"

    def _switch(self, on: bool) -> None:
        frame = codec.activate(on, self.device_id)
        state = 0
        for _attempt in range(self.retries + 1):
            self._write(frame)
            f = self._ask(
                self._req_get_activate,
                lambda f: f.command == codec.CMD_GET_ACTIVATE and len(f.payload) == 1,
                "get activate",
            )
            state = codec.decode_activate(f)
            if bool(state & 1) == on:
                return
            # the device may need a moment; API7 spaces commands by 1 ms
            self.clock.sleep_until(self.clock.now() + 0.001)
        raise DeviceError(
            self.device,
            self.port,
            f"motor did not switch {'on' if on else 'off'} (get-activate says 0x{state:02X}); "
            f"{_CHECK}",
        )


def _fileno(ser: serial.SerialBase) -> int | None:
    """The OS file descriptor behind a port, or None for an in-process (URL) port."""
    try:
        return ser.fileno()
    except (AttributeError, OSError, ValueError):
        return None
